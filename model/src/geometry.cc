#include "lanercnn/model/geometry.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_format.h"

namespace lanercnn::model {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

// 5-point Gauss-Legendre on [-1, 1]: exact for polynomials up to degree 9, and
// |B'(u)| (the square root of a quadratic) is smooth enough on a 1/128 step
// that the table is accurate to rounding for every non-cusped curve.
constexpr std::array<double, 5> kGaussNodes = {-0.9061798459386640, -0.5384693101056831, 0.0,
                                               0.5384693101056831, 0.9061798459386640};
constexpr std::array<double, 5> kGaussWeights = {0.2369268850561891, 0.4786286704993665,
                                                 0.5688888888888889, 0.4786286704993665,
                                                 0.2369268850561891};

bool Finite(const Vec2& v) { return std::isfinite(v.x()) && std::isfinite(v.y()); }

// Unit vector of v, or nullopt when v is zero / too short to have a direction.
std::optional<Vec2> Normalized(const Vec2& v, double min_norm = 1e-12) {
  const double n = v.norm();
  if (!(n > min_norm) || !std::isfinite(n)) return std::nullopt;
  return Vec2(v / n);
}

}  // namespace

// ---- Conversions ------------------------------------------------------------------

std::vector<Vec2> ToVec2s(const mapdb::Polyline& line) {
  std::vector<Vec2> out;
  out.reserve(line.size());
  for (const auto& p : line) out.push_back(ToVec2(p));
  return out;
}

mapdb::Polyline ToPolyline(const std::vector<Vec2>& points) {
  mapdb::Polyline out;
  out.reserve(points.size());
  for (const auto& p : points) out.push_back(ToPoint2(p));
  return out;
}

// ---- Headings ---------------------------------------------------------------------

double WrapAngle(double angle) {
  if (!std::isfinite(angle)) return angle;
  double r = std::remainder(angle, kTwoPi);  // [-pi, pi]
  if (r <= -kPi) r += kTwoPi;
  return r;
}

double HeadingDifference(double from, double to) { return WrapAngle(to - from); }

double HeadingOf(const Vec2& v) {
  if (v.x() == 0.0 && v.y() == 0.0) return 0.0;
  return std::atan2(v.y(), v.x());
}

Vec2 HeadingVector(double heading) { return Vec2(std::cos(heading), std::sin(heading)); }

// ---- Curvature --------------------------------------------------------------------

double ThreePointCurvature(const Vec2& a, const Vec2& b, const Vec2& c) {
  const Vec2 ab = b - a;
  const Vec2 bc = c - b;
  const double den = ab.norm() * bc.norm() * (c - a).norm();
  if (!(den > 0.0)) return 0.0;
  const double k = 2.0 * Cross(ab, bc) / den;
  return std::isfinite(k) ? k : 0.0;
}

double PolylineCurvature(std::span<const Vec2> points, int i) {
  const int n = static_cast<int>(points.size());
  if (n < 3 || i < 0 || i >= n) return 0.0;
  const int j = std::clamp(i, 1, n - 2);
  return ThreePointCurvature(points[j - 1], points[j], points[j + 1]);
}

double SegmentCurvature(const Chord* pred, const Chord& node, const Chord* succ) {
  if (pred == nullptr && succ == nullptr) return 0.0;
  const Chord& a = pred != nullptr ? *pred : node;
  const Chord& b = succ != nullptr ? *succ : node;
  const double path = (node.center() - a.center()).norm() + (b.center() - node.center()).norm();
  if (!(path > 0.0)) return 0.0;
  return HeadingDifference(a.heading(), b.heading()) / path;
}

// ---- QuadraticBezier --------------------------------------------------------------

QuadraticBezier::QuadraticBezier(const Vec2& p0, const Vec2& p1, const Vec2& p2,
                                 const Vec2& fallback_tangent)
    : p0_(p0), p1_(p1), p2_(p2) {
  if (auto t = Normalized(fallback_tangent); t && Finite(fallback_tangent)) {
    fallback_tangent_ = *t;
  } else if (auto c = Normalized(p2 - p0)) {
    fallback_tangent_ = *c;
  } else {
    fallback_tangent_ = Vec2(1.0, 0.0);
  }

  table_.assign(kTableIntervals + 1, 0.0);
  for (int k = 0; k < kTableIntervals; ++k) {
    table_[k + 1] = table_[k] + Integrate(static_cast<double>(k) / kTableIntervals,
                                          static_cast<double>(k + 1) / kTableIntervals);
  }

  // A straight curve's length is the chord; rescaling the table (by ~1e-15)
  // makes it exactly so, which keeps a = 2(L - v0 T)/T^2 exactly 0 for an actor
  // whose speed already covers a straight proposal.
  const Vec2 chord = p2 - p0;
  const Vec2 leg0 = p1 - p0;
  const Vec2 leg1 = p2 - p1;
  const double d = chord.norm();
  if (d > 0.0 && table_.back() > 0.0 &&
      std::abs(Cross(leg0, chord)) <= 1e-12 * leg0.norm() * d && leg0.dot(chord) >= 0.0 &&
      leg1.dot(chord) >= 0.0) {
    scale_ = d / table_.back();
    for (double& s : table_) s *= scale_;
    table_.back() = d;
  }
}

Vec2 QuadraticBezier::Evaluate(double u) const {
  if (!(u > 0.0)) return p0_;
  if (u >= 1.0) return p2_;
  const double v = 1.0 - u;
  return v * v * p0_ + 2.0 * u * v * p1_ + u * u * p2_;
}

Vec2 QuadraticBezier::Derivative(double u) const {
  u = std::clamp(u, 0.0, 1.0);
  return 2.0 * ((1.0 - u) * (p1_ - p0_) + u * (p2_ - p1_));
}

Vec2 QuadraticBezier::TangentAt(double u) const {
  const double ref = (p1_ - p0_).norm() + (p2_ - p1_).norm();
  if (ref > 0.0) {
    const Vec2 d = Derivative(u);
    if (d.norm() > 1e-12 * ref) return d.normalized();
    if (auto c = Normalized(p2_ - p0_, 1e-12 * ref)) return *c;
  }
  return fallback_tangent_;
}

double QuadraticBezier::CurvatureAt(double u) const {
  const double ref = (p1_ - p0_).norm() + (p2_ - p1_).norm();
  const Vec2 d = Derivative(u);
  const double n = d.norm();
  if (!(ref > 0.0) || n <= 1e-12 * ref) return 0.0;
  return Cross(d, SecondDerivative()) / (n * n * n);
}

double QuadraticBezier::GaussLegendre(double a, double b) const {
  const double half = 0.5 * (b - a);
  const double mid = 0.5 * (a + b);
  double sum = 0.0;
  for (size_t i = 0; i < kGaussNodes.size(); ++i) {
    sum += kGaussWeights[i] * Speed(mid + half * kGaussNodes[i]);
  }
  return sum * half;
}

double QuadraticBezier::Integrate(double a, double b) const {
  // Adaptive bisection: a curve whose speed nearly vanishes (P1 close to P0 or
  // P2, a hairpin) has a square-root branch point next to [0, 1], where one
  // fixed rule per table step would lose digits.
  const double ref = (p1_ - p0_).norm() + (p2_ - p1_).norm();
  const double tol = 1e-15 * 2.0 * ref;  // Per unit of u; |B'| <= 2 ref.
  struct Piece {
    double a, b, whole;
    int depth;
  };
  std::array<Piece, 64> stack;
  int top = 0;
  stack[top++] = {a, b, GaussLegendre(a, b), 0};
  double sum = 0.0;
  while (top > 0) {
    const Piece p = stack[--top];
    const double m = 0.5 * (p.a + p.b);
    const double left = GaussLegendre(p.a, m);
    const double right = GaussLegendre(m, p.b);
    if (p.depth >= 30 || top + 2 > static_cast<int>(stack.size()) ||
        std::abs(left + right - p.whole) <= tol * (p.b - p.a)) {
      sum += left + right;
    } else {
      stack[top++] = {m, p.b, right, p.depth + 1};
      stack[top++] = {p.a, m, left, p.depth + 1};
    }
  }
  return sum * scale_;
}

double QuadraticBezier::ArcLengthAt(double u) const {
  if (!(u > 0.0)) return 0.0;
  if (u >= 1.0) return length();
  const int k = std::min(static_cast<int>(u * kTableIntervals), kTableIntervals - 1);
  return table_[k] + Integrate(static_cast<double>(k) / kTableIntervals, u);
}

double QuadraticBezier::ParameterAtArcLength(double s) const {
  const double total = length();
  if (!(total > 0.0) || !(s > 0.0)) return 0.0;
  if (s >= total) return 1.0;
  // Interval k with table_[k] <= s < table_[k + 1].
  const int k = std::clamp(
      static_cast<int>(std::upper_bound(table_.begin(), table_.end(), s) - table_.begin()) - 1, 0,
      kTableIntervals - 1);
  const double u_lo = static_cast<double>(k) / kTableIntervals;
  const double u_hi = static_cast<double>(k + 1) / kTableIntervals;
  const double target = s - table_[k];
  const double piece = table_[k + 1] - table_[k];
  if (!(piece > 0.0)) return u_lo;
  // Safeguarded Newton on f(u) = integral(u_lo, u) - target, which is monotone:
  // a Newton step leaving the bracket is replaced by bisection.
  double lo = u_lo;
  double hi = u_hi;
  double u = u_lo + (u_hi - u_lo) * std::clamp(target / piece, 0.0, 1.0);
  const double tol = 4.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, total);
  for (int iter = 0; iter < 60; ++iter) {
    const double f = Integrate(u_lo, u) - target;
    if (std::abs(f) <= tol) break;
    if (f > 0.0) {
      hi = u;
    } else {
      lo = u;
    }
    if (hi - lo <= 1e-17) break;
    const double speed = Speed(u) * scale_;
    double next = speed > 0.0 ? u - f / speed : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    u = next;
  }
  return u;
}

Vec2 QuadraticBezier::PointAtArcLength(double s) const {
  if (!(s > 0.0)) return p0_;
  if (s >= length()) return p2_;
  return Evaluate(ParameterAtArcLength(s));
}

Vec2 QuadraticBezier::TangentAtArcLength(double s) const {
  return TangentAt(ParameterAtArcLength(std::clamp(s, 0.0, length())));
}

std::vector<Vec2> QuadraticBezier::SampleByArcLength(int pieces,
                                                     std::vector<double>* stations) const {
  pieces = std::max(pieces, 1);
  std::vector<Vec2> out;
  out.reserve(pieces + 1);
  if (stations != nullptr) {
    stations->clear();
    stations->reserve(pieces + 1);
  }
  const double total = length();
  for (int k = 0; k <= pieces; ++k) {
    const double s = k == pieces ? total : total * k / pieces;
    out.push_back(PointAtArcLength(s));
    if (stations != nullptr) stations->push_back(s);
  }
  return out;
}

// ---- Trajectory proposal ------------------------------------------------------------

std::string_view ProposalRuleName(ProposalRule rule) {
  switch (rule) {
    case ProposalRule::kTangentIntersection: return "tangent_intersection";
    case ProposalRule::kStartTangent: return "start_tangent";
    case ProposalRule::kStraightChord: return "straight_chord";
    case ProposalRule::kStationary: return "stationary";
  }
  return "unknown";
}

absl::StatusOr<BezierProposal> MakeBezierProposal(const Vec2& start, const Vec2& start_tangent,
                                                  const Vec2& goal, const Vec2& goal_tangent) {
  if (!Finite(start) || !Finite(start_tangent) || !Finite(goal) || !Finite(goal_tangent)) {
    return absl::InvalidArgumentError("MakeBezierProposal: non-finite pose");
  }
  const Vec2 chord = goal - start;
  const double dist = chord.norm();
  const Vec2 start_dir = Normalized(start_tangent).value_or(Vec2(1.0, 0.0));
  if (dist < kStationaryDistance) {
    return BezierProposal{QuadraticBezier(start, start, start, start_dir),
                          ProposalRule::kStationary};
  }
  const Vec2 chord_dir = chord / dist;
  const Vec2 t0 = Normalized(start_tangent).value_or(chord_dir);
  const Vec2 t2 = Normalized(goal_tangent).value_or(chord_dir);

  // start + l t0 == goal - m t2  <=>  l t0 + m t2 == chord.
  const double denom = Cross(t0, t2);
  if (std::abs(denom) > 1e-9) {  // |sin| of the angle between the headings.
    const double l = Cross(chord, t2) / denom;
    const double m = Cross(t0, chord) / denom;
    if (l > 0.0 && m > 0.0 && l <= kMaxLegToChord * dist && m <= kMaxLegToChord * dist) {
      QuadraticBezier curve(start, start + l * t0, goal, t0);
      // The tightest bend sits where |B'| is smallest (B'' is constant).
      const Vec2 d0 = 2.0 * (curve.p1() - curve.p0()), dd = curve.SecondDerivative();
      const double u_min = std::clamp(-d0.dot(dd) / std::max(dd.squaredNorm(), 1e-300), 0.0, 1.0);
      if (std::abs(curve.CurvatureAt(u_min)) <= 1.0 / kMinProposalRadius) {
        return BezierProposal{std::move(curve), ProposalRule::kTangentIntersection};
      }
    }
  }
  const double ahead = chord.dot(t0);
  if (ahead > 0.0) {
    return BezierProposal{QuadraticBezier(start, start + 0.5 * ahead * t0, goal, t0),
                          ProposalRule::kStartTangent};
  }
  return BezierProposal{QuadraticBezier(start, 0.5 * (start + goal), goal, t0),
                        ProposalRule::kStraightChord};
}

absl::StatusOr<BezierProposal> MakeBezierProposalFromHeadings(const Vec2& start,
                                                              double start_heading,
                                                              const Vec2& goal,
                                                              double goal_heading) {
  if (!std::isfinite(start_heading) || !std::isfinite(goal_heading)) {
    return absl::InvalidArgumentError("MakeBezierProposal: non-finite heading");
  }
  return MakeBezierProposal(start, HeadingVector(start_heading), goal,
                            HeadingVector(goal_heading));
}

// ---- Constant-acceleration rollout --------------------------------------------------

double AccelerationProfile::ArcLength(double t) const {
  if (!(t > 0.0)) return 0.0;
  const double end = stop_time.value_or(horizon);
  if (t >= end) return length;
  const double s = initial_speed * t + 0.5 * acceleration * t * t;
  return std::clamp(s, 0.0, length);
}

double AccelerationProfile::Speed(double t) const {
  if (!(t > 0.0)) return initial_speed;
  if (stop_time && t >= *stop_time) return 0.0;
  if (t > horizon) return 0.0;  // The proposal ends at the horizon.
  return std::max(0.0, initial_speed + acceleration * t);
}

absl::StatusOr<AccelerationProfile> MakeAccelerationProfile(double length, double v0,
                                                            double horizon) {
  if (!std::isfinite(length) || !std::isfinite(v0) || !std::isfinite(horizon)) {
    return absl::InvalidArgumentError("MakeAccelerationProfile: non-finite argument");
  }
  if (length < 0.0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("MakeAccelerationProfile: negative length %g", length));
  }
  if (!(horizon > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("MakeAccelerationProfile: horizon %g must be positive", horizon));
  }
  AccelerationProfile p;
  p.length = length;
  p.initial_speed = std::max(0.0, v0);
  p.horizon = horizon;
  const double v = p.initial_speed;
  if (v * horizon > 2.0 * length) {
    // Supp. A's a would make the speed negative before T: stop at the end.
    if (length > 0.0) {
      p.acceleration = -v * v / (2.0 * length);
      p.stop_time = 2.0 * length / v;
    } else {
      p.acceleration = 0.0;
      p.stop_time = 0.0;
    }
  } else {
    p.acceleration = 2.0 * (length - v * horizon) / (horizon * horizon);
  }
  return p;
}

absl::StatusOr<Rollout> RolloutConstantAcceleration(const QuadraticBezier& curve, double v0,
                                                    double horizon, int num_steps) {
  if (num_steps < 1) {
    return absl::InvalidArgumentError(
        absl::StrFormat("RolloutConstantAcceleration: num_steps %d < 1", num_steps));
  }
  auto profile = MakeAccelerationProfile(curve.length(), v0, horizon);
  if (!profile.ok()) return profile.status();
  Rollout r;
  r.profile = *profile;
  r.times.reserve(num_steps);
  r.arc_lengths.reserve(num_steps);
  r.speeds.reserve(num_steps);
  r.positions.reserve(num_steps);
  r.headings.reserve(num_steps);
  double prev_s = 0.0;
  for (int k = 1; k <= num_steps; ++k) {
    // t_N is T itself, not T * N / N, so s(t_N) takes the exact-L branch.
    const double t = k == num_steps ? horizon : horizon * k / num_steps;
    // max() guards the last-ulp wobble of v0 t + a t^2 / 2 near a stop.
    const double s = std::max(prev_s, r.profile.ArcLength(t));
    prev_s = s;
    r.times.push_back(t);
    r.arc_lengths.push_back(s);
    r.speeds.push_back(r.profile.Speed(t));
    r.positions.push_back(curve.PointAtArcLength(s));
    r.headings.push_back(HeadingOf(curve.TangentAtArcLength(s)));
  }
  return r;
}

// ---- FrenetFrame --------------------------------------------------------------------

absl::StatusOr<FrenetFrame> FrenetFrame::FromPolyline(const std::vector<Vec2>& points) {
  std::vector<Vec2> kept;
  std::vector<double> stations;
  kept.reserve(points.size());
  stations.reserve(points.size());
  for (const Vec2& p : points) {
    if (!Finite(p)) return absl::InvalidArgumentError("FrenetFrame: non-finite point");
    if (!kept.empty()) {
      const double step = (p - kept.back()).norm();
      if (step <= 1e-9) continue;
      stations.push_back(stations.back() + step);
    } else {
      stations.push_back(0.0);
    }
    kept.push_back(p);
  }
  return Build(std::move(kept), std::move(stations), {});
}

absl::StatusOr<FrenetFrame> FrenetFrame::FromPolylineWithStations(
    const std::vector<Vec2>& points, const std::vector<double>& stations) {
  return Build(points, stations, {});
}

absl::StatusOr<FrenetFrame> FrenetFrame::FromCurve(const QuadraticBezier& curve,
                                                   double max_spacing) {
  if (!(max_spacing > 0.0) || !std::isfinite(max_spacing)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("FrenetFrame::FromCurve: max_spacing %g must be positive", max_spacing));
  }
  const double total = curve.length();
  if (!(total > 1e-9)) {
    const Vec2 p = curve.p0();
    return Build({p, p + curve.TangentAt(0.0)}, {0.0, 1.0}, {});
  }
  constexpr int kMaxPieces = 4096;
  const int pieces =
      static_cast<int>(std::clamp(std::ceil(total / max_spacing), 1.0, double{kMaxPieces}));
  // Stations uniform in arc length; each is inverted to its curve parameter
  // once and the point and tangent come from the parameter (cheap).
  struct Sample {
    double s, u;
    Vec2 tangent;
  };
  auto sample = [&curve, total](double st) {
    const double u = curve.ParameterAtArcLength(std::clamp(st, 0.0, total));
    return Sample{st, u, curve.TangentAt(u)};
  };
  // Pieces are split further until the tangent turns by at most kMaxTurn
  // across each: at a hairpin's apex (curvature radius below the spacing) a
  // chord could otherwise point more than 90 degrees away from the curve's
  // tangent and the blended normals would fold over.
  constexpr double kMaxTurn = 0.35;   // Radians, about 20 degrees.
  constexpr double kMinPiece = 1e-6;  // Metres.
  std::vector<Sample> samples = {sample(0.0)};
  std::function<void(const Sample&, const Sample&, int)> refine = [&](const Sample& a,
                                                                      const Sample& b, int depth) {
    const double turn = std::abs(HeadingDifference(HeadingOf(a.tangent), HeadingOf(b.tangent)));
    if (turn > kMaxTurn && b.s - a.s > kMinPiece && depth < 24 &&
        samples.size() < static_cast<size_t>(4 * kMaxPieces)) {
      const Sample mid = sample(0.5 * (a.s + b.s));
      refine(a, mid, depth + 1);
      refine(mid, b, depth + 1);
      return;
    }
    samples.push_back(b);
  };
  for (int k = 1; k <= pieces; ++k) {
    const Sample previous = samples.back();
    refine(previous, k == pieces ? sample(total) : sample(total * k / pieces), 0);
  }
  std::vector<double> stations;
  std::vector<Vec2> points;
  // The curve's own normals rather than chord bisectors: the frame is then the
  // curve's Frenet frame at every vertex, and the extensions leave along the
  // exact end tangents instead of the last chord's direction.
  std::vector<Vec2> normals;
  stations.reserve(samples.size());
  points.reserve(samples.size());
  normals.reserve(samples.size());
  for (const Sample& q : samples) {
    stations.push_back(q.s);
    points.push_back(curve.Evaluate(q.u));
    normals.push_back(LeftNormal(q.tangent));
  }
  return Build(std::move(points), std::move(stations), std::move(normals));
}

absl::StatusOr<FrenetFrame> FrenetFrame::Build(std::vector<Vec2> points,
                                               std::vector<double> stations,
                                               std::vector<Vec2> vertex_normals) {
  if (points.size() < 2) {
    return absl::InvalidArgumentError("FrenetFrame: needs at least two distinct points");
  }
  if (points.size() != stations.size()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "FrenetFrame: %d points but %d stations", points.size(), stations.size()));
  }
  const size_t n = points.size();
  FrenetFrame f;
  f.segment_tangents_.reserve(n - 1);
  for (size_t i = 0; i < n; ++i) {
    if (!Finite(points[i]) || !std::isfinite(stations[i])) {
      return absl::InvalidArgumentError("FrenetFrame: non-finite point or station");
    }
    if (i == 0) continue;
    if (!(stations[i] > stations[i - 1])) {
      return absl::InvalidArgumentError("FrenetFrame: stations must increase strictly");
    }
    auto t = Normalized(points[i] - points[i - 1], 1e-9);
    if (!t) {
      return absl::InvalidArgumentError(
          absl::StrFormat("FrenetFrame: points %d and %d coincide", i - 1, i));
    }
    f.segment_tangents_.push_back(*t);
  }
  if (!vertex_normals.empty()) {
    if (vertex_normals.size() != n) {
      return absl::InvalidArgumentError("FrenetFrame: one normal per point expected");
    }
    for (size_t i = 0; i < n; ++i) {
      // Each normal must lie on the left of the segments it touches (within
      // 90 degrees of their left normals) for the blend to stay non-zero.
      if ((i > 0 && vertex_normals[i].dot(LeftNormal(f.segment_tangents_[i - 1])) <= 0.0) ||
          (i + 1 < n && vertex_normals[i].dot(LeftNormal(f.segment_tangents_[i])) <= 0.0)) {
        return absl::InvalidArgumentError(
            absl::StrFormat("FrenetFrame: the reference turns back on itself at point %d", i));
      }
    }
    f.vertex_normals_ = std::move(vertex_normals);
  } else {
    f.vertex_normals_.reserve(n);
    f.vertex_normals_.push_back(LeftNormal(f.segment_tangents_.front()));
    for (size_t i = 1; i + 1 < n; ++i) {
      auto bisector = Normalized(f.segment_tangents_[i - 1] + f.segment_tangents_[i], 1e-9);
      if (!bisector) {
        return absl::InvalidArgumentError(
            absl::StrFormat("FrenetFrame: the polyline turns back on itself at point %d", i));
      }
      f.vertex_normals_.push_back(LeftNormal(*bisector));
    }
    f.vertex_normals_.push_back(LeftNormal(f.segment_tangents_.back()));
  }
  f.start_tangent_ = RightNormal(f.vertex_normals_.front());
  f.end_tangent_ = RightNormal(f.vertex_normals_.back());
  f.points_ = std::move(points);
  f.stations_ = std::move(stations);
  return f;
}

int FrenetFrame::SegmentFor(double s) const {
  const int segments = static_cast<int>(points_.size()) - 1;
  const int i =
      static_cast<int>(std::upper_bound(stations_.begin(), stations_.end(), s) - stations_.begin()) -
      1;
  return std::clamp(i, 0, segments - 1);
}

namespace {
// The blended unit normal of a segment at fraction tau (see FrenetFrame).
Vec2 BlendNormal(const Vec2& n0, const Vec2& n1, const Vec2& segment_tangent, double tau) {
  const Vec2 m = (1.0 - tau) * n0 + tau * n1;
  // Adjacent vertex normals are less than 180 degrees apart, so m is non-zero
  // for any polyline Build accepts; the guard only covers rounding.
  return Normalized(m, 1e-12).value_or(LeftNormal(segment_tangent));
}
}  // namespace

Vec2 FrenetFrame::FromFrenet(double s, double d) const {
  if (s <= stations_.front()) {
    return points_.front() + (s - stations_.front()) * start_tangent_ + d * vertex_normals_.front();
  }
  if (s >= stations_.back()) {
    return points_.back() + (s - stations_.back()) * end_tangent_ + d * vertex_normals_.back();
  }
  const int i = SegmentFor(s);
  const double tau = (s - stations_[i]) / (stations_[i + 1] - stations_[i]);
  const Vec2 c = points_[i] + tau * (points_[i + 1] - points_[i]);
  return c + d * BlendNormal(vertex_normals_[i], vertex_normals_[i + 1], segment_tangents_[i], tau);
}

Vec2 FrenetFrame::NormalAt(double s) const {
  if (s <= stations_.front()) return vertex_normals_.front();
  if (s >= stations_.back()) return vertex_normals_.back();
  const int i = SegmentFor(s);
  const double tau = (s - stations_[i]) / (stations_[i + 1] - stations_[i]);
  return BlendNormal(vertex_normals_[i], vertex_normals_[i + 1], segment_tangents_[i], tau);
}

Vec2 FrenetFrame::TangentAt(double s) const {
  return RightNormal(NormalAt(s));
}

Vec2 FrenetFrame::ToFrenet(const Vec2& q) const {
  double best_s = 0.0;
  double best_d = 0.0;
  bool found = false;
  auto consider = [&](double s, double d) {
    if (!found || std::abs(d) < std::abs(best_d)) {
      best_s = s;
      best_d = d;
      found = true;
    }
  };

  // The straight extensions beyond either end.
  {
    const Vec2 w = q - points_.front();
    const double along = w.dot(start_tangent_);
    if (along <= 0.0) consider(stations_.front() + along, w.dot(vertex_normals_.front()));
  }
  {
    const Vec2 w = q - points_.back();
    const double along = w.dot(end_tangent_);
    if (along >= 0.0) consider(stations_.back() + along, w.dot(vertex_normals_.back()));
  }

  // Segment i: q - p_i = tau e + d' m(tau), m(tau) = n_i + tau (n_{i+1} - n_i).
  // Crossing with m(tau) removes d': A tau^2 + B tau + C = 0 with the
  // coefficients below; each root in [0, 1] is a candidate foot.
  constexpr double kTauSlack = 1e-12;
  const size_t segments = points_.size() - 1;
  for (size_t i = 0; i < segments; ++i) {
    const Vec2 w = q - points_[i];
    const Vec2 e = points_[i + 1] - points_[i];
    const Vec2& n0 = vertex_normals_[i];
    const Vec2& n1 = vertex_normals_[i + 1];
    const Vec2 dn = n1 - n0;
    const double a = Cross(e, dn);
    const double b = Cross(e, n0) - Cross(w, dn);
    const double c = -Cross(w, n0);
    std::array<double, 2> roots{};
    int root_count = 0;
    if (std::abs(a) <= 1e-15 * std::abs(b)) {
      if (b != 0.0) roots[root_count++] = -c / b;
    } else {
      const double disc = b * b - 4.0 * a * c;
      if (disc >= 0.0) {
        const double qq = -0.5 * (b + std::copysign(std::sqrt(disc), b));
        if (qq != 0.0) {
          roots[root_count++] = c / qq;
          roots[root_count++] = qq / a;
        } else {
          roots[root_count++] = 0.0;  // b == 0 and c == 0.
        }
      }
    }
    for (int r = 0; r < root_count; ++r) {
      double tau = roots[r];
      if (!std::isfinite(tau) || tau < -kTauSlack || tau > 1.0 + kTauSlack) continue;
      tau = std::clamp(tau, 0.0, 1.0);
      const Vec2 m = BlendNormal(n0, n1, segment_tangents_[i], tau);
      const double d = (w - tau * e).dot(m);
      consider(stations_[i] + tau * (stations_[i + 1] - stations_[i]), d);
    }
  }

  if (!found) {
    // Only reachable through rounding at a seam; the nearest vertex keeps the
    // answer finite.
    size_t nearest = 0;
    for (size_t i = 1; i < points_.size(); ++i) {
      if ((q - points_[i]).squaredNorm() < (q - points_[nearest]).squaredNorm()) nearest = i;
    }
    return Vec2(stations_[nearest], (q - points_[nearest]).dot(vertex_normals_[nearest]));
  }
  return Vec2(best_s, best_d);
}

// ---- Refinement residuals -----------------------------------------------------------

absl::StatusOr<std::vector<Vec2>> ApplyFrenetResiduals(const FrenetFrame& frame,
                                                       std::span<const double> waypoint_s,
                                                       std::span<const Vec2> residuals) {
  if (waypoint_s.size() != residuals.size()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "ApplyFrenetResiduals: %d waypoints but %d residuals", waypoint_s.size(),
        residuals.size()));
  }
  std::vector<Vec2> out;
  out.reserve(waypoint_s.size());
  for (size_t k = 0; k < waypoint_s.size(); ++k) {
    out.push_back(frame.FromFrenet(waypoint_s[k] + residuals[k].x(), residuals[k].y()));
  }
  return out;
}

absl::StatusOr<std::vector<Vec2>> FrenetResiduals(const FrenetFrame& frame,
                                                  std::span<const double> waypoint_s,
                                                  std::span<const Vec2> ground_truth) {
  if (waypoint_s.size() != ground_truth.size()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "FrenetResiduals: %d waypoints but %d ground-truth points", waypoint_s.size(),
        ground_truth.size()));
  }
  std::vector<Vec2> out;
  out.reserve(waypoint_s.size());
  for (size_t k = 0; k < waypoint_s.size(); ++k) {
    const Vec2 sd = frame.ToFrenet(ground_truth[k]);
    out.push_back(Vec2(sd.x() - waypoint_s[k], sd.y()));
  }
  return out;
}

}  // namespace lanercnn::model
