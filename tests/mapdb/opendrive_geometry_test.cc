// Tests of the OpenDRIVE reference-line maths against closed forms: arcs on
// their circle, the clothoid against its power series, poly3 and paramPoly3
// against direct evaluation at numerically integrated arc length, cubic
// profiles at record boundaries, and the sampling step's chord bound.
// The header is private to mapdb (mapdb/src); no other target needs it.
#include "opendrive_geometry.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "gtest/gtest.h"

namespace lanercnn::mapdb::opendrive {
namespace {

constexpr double kPi = std::numbers::pi;

double Factorial(int n) {
  double f = 1.0;
  for (int i = 2; i <= n; ++i) f *= i;
  return f;
}

// The clothoid x(s) = int cos(a t^2), y(s) = int sin(a t^2), a = rate / 2,
// by its power series (converges fast for a s^2 of a few radians).
Point2 ClothoidSeries(double rate, double s) {
  const double a = 0.5 * rate;
  double x = 0.0, y = 0.0;
  for (int n = 0; n < 30; ++n) {
    const double sign = n % 2 == 0 ? 1.0 : -1.0;
    x += sign * std::pow(a, 2 * n) * std::pow(s, 4 * n + 1) / (Factorial(2 * n) * (4 * n + 1));
    y += sign * std::pow(a, 2 * n + 1) * std::pow(s, 4 * n + 3) /
         (Factorial(2 * n + 1) * (4 * n + 3));
  }
  return {x, y};
}

// Composite Simpson of (cos, sin)(theta(t)) on [0, s]: the reference for
// spirals that start curved (no simple series).
template <typename Theta>
Point2 IntegrateHeading(Theta theta, double s, int n = 200000) {
  const double h = s / n;
  double x = 0.0, y = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double w = (i == 0 || i == n) ? 1.0 : (i % 2 == 1 ? 4.0 : 2.0);
    x += w * std::cos(theta(i * h));
    y += w * std::sin(theta(i * h));
  }
  return {x * h / 3.0, y * h / 3.0};
}

// Arc length of a parametric curve (du, dv) over [0, p1], composite Simpson.
template <typename D>
double ArcLength(D speed, double p1, int n = 200000) {
  const double h = p1 / n;
  double sum = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double w = (i == 0 || i == n) ? 1.0 : (i % 2 == 1 ? 4.0 : 2.0);
    sum += w * speed(i * h);
  }
  return sum * h / 3.0;
}

GeometryRecord Record(GeometryKind kind, double x, double y, double hdg, double length) {
  GeometryRecord r;
  r.kind = kind;
  r.x = x;
  r.y = y;
  r.hdg = hdg;
  r.length = length;
  return r;
}

TEST(OpenDriveGeometryTest, LineRunsAlongItsHeading) {
  const GeometryEvaluator line(Record(GeometryKind::kLine, 1, 2, kPi / 6, 10));
  const Pose p = line.At(4);
  EXPECT_NEAR(p.x, 1 + 4 * std::cos(kPi / 6), 1e-12);
  EXPECT_NEAR(p.y, 2 + 4 * std::sin(kPi / 6), 1e-12);
  EXPECT_DOUBLE_EQ(p.hdg, kPi / 6);
  // Clamped to the record.
  EXPECT_NEAR(line.At(25).x, line.At(10).x, 1e-12);
  EXPECT_EQ(line.MaxAbsCurvature(), 0.0);
}

TEST(OpenDriveGeometryTest, ArcPointsLieOnTheirCircle) {
  for (const double k : {0.02, -0.125, 1.0}) {
    GeometryRecord r = Record(GeometryKind::kArc, 3, -4, 0.7, 2 * kPi / std::abs(k));
    r.curvature = k;
    const GeometryEvaluator arc(r);
    // The centre is 1/k to the left of the start (right when k < 0).
    const double cx = 3 - std::sin(0.7) / k, cy = -4 + std::cos(0.7) / k;
    for (double ds = 0; ds <= r.length; ds += r.length / 37) {
      const Pose p = arc.At(ds);
      EXPECT_NEAR(std::hypot(p.x - cx, p.y - cy), 1 / std::abs(k), 1e-9) << "k " << k << " ds " << ds;
      EXPECT_NEAR(p.hdg, 0.7 + k * ds, 1e-12);
    }
    EXPECT_NEAR(arc.At(r.length).x, 3, 1e-9);  // A full circle closes.
    EXPECT_NEAR(arc.At(r.length).y, -4, 1e-9);
  }
}

TEST(OpenDriveGeometryTest, ArcOfVanishingCurvatureIsTheLine) {
  GeometryRecord r = Record(GeometryKind::kArc, 0, 0, 1.0, 100);
  r.curvature = 1e-15;
  const Pose p = GeometryEvaluator(r).At(100);
  EXPECT_NEAR(p.x, 100 * std::cos(1.0), 1e-9);
  EXPECT_NEAR(p.y, 100 * std::sin(1.0), 1e-9);
}

TEST(OpenDriveGeometryTest, ClothoidEndPointAndHeadingMatchTheSeries) {
  // Spirals as roads have them: transition curves to radii of 25 m ... 8 m,
  // and one that winds through 4 rad.
  struct Case {
    double k1, length;
  } cases[] = {{0.04, 50}, {-0.125, 5.585053606381855}, {0.01, 100}, {0.2, 40}};
  for (const Case& c : cases) {
    GeometryRecord r = Record(GeometryKind::kSpiral, 0, 0, 0, c.length);
    r.curv_start = 0;
    r.curv_end = c.k1;
    const GeometryEvaluator spiral(r);
    const double rate = c.k1 / c.length;
    for (const double ds : {c.length * 0.3, c.length * 0.77, c.length}) {
      const Point2 want = ClothoidSeries(rate, ds);
      const Pose got = spiral.At(ds);
      EXPECT_NEAR(got.x, want.x, 1e-9) << "k1 " << c.k1 << " ds " << ds;
      EXPECT_NEAR(got.y, want.y, 1e-9) << "k1 " << c.k1 << " ds " << ds;
      EXPECT_NEAR(got.hdg, 0.5 * rate * ds * ds, 1e-12);
    }
  }
}

TEST(OpenDriveGeometryTest, SpiralStartingCurvedMatchesIntegrationAndIsPlacedByItsPose) {
  GeometryRecord r = Record(GeometryKind::kSpiral, 10, 20, -0.4, 60);
  r.curv_start = 0.05;
  r.curv_end = -0.02;
  const GeometryEvaluator spiral(r);
  const double rate = (r.curv_end - r.curv_start) / r.length;
  const Point2 local = IntegrateHeading(
      [&](double t) { return r.curv_start * t + 0.5 * rate * t * t; }, r.length);
  const Pose got = spiral.At(r.length);
  EXPECT_NEAR(got.x, 10 + local.x * std::cos(-0.4) - local.y * std::sin(-0.4), 1e-9);
  EXPECT_NEAR(got.y, 20 + local.x * std::sin(-0.4) + local.y * std::cos(-0.4), 1e-9);
  EXPECT_NEAR(got.hdg, -0.4 + 0.05 * 60 + 0.5 * rate * 60 * 60, 1e-12);
  EXPECT_DOUBLE_EQ(spiral.MaxAbsCurvature(), 0.05);
}

TEST(OpenDriveGeometryTest, SpiralOfConstantCurvatureIsTheArc) {
  GeometryRecord s = Record(GeometryKind::kSpiral, 0, 0, 0.3, 30);
  s.curv_start = s.curv_end = 0.04;
  GeometryRecord a = Record(GeometryKind::kArc, 0, 0, 0.3, 30);
  a.curvature = 0.04;
  for (double ds = 0; ds <= 30; ds += 2.5) {
    EXPECT_NEAR(GeometryEvaluator(s).At(ds).x, GeometryEvaluator(a).At(ds).x, 1e-9);
    EXPECT_NEAR(GeometryEvaluator(s).At(ds).y, GeometryEvaluator(a).At(ds).y, 1e-9);
  }
}

TEST(OpenDriveGeometryTest, Poly3IsEvaluatedAtArcLength) {
  GeometryRecord r = Record(GeometryKind::kPoly3, 5, 5, kPi / 2, 0);
  r.a = 0.5, r.b = 0.1, r.c = 0.01, r.d = -0.0004;
  auto v = [&](double u) { return r.a + u * (r.b + u * (r.c + u * r.d)); };
  auto dv = [&](double u) { return r.b + u * (2 * r.c + u * 3 * r.d); };
  const double u_end = 20;
  r.length = ArcLength([&](double u) { return std::hypot(1.0, dv(u)); }, u_end);
  const GeometryEvaluator poly(r);
  // The end is v(u_end) in the record's frame (rotated by 90 degrees).
  const Pose end = poly.At(r.length);
  EXPECT_NEAR(end.x, 5 - v(u_end), 1e-8);
  EXPECT_NEAR(end.y, 5 + u_end, 1e-8);
  EXPECT_NEAR(end.hdg, kPi / 2 + std::atan(dv(u_end)), 1e-9);
  // Halfway along the arc: the point is on the curve and the arc up to it is half.
  const Pose mid = poly.At(r.length / 2);
  const double u = mid.y - 5;
  EXPECT_NEAR(5 - v(u), mid.x, 1e-9);
  EXPECT_NEAR(ArcLength([&](double q) { return std::hypot(1.0, dv(q)); }, u), r.length / 2, 1e-8);
  // Starts at v(0) = a beside the start point, not at it.
  EXPECT_NEAR(poly.At(0).x, 5 - 0.5, 1e-12);
}

TEST(OpenDriveGeometryTest, ParamPoly3NormalizedAndArcLengthMatchDirectEvaluation) {
  // The S-bend of the parampoly3.xodr fixture.
  GeometryRecord n = Record(GeometryKind::kParamPoly3, 10, 20, 0.5, 0);
  n.bu = 40, n.cv = 10, n.dv = -5;
  n.normalized = true;
  auto speed_n = [](double p) { return std::hypot(40.0, 20 * p - 15 * p * p); };
  n.length = ArcLength(speed_n, 1.0);
  const GeometryEvaluator pn(n);
  EXPECT_NEAR(pn.curve_length(), n.length, 1e-9);
  const Pose end = pn.At(n.length);
  EXPECT_NEAR(end.x, 10 + 40 * std::cos(0.5) - 5 * std::sin(0.5), 1e-9);
  EXPECT_NEAR(end.y, 20 + 40 * std::sin(0.5) + 5 * std::cos(0.5), 1e-9);
  EXPECT_NEAR(end.hdg, 0.5 + std::atan2(5.0, 40.0), 1e-9);
  // At a quarter of the arc the parameter p satisfies arc(p) = length / 4.
  const Pose q = pn.At(n.length / 4);
  const double c = std::cos(0.5), s = std::sin(0.5);
  const double u = (q.x - 10) * c + (q.y - 20) * s;  // Back into the record's frame.
  const double vv = -(q.x - 10) * s + (q.y - 20) * c;
  const double p = u / 40;
  EXPECT_NEAR(vv, 10 * p * p - 5 * p * p * p, 1e-9);
  EXPECT_NEAR(ArcLength(speed_n, p), n.length / 4, 1e-8);

  GeometryRecord a = Record(GeometryKind::kParamPoly3, 0, 0, 0, 30);
  a.bu = 1, a.cv = -0.001;
  a.normalized = false;  // p in [0, 30].
  const GeometryEvaluator pa(a);
  EXPECT_NEAR(pa.At(30).x, 30, 1e-9);
  EXPECT_NEAR(pa.At(30).y, -0.9, 1e-9);
  EXPECT_NEAR(pa.At(30).hdg, std::atan(-0.06), 1e-9);
  EXPECT_NEAR(pa.MaxAbsCurvature(), 1.25 * 0.002, 1e-4);
}

TEST(OpenDriveGeometryTest, ReferenceLinePicksTheRecordHoldingS) {
  GeometryRecord first = Record(GeometryKind::kLine, 0, 0, 0, 10);
  GeometryRecord second = Record(GeometryKind::kArc, 10, 0, 0, 5);
  second.s = 10;
  second.curvature = 0.1;
  const ReferenceLine line({second, first});  // Out of order on purpose.
  EXPECT_NEAR(line.At(4).x, 4, 1e-12);
  EXPECT_NEAR(line.At(10).x, 10, 1e-12);
  EXPECT_NEAR(line.At(15).hdg, 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(line.end_s(), 15);
  EXPECT_DOUBLE_EQ(line.MaxAbsCurvature(0, 9), 0.0);
  EXPECT_DOUBLE_EQ(line.MaxAbsCurvature(9, 11), 0.1);
  EXPECT_EQ(line.RecordStarts(), (std::vector<double>{0, 10}));
}

TEST(OpenDriveGeometryTest, CubicProfilesSwitchRecordsAtTheirStarts) {
  // A lane width as OpenDRIVE writes it: 3.0 widening by 1 cm/m, then 3.6 flat from 60 m.
  const PiecewiseCubic width({{60, 3.6, 0, 0, 0}, {0, 3.0, 0.01, 0, 0}});
  EXPECT_DOUBLE_EQ(width.At(0), 3.0);
  EXPECT_NEAR(width.At(59.999999), 3.6, 1e-7);  // Continuous at the switch.
  EXPECT_DOUBLE_EQ(width.At(60), 3.6);
  EXPECT_DOUBLE_EQ(width.At(100), 3.6);
  EXPECT_DOUBLE_EQ(width.At(-5), 3.0);  // Before the first record: its a.
  const PiecewiseCubic curved({{0, 0, 0, 0.5, 0.1}});
  EXPECT_NEAR(curved.At(2), 0.5 * 4 + 0.1 * 8, 1e-12);
  EXPECT_NEAR(curved.MaxAbsSecondDerivative(0, 2), 1.0 + 0.6 * 2, 1e-12);
  EXPECT_EQ(PiecewiseCubic().At(3), 0.0);
}

TEST(OpenDriveGeometryTest, ChordStepKeepsTheSagittaWithinTheBound) {
  for (const double k : {1e-4, 0.01, 0.08, 0.125, 0.5, 5.0}) {
    const double h = ChordStep(k);
    EXPECT_LE(h, kMaxSampleStepM);
    // Sagitta of a chord h on a circle of radius 1/k.
    const double r = 1 / k;
    const double sagitta = r - std::sqrt(r * r - 0.25 * h * h);
    EXPECT_LE(sagitta, kMaxChordErrorM * 1.0001) << "k " << k;
  }
  EXPECT_EQ(ChordStep(0.0), kMaxSampleStepM);
  EXPECT_EQ(ChordStep(std::nan("")), kMaxSampleStepM);
  EXPECT_EQ(ChordStep(1e9), kMinSampleStepM);
}

TEST(OpenDriveGeometryTest, StationsKeepBreaksAndNeverStepFartherThanAsked) {
  const auto st = Stations(0, 10, {2.5, 7, 20, -1}, [](double, double) { return 1.0; });
  EXPECT_EQ(st.front(), 0);
  EXPECT_EQ(st.back(), 10);
  EXPECT_NE(std::find(st.begin(), st.end(), 2.5), st.end());
  EXPECT_NE(std::find(st.begin(), st.end(), 7.0), st.end());
  for (size_t i = 1; i < st.size(); ++i) {
    EXPECT_GT(st[i], st[i - 1]);
    EXPECT_LE(st[i] - st[i - 1], 1.0 + 1e-12);
  }
}

TEST(OpenDriveGeometryTest, HeadingChangeOfAQuarterCircle) {
  Polyline quarter;
  for (int i = 0; i <= 90; ++i) {
    const double a = i * kPi / 180;
    quarter.push_back({std::sin(a), 1 - std::cos(a)});
  }
  EXPECT_NEAR(HeadingChange(quarter), kPi / 2 - kPi / 180, 1e-9);
}

}  // namespace
}  // namespace lanercnn::mapdb::opendrive
