// OpenDRIVE reference-line and lane-offset maths, kept apart from the XML so
// that it can be checked against closed forms (tests/mapdb/opendrive_geometry_test.cc).
//
// A ReferenceLine is a road's <planView>: geometry records laid end to end,
// each evaluated at a distance ds along it. Promises:
//  - line and arc are closed forms (the arc in a form that stays exact as the
//    curvature goes to zero);
//  - spiral (a clothoid, curvature linear in s) is integrated with 8-point
//    Gauss-Legendre on pieces over which the heading turns by at most 0.2 rad:
//    position error below 1e-9 m for any spiral a road can hold;
//  - poly3 and paramPoly3 are evaluated at true arc length: the parameter is
//    found from ds by a table of Gauss-Legendre arc lengths and a bracketed
//    Newton step (error below 1e-9 m). Where a paramPoly3's own arc length
//    differs from the record's @length, ds is scaled so that the record still
//    ends at the curve's end.
// PiecewiseCubic is a laneOffset / width / border profile: cubic records, each
// valid from its start until the next one starts.
// Sampling: StationsFor chooses s values no more than 1 m apart whose chords
// deviate from the sampled curve by at most kMaxChordErrorM, given a bound on
// the curve's curvature.
// Private to mapdb.
#ifndef LANERCNN_MAPDB_SRC_OPENDRIVE_GEOMETRY_H_
#define LANERCNN_MAPDB_SRC_OPENDRIVE_GEOMETRY_H_

#include <algorithm>
#include <cmath>
#include <vector>

#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::mapdb::opendrive {

// The sampling contract of the importer (docs/importers.md, "OpenDRIVE").
inline constexpr double kMaxSampleStepM = 1.0;
inline constexpr double kMaxChordErrorM = 0.01;
// Below this step the chord bound is given up (radius under ~3 cm, never a
// real road): it keeps hostile curvatures from producing billions of points.
inline constexpr double kMinSampleStepM = 0.05;

struct Pose {
  double x = 0.0;
  double y = 0.0;
  double hdg = 0.0;  // Radians, counter-clockwise from +x.
};

enum class GeometryKind { kLine, kArc, kSpiral, kPoly3, kParamPoly3 };

struct GeometryRecord {
  GeometryKind kind = GeometryKind::kLine;
  double s = 0.0;  // Start of the record along the road.
  double x = 0.0;
  double y = 0.0;
  double hdg = 0.0;
  double length = 0.0;
  double curvature = 0.0;   // arc
  double curv_start = 0.0;  // spiral
  double curv_end = 0.0;
  // poly3: v(u) = a + b u + c u^2 + d u^3 in the record's local (u, v) frame.
  double a = 0.0, b = 0.0, c = 0.0, d = 0.0;
  // paramPoly3: u(p), v(p) cubics; p in [0, 1] when normalized, else [0, length].
  double au = 0.0, bu = 0.0, cu = 0.0, du = 0.0;
  double av = 0.0, bv = 0.0, cv = 0.0, dv = 0.0;
  bool normalized = true;
};

// One geometry record, ready to evaluate (poly3/paramPoly3 keep an arc-length table).
class GeometryEvaluator {
 public:
  explicit GeometryEvaluator(const GeometryRecord& record);
  // The pose at ds in [0, length] (clamped) from the record's start.
  Pose At(double ds) const;
  // An upper estimate of |curvature| over the record.
  double MaxAbsCurvature() const { return max_abs_curvature_; }
  // The curve's own arc length (paramPoly3), or the record's length.
  double curve_length() const { return curve_length_; }
  const GeometryRecord& record() const { return record_; }

 private:
  // Parametric cubics (poly3 becomes u(p) = p): position and derivative.
  void LocalAt(double p, double& u, double& v, double& du, double& dv) const;
  double Speed(double p) const;
  double ArcBetween(double p0, double p1) const;
  double ParamAtArc(double arc) const;

  GeometryRecord record_;
  double max_abs_curvature_ = 0.0;
  double curve_length_ = 0.0;
  double param_end_ = 0.0;
  std::vector<double> table_param_;  // Parameter at table knots.
  std::vector<double> table_arc_;    // Arc length from p = 0 to each knot.
};

// A road's reference line: records sorted by s.
class ReferenceLine {
 public:
  explicit ReferenceLine(std::vector<GeometryRecord> records);
  bool empty() const { return pieces_.empty(); }
  // Pose at road coordinate s (clamped to the records' span).
  Pose At(double s) const;
  // The end of the last record.
  double end_s() const;
  // Largest |curvature| estimate of the records that overlap [s0, s1].
  double MaxAbsCurvature(double s0, double s1) const;
  // Start of every record (where curvature may jump), ascending.
  std::vector<double> RecordStarts() const;
  const std::vector<GeometryEvaluator>& pieces() const { return pieces_; }

 private:
  size_t PieceAt(double s) const;
  std::vector<GeometryEvaluator> pieces_;
};

struct CubicRecord {
  double s = 0.0;  // Where the record starts (road s, or sOffset in its section).
  double a = 0.0, b = 0.0, c = 0.0, d = 0.0;
};

class PiecewiseCubic {
 public:
  PiecewiseCubic() = default;
  // Sorted by s (stable: of two records at one s, the later one wins, as a
  // reader walking the file would end up with).
  explicit PiecewiseCubic(std::vector<CubicRecord> records);
  bool empty() const { return records_.empty(); }
  // Value at s; before the first record the first record's a (0 when empty).
  double At(double s) const;
  // Bounds on |first| and |second derivative| over [s0, s1].
  double MaxAbsFirstDerivative(double s0, double s1) const;
  double MaxAbsSecondDerivative(double s0, double s1) const;
  const std::vector<CubicRecord>& records() const { return records_; }

 private:
  std::vector<CubicRecord> records_;
};

// Step, at most max_step, whose chord deviates from a curve of curvature
// <= `curvature` by at most max_chord (the sagitta of a circle of radius
// 1 / curvature; about sqrt(8 * max_chord / curvature)).
double ChordStep(double curvature, double max_chord = kMaxChordErrorM,
                 double max_step = kMaxSampleStepM);

// Ascending s values from s0 to s1 (both included), every break strictly
// inside kept, the gaps filled evenly with steps <= step(a, b) for the
// interval [a, b] between breaks.
template <typename StepFn>
std::vector<double> Stations(double s0, double s1, std::vector<double> breaks, StepFn step);

// Signed heading change along a polyline, radians (left positive).
double HeadingChange(const Polyline& line);

// ---- implementation of the template ----
template <typename StepFn>
std::vector<double> Stations(double s0, double s1, std::vector<double> breaks, StepFn step) {
  std::vector<double> knots{s0};
  for (double b : breaks) {
    if (b > s0 + 1e-9 && b < s1 - 1e-9) knots.push_back(b);
  }
  knots.push_back(s1);
  std::sort(knots.begin(), knots.end());
  std::vector<double> out;
  for (size_t i = 0; i + 1 < knots.size(); ++i) {
    const double a = knots[i], b = knots[i + 1];
    if (b - a <= 1e-9) continue;
    const double h = step(a, b);
    // The count is clamped as a double: a hostile span / step would not fit an int.
    const double pieces = std::ceil((b - a) / h - 1e-9);
    const int n = pieces >= 1.0 ? static_cast<int>(std::min(pieces, 1e7)) : 1;
    for (int k = 0; k < n; ++k) out.push_back(a + (b - a) * k / n);
  }
  out.push_back(s1);
  return out;
}

}  // namespace lanercnn::mapdb::opendrive

#endif  // LANERCNN_MAPDB_SRC_OPENDRIVE_GEOMETRY_H_
