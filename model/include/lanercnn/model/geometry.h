// Decoding geometry: the pure, non-learned maths behind LaneRCNN's map-relative
// outputs (paper Sec. 3.4 and supp. A), shared by server, trainer and evaluator.
//
//  * QuadraticBezier — a quadratic Bezier curve with an arc-length table, so a
//    point can be asked for by distance travelled along it.
//  * MakeBezierProposal — supp. A's trajectory proposal: a quadratic from the
//    actor's pose at t = 0 to a predicted goal pose, tangent to both headings
//    (the middle control point is the intersection of the two tangent lines),
//    with documented fallbacks where that intersection is degenerate. It never
//    yields NaN and never a curve that backtracks.
//  * AccelerationProfile / RolloutConstantAcceleration — supp. A's constant-
//    acceleration speed profile along the curve, which reaches the curve end at
//    the horizon and never reverses (it stops at the end instead).
//  * FrenetFrame — (s, d) coordinates along a polyline, used by the refinement
//    head: its per-timestep residuals (ds, dd) are added to the proposal's
//    waypoints in this frame and mapped back to x, y.
//  * Curvature and heading helpers for the per-node features.
//
// Units and frames: positions are metres in the scene frame (whatever frame the
// caller's points are in — the normalised actor frame in the model); angles are
// radians, counter-clockwise from +x; "left" is the counter-clockwise side, so
// left turns have positive curvature and points to the left have d > 0. Time is
// seconds, speed m/s, acceleration m/s^2. Everything is double precision and
// thread-compatible (no shared state).
#ifndef LANERCNN_MODEL_GEOMETRY_H_
#define LANERCNN_MODEL_GEOMETRY_H_

#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::model {

using Vec2 = Eigen::Vector2d;

// ---- Conversions and small vector helpers -------------------------------------

inline Vec2 ToVec2(const mapdb::Point2& p) { return Vec2(p.x, p.y); }
inline mapdb::Point2 ToPoint2(const Vec2& v) { return {v.x(), v.y()}; }
std::vector<Vec2> ToVec2s(const mapdb::Polyline& line);
mapdb::Polyline ToPolyline(const std::vector<Vec2>& points);

// z-component of the 3-D cross product: > 0 when b is counter-clockwise of a.
inline double Cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }
// a rotated by +90 degrees (its left normal, same length).
inline Vec2 LeftNormal(const Vec2& a) { return Vec2(-a.y(), a.x()); }
// a rotated by -90 degrees.
inline Vec2 RightNormal(const Vec2& a) { return Vec2(a.y(), -a.x()); }

// ---- Headings -------------------------------------------------------------------

// `angle` wrapped into (-pi, pi]; -pi maps to +pi. Non-finite input is returned
// unchanged (NaN stays NaN: the caller's bug should stay visible).
double WrapAngle(double angle);
// WrapAngle(to - from): the signed turn from heading `from` to heading `to`.
double HeadingDifference(double from, double to);
// atan2(v.y, v.x); 0 for the zero vector.
double HeadingOf(const Vec2& v);
// The unit vector of `heading`.
Vec2 HeadingVector(double heading);

// ---- Curvature -------------------------------------------------------------------

// Signed curvature (1/m) of the circle through a, b, c (Menger curvature:
// 2 * cross(b - a, c - b) / (|b - a| |c - b| |c - a|)); > 0 when a -> b -> c
// turns left. Exactly 1/R for three points on a circle of radius R. 0 when any
// two points coincide or all three are collinear.
double ThreePointCurvature(const Vec2& a, const Vec2& b, const Vec2& c);

// Signed discrete curvature of `points` at vertex i: ThreePointCurvature of
// (i-1, i, i+1). The end vertices use the nearest interior triple (0 -> 0,1,2;
// n-1 -> n-3,n-2,n-1) so every vertex has a value. 0 for fewer than three
// points or i out of range.
double PolylineCurvature(std::span<const Vec2> points, int i);

// A straight piece of lane centreline, e.g. one 1 m lane-graph node.
struct Chord {
  Vec2 start;
  Vec2 end;
  Vec2 center() const { return 0.5 * (start + end); }
  double heading() const { return HeadingOf(end - start); }
};

// Signed curvature (1/m) of lane node `node` from its neighbours along the lane:
// the heading turn from `pred` to `succ` divided by the path length between
// their centres through the node's centre. A missing neighbour (nullptr, e.g.
// at a lane end with no predecessor) is replaced by the node itself, so the
// estimate becomes one-sided; with both missing the result is 0. For 1 m chords
// of a circle of radius R this is delta / (R sin delta), delta the angle one
// chord subtends: 1/R to within (1/R) * delta^2 / 6.
double SegmentCurvature(const Chord* pred, const Chord& node, const Chord* succ);

// ---- Quadratic Bezier -----------------------------------------------------------

// B(u) = (1-u)^2 P0 + 2u(1-u) P1 + u^2 P2, u in [0, 1]. Construction builds a
// cumulative arc-length table (kTableIntervals equal steps in u, each integrated
// by adaptively bisected 5-point Gauss-Legendre, accurate to ~1e-13 relative
// even for hairpin curves), so ArcLengthAt / PointAtArcLength are cheap and
// consistent with each other. Straight curves (collinear control points, P1 between the
// ends) have length exactly |P2 - P0|.
class QuadraticBezier {
 public:
  static constexpr int kTableIntervals = 128;

  // The zero-length curve at the origin, tangent +x.
  QuadraticBezier() : QuadraticBezier(Vec2::Zero(), Vec2::Zero(), Vec2::Zero()) {}
  // `fallback_tangent` is the direction reported where the curve itself has
  // none (all three points coincide); zero or non-finite means "chord, else +x".
  QuadraticBezier(const Vec2& p0, const Vec2& p1, const Vec2& p2,
                  const Vec2& fallback_tangent = Vec2::Zero());

  const Vec2& p0() const { return p0_; }
  const Vec2& p1() const { return p1_; }
  const Vec2& p2() const { return p2_; }

  // u is clamped to [0, 1]; Evaluate(0) == P0 and Evaluate(1) == P2 exactly.
  Vec2 Evaluate(double u) const;
  // dB/du = 2[(1-u)(P1-P0) + u(P2-P1)] (not normalised); u clamped.
  Vec2 Derivative(double u) const;
  // d2B/du2, constant.
  Vec2 SecondDerivative() const { return 2.0 * (p0_ - 2.0 * p1_ + p2_); }
  // Unit tangent at u. Where dB/du vanishes (P1 == P0 at u = 0, P1 == P2 at
  // u = 1) the limit direction, i.e. the chord P2 - P0; where that vanishes
  // too, the fallback tangent.
  Vec2 TangentAt(double u) const;
  // Signed curvature at u (1/m), 0 where the derivative vanishes.
  double CurvatureAt(double u) const;

  // Total arc length (m).
  double length() const { return table_.back(); }
  // Arc length from P0 to B(u), u clamped to [0, 1].
  double ArcLengthAt(double u) const;
  // The u with ArcLengthAt(u) == s (to ~1e-13 m); s clamped to [0, length()].
  // Non-decreasing in s. 0 for a zero-length curve.
  double ParameterAtArcLength(double s) const;
  // The point s metres along the curve; s clamped to [0, length()], so s <= 0
  // gives P0 and s >= length() gives P2, both exactly.
  Vec2 PointAtArcLength(double s) const;
  // Unit tangent at arc length s (clamped like PointAtArcLength).
  Vec2 TangentAtArcLength(double s) const;
  // `pieces` + 1 points at equal arc-length steps from P0 to P2 (pieces >= 1),
  // with their arc lengths in `stations` when non-null.
  std::vector<Vec2> SampleByArcLength(int pieces, std::vector<double>* stations = nullptr) const;

 private:
  double Speed(double u) const { return Derivative(u).norm(); }
  // 5-point Gauss-Legendre integral of Speed over [a, b].
  double GaussLegendre(double a, double b) const;
  // Adaptive integral of Speed over [a, b], times scale_.
  double Integrate(double a, double b) const;

  Vec2 p0_, p1_, p2_;
  Vec2 fallback_tangent_;
  double scale_ = 1.0;  // 1, or the exact-length correction for straight curves.
  std::vector<double> table_;  // table_[k] = arc length at u = k / kTableIntervals.
};

// ---- Trajectory proposal (supp. A) ------------------------------------------------

// Which rule of MakeBezierProposal produced the curve (see its comment).
enum class ProposalRule {
  kTangentIntersection,  // P1 = intersection of the two tangent lines.
  kStartTangent,         // Fallback: P1 = P0 + 0.5 ((P2 - P0) . t0) t0.
  kStraightChord,        // Fallback: P1 = (P0 + P2) / 2.
  kStationary,           // Goal within kStationaryDistance: the point P0.
};
std::string_view ProposalRuleName(ProposalRule rule);

struct BezierProposal {
  QuadraticBezier curve;
  ProposalRule rule = ProposalRule::kStationary;
};

// Goals closer than this to the actor (m) make a stationary proposal.
inline constexpr double kStationaryDistance = 1e-3;
// The tangent intersection is used only when both control legs |P1 - P0| and
// |P2 - P1| are at most this multiple of the chord |P2 - P0|. Turns of up to 90
// degrees always pass (their legs are shorter than the chord); sharper turns
// pass while the parabola stays compact, which admits U-turns but rejects the
// near-antiparallel headings whose intersection runs off towards infinity.
inline constexpr double kMaxLegToChord = 2.0;
// ... and only when its tightest bend has at least this radius (m). A leg of
// millimetres (a goal just short of the tangent intersection, facing back)
// otherwise packs a hairpin into a point that no Frenet frame can follow.
// 0.1 m is far below any road user's turning radius, so the limit removes
// only such numerically degenerate curves.
inline constexpr double kMinProposalRadius = 0.1;

// Supp. A's proposal from the actor's pose (position, tangent = heading
// direction) to the goal pose. Tangent vectors need not be unit; a zero one
// means "unknown" and is replaced by the chord direction. Rules, in order:
//  1. kStationary: |goal - start| < kStationaryDistance. P0 = P1 = P2 = start
//     (the sub-millimetre goal offset is noise), tangent = start tangent, so
//     the rollout stays put facing the actor's heading.
//  2. kTangentIntersection: the tangent lines start + l t0 and goal - m t2 meet
//     with l > 0 and m > 0 (the curve leaves forwards along t0 and arrives
//     forwards along t2) and both legs satisfy kMaxLegToChord. Then B'(0) is a
//     positive multiple of t0 and B'(1) of t2: the boundary conditions hold
//     exactly. Its tightest bend must have a radius >= kMinProposalRadius.
//  3. kStartTangent: otherwise — parallel tangents (straight ahead, lane
//     change), intersection behind the start (l <= 0) or beyond the goal
//     (m <= 0), legs too long — provided the goal is ahead, (goal - start) . t0
//     > 0. P1 sits on the start tangent line half way to the goal's
//     projection, so the start tangent (the observed heading, more reliable
//     than a predicted one) is kept, the goal heading is not, and progress
//     along the chord is monotone. Straight ahead this is the chord midpoint.
//  4. kStraightChord: the goal is not ahead of the actor and rule 2 failed: a
//     straight line to the goal (no heading matches; any curve honouring the
//     start heading would have to backtrack).
// Errors: InvalidArgument when any input is non-finite.
absl::StatusOr<BezierProposal> MakeBezierProposal(const Vec2& start, const Vec2& start_tangent,
                                                  const Vec2& goal, const Vec2& goal_tangent);
// The same with headings in radians.
absl::StatusOr<BezierProposal> MakeBezierProposalFromHeadings(const Vec2& start,
                                                              double start_heading,
                                                              const Vec2& goal,
                                                              double goal_heading);

// ---- Constant-acceleration rollout (supp. A) -----------------------------------------

// Distance along the curve over time. Supp. A: a = 2 (L - v0 T) / T^2, so that
// s(T) = v0 T + a T^2 / 2 = L. That profile's speed at T is 2L/T - v0, negative
// when v0 T > 2L (the actor is too fast for so short a curve): then instead it
// decelerates uniformly to a stop exactly at the curve end, a = -v0^2 / (2L),
// at stop_time = 2L / v0 < T, and stays there. Either way the speed never goes
// negative and s(t) never decreases. A zero-length curve with v0 > 0 stops at
// once (stop_time = 0, acceleration reported as 0).
struct AccelerationProfile {
  double length = 0.0;        // L, m.
  double initial_speed = 0.0; // v0, m/s (>= 0).
  double horizon = 0.0;       // T, s.
  double acceleration = 0.0;  // m/s^2 while moving.
  std::optional<double> stop_time;  // Set when the stop rule applies.

  // s(t), clamped to [0, L]; t <= 0 gives 0. ArcLength(horizon) == L exactly.
  double ArcLength(double t) const;
  // ds/dt at t (>= 0); Speed(0) == v0.
  double Speed(double t) const;
};
// Errors: InvalidArgument for non-finite arguments, length < 0 or horizon <= 0.
// A negative v0 is clamped to 0 (a speed is a magnitude; filter noise below
// zero should not fail a request).
absl::StatusOr<AccelerationProfile> MakeAccelerationProfile(double length, double v0,
                                                            double horizon);

struct Rollout {
  AccelerationProfile profile;
  std::vector<double> times;        // t_k = T k / N, k = 1..N (s); t_N == T.
  std::vector<double> arc_lengths;  // s(t_k), non-decreasing, s(t_N) == L.
  std::vector<double> speeds;       // ds/dt at t_k, >= 0.
  std::vector<Vec2> positions;      // curve.PointAtArcLength(s(t_k)); last == P2.
  std::vector<double> headings;     // Heading of the curve tangent at s(t_k).
};
// Waypoints at N = num_steps equal steps dt = horizon / N over (0, horizon]
// (30 steps over 3 s in the paper's Argoverse setting). Errors as
// MakeAccelerationProfile, and InvalidArgument for num_steps < 1.
absl::StatusOr<Rollout> RolloutConstantAcceleration(const QuadraticBezier& curve, double v0,
                                                    double horizon, int num_steps);

// ---- Frenet frame ---------------------------------------------------------------------

// (s, d) coordinates along a polyline reference: s is the station (arc length)
// along the reference, d the signed lateral offset, > 0 to the left.
//
// The map is FromFrenet(s, d) = c(s) + d * n(s), with c(s) the polyline and
// n(s) a unit normal that rotates continuously: at each vertex it is the left
// normal of the bisector of the two adjacent segments (FromCurve: the curve's
// own normal there), and inside a segment the normalised linear blend of its
// two vertex normals. (Per-segment normals would make the map discontinuous at
// vertices and non-invertible inside bends.) So for a dense sampling of a
// smooth curve, (s, d) is that curve's Frenet coordinate up to the chord sag.
// Beyond the ends the reference continues straight, perpendicular to the end
// vertex normals (the first / last segment of a plain polyline, the curve's
// end tangents for FromCurve): s < 0 and s > length() are well defined.
//
// ToFrenet inverts FromFrenet exactly (to rounding) inside the valid band:
// |d| below the radius at which neighbouring normals cross (about the local
// radius of curvature on the inside of a bend; unbounded on the outside and on
// straight parts). Outside the band it still returns finite values — the
// candidate with the smallest |d| — but the round trip no longer holds.
class FrenetFrame {
 public:
  // The reference through `points` with stations = cumulative chord length.
  // Consecutive duplicates (closer than 1e-9 m) are dropped. Errors:
  // InvalidArgument for fewer than two distinct points, non-finite points, or a
  // polyline that turns back on itself (adjacent segments antiparallel).
  static absl::StatusOr<FrenetFrame> FromPolyline(const std::vector<Vec2>& points);
  // The same with caller-given stations (strictly increasing, one per point),
  // e.g. the curve's own arc lengths; no duplicates are dropped.
  static absl::StatusOr<FrenetFrame> FromPolylineWithStations(const std::vector<Vec2>& points,
                                                              const std::vector<double>& stations);
  // A dense sampling of `curve` (pieces of at most `max_spacing` m), whose
  // stations are the curve's own arc lengths — so a rollout waypoint at arc
  // length s sits at station s. A zero-length curve gives the straight line
  // through P0 along its tangent, station 0 at P0. Errors as FromPolyline
  // (a backtracking curve) and for max_spacing <= 0.
  static absl::StatusOr<FrenetFrame> FromCurve(const QuadraticBezier& curve,
                                               double max_spacing = 0.25);

  // Station of the last vertex (the first is 0 for FromPolyline / FromCurve).
  double length() const { return stations_.back(); }
  double start_station() const { return stations_.front(); }
  const std::vector<Vec2>& points() const { return points_; }
  const std::vector<double>& stations() const { return stations_; }

  // (s, d) -> x, y.
  Vec2 FromFrenet(double s, double d) const;
  Vec2 FromFrenet(const Vec2& sd) const { return FromFrenet(sd.x(), sd.y()); }
  // x, y -> (s, d) as a Vec2 (x = s, y = d).
  Vec2 ToFrenet(const Vec2& point) const;
  // Unit left normal n(s) of the frame at station s, and the unit tangent
  // perpendicular to it (continuous in s, unlike the chord directions).
  Vec2 TangentAt(double s) const;
  Vec2 NormalAt(double s) const;

 private:
  FrenetFrame() = default;
  // Empty `vertex_normals` means chord bisectors.
  static absl::StatusOr<FrenetFrame> Build(std::vector<Vec2> points, std::vector<double> stations,
                                           std::vector<Vec2> vertex_normals);
  // Segment index for station s (clamped to the valid range).
  int SegmentFor(double s) const;

  std::vector<Vec2> points_;
  std::vector<double> stations_;
  std::vector<Vec2> segment_tangents_;  // Unit, one per segment.
  std::vector<Vec2> vertex_normals_;    // Unit, one per vertex.
  Vec2 start_tangent_, end_tangent_;    // Directions of the straight extensions.
};

// The refinement head's decoding (supp. A): waypoint k of a proposal sits at
// station waypoint_s[k] on `frame`; the head predicts residuals (ds, dd) per
// waypoint (x = ds, y = dd); the refined point is FromFrenet(s + ds, dd).
// Errors: InvalidArgument when the two spans differ in length.
absl::StatusOr<std::vector<Vec2>> ApplyFrenetResiduals(const FrenetFrame& frame,
                                                       std::span<const double> waypoint_s,
                                                       std::span<const Vec2> residuals);
// The training target that inverts ApplyFrenetResiduals: for each ground-truth
// point, (s_gt - waypoint_s[k], d_gt) with (s_gt, d_gt) = ToFrenet(gt). Errors
// as ApplyFrenetResiduals.
absl::StatusOr<std::vector<Vec2>> FrenetResiduals(const FrenetFrame& frame,
                                                  std::span<const double> waypoint_s,
                                                  std::span<const Vec2> ground_truth);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_GEOMETRY_H_
