// Decoding geometry on its own: Bezier proposals (supp. A's boundary
// conditions and every degenerate fallback), arc length, the constant-
// acceleration rollout, the Frenet frame and the curvature helpers. Expected
// values are closed forms computed independently of the code under test.
#include "lanercnn/model/geometry.h"

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace lanercnn::model {
namespace {

constexpr double kPi = std::numbers::pi;

// Closed-form length of a quadratic Bezier: the integral of
// sqrt(A u^2 + B u + C) over [0, 1], for non-collinear control points.
double ClosedFormLength(const Vec2& p0, const Vec2& p1, const Vec2& p2) {
  const Vec2 b = 2.0 * (p1 - p0);
  const Vec2 a = 2.0 * (p0 - 2.0 * p1 + p2);
  const double qa = a.dot(a);
  const double qb = 2.0 * a.dot(b);
  const double qc = b.dot(b);
  auto f = [&](double u) {
    const double q = std::sqrt(qa * u * u + qb * u + qc);
    return (2.0 * qa * u + qb) * q / (4.0 * qa) +
           (4.0 * qa * qc - qb * qb) / (8.0 * std::pow(qa, 1.5)) *
               std::log(2.0 * std::sqrt(qa) * q + 2.0 * qa * u + qb);
  };
  return f(1.0) - f(0.0);
}

double AngleError(double a, double b) { return std::abs(HeadingDifference(a, b)); }

bool AllFinite(const QuadraticBezier& c) {
  return c.p0().allFinite() && c.p1().allFinite() && c.p2().allFinite() &&
         std::isfinite(c.length());
}

// ---- Headings ------------------------------------------------------------------

TEST(WrapAngleTest, MapsIntoHalfOpenInterval) {
  EXPECT_EQ(WrapAngle(0.0), 0.0);
  EXPECT_EQ(WrapAngle(kPi), kPi);
  EXPECT_EQ(WrapAngle(-kPi), kPi);  // -pi is outside (-pi, pi].
  EXPECT_NEAR(WrapAngle(3.0 * kPi), kPi, 1e-12);
  EXPECT_NEAR(WrapAngle(-1.5 * kPi), 0.5 * kPi, 1e-12);
  EXPECT_NEAR(WrapAngle(2.0 * kPi + 0.1), 0.1, 1e-12);
  EXPECT_NEAR(WrapAngle(-7.0), -7.0 + 2.0 * kPi, 1e-12);
  EXPECT_NEAR(HeadingDifference(3.0, -3.0), 2.0 * kPi - 6.0, 1e-12);
  EXPECT_EQ(HeadingOf(Vec2::Zero()), 0.0);
  EXPECT_NEAR(HeadingOf(Vec2(-1.0, 1.0)), 0.75 * kPi, 1e-15);
}

TEST(ConversionTest, RoundTripsPoint2) {
  const mapdb::Point2 p{3.25, -7.5};
  EXPECT_EQ(ToPoint2(ToVec2(p)), p);
  const mapdb::Polyline line{{0, 0}, {1, 2}, {3, 5}};
  EXPECT_EQ(ToPolyline(ToVec2s(line)), line);
}

// ---- QuadraticBezier ------------------------------------------------------------

TEST(BezierTest, EndpointsAreExact) {
  const Vec2 p0(1.3, -2.7), p1(8.1, 4.4), p2(-3.9, 11.2);
  const QuadraticBezier c(p0, p1, p2);
  EXPECT_EQ(c.Evaluate(0.0), p0);
  EXPECT_EQ(c.Evaluate(1.0), p2);
  EXPECT_EQ(c.Evaluate(-0.5), p0);
  EXPECT_EQ(c.Evaluate(1.5), p2);
  EXPECT_EQ(c.PointAtArcLength(0.0), p0);
  EXPECT_EQ(c.PointAtArcLength(c.length()), p2);
  EXPECT_EQ(c.PointAtArcLength(c.length() + 10.0), p2);
  EXPECT_EQ(c.PointAtArcLength(-1.0), p0);
  EXPECT_EQ(c.Derivative(0.0), 2.0 * (p1 - p0));
  EXPECT_EQ(c.Derivative(1.0), 2.0 * (p2 - p1));
  const Vec2 mid = 0.25 * p0 + 0.5 * p1 + 0.25 * p2;
  EXPECT_NEAR((c.Evaluate(0.5) - mid).norm(), 0.0, 1e-14);
}

TEST(BezierTest, StraightLengthIsTheDistance) {
  const Vec2 p0(1.0, 2.0), p2(31.0, 42.0);  // 50 m apart, direction (0.6, 0.8).
  // P1 at a quarter: a straight curve with non-uniform speed in u.
  const QuadraticBezier c(p0, p0 + 0.25 * (p2 - p0), p2);
  EXPECT_EQ(c.length(), 50.0);
  const QuadraticBezier uniform(p0, 0.5 * (p0 + p2), p2);
  EXPECT_EQ(uniform.length(), 50.0);
  for (double s = 0.0; s <= 50.0; s += 0.37) {
    const Vec2 expected = p0 + s * Vec2(0.6, 0.8);
    EXPECT_NEAR((c.PointAtArcLength(s) - expected).norm(), 0.0, 1e-9) << "s=" << s;
    EXPECT_NEAR(c.ArcLengthAt(c.ParameterAtArcLength(s)), s, 1e-10);
    EXPECT_NEAR(c.TangentAtArcLength(s).x(), 0.6, 1e-12);
    EXPECT_NEAR(c.TangentAtArcLength(s).y(), 0.8, 1e-12);
  }
}

TEST(BezierTest, CurvedLengthMatchesClosedForm) {
  struct Case {
    Vec2 p0, p1, p2;
  };
  const std::vector<Case> cases = {
      {{0, 0}, {10, 0}, {10, 10}},
      {{0, 0}, {30, 2}, {35, 20}},
      {{-4, 7}, {-3.9, 7.2}, {12, -8}},  // P1 close to P0: sharp start.
  };
  for (const auto& k : cases) {
    const QuadraticBezier c(k.p0, k.p1, k.p2);
    const double exact = ClosedFormLength(k.p0, k.p1, k.p2);
    EXPECT_NEAR(c.length(), exact, 1e-9 * exact);
    double prev_u = -1.0;
    for (int i = 0; i <= 200; ++i) {
      const double s = c.length() * i / 200.0;
      const double u = c.ParameterAtArcLength(s);
      EXPECT_GE(u, prev_u);
      prev_u = u;
      EXPECT_NEAR(c.ArcLengthAt(u), s, 1e-10);
    }
    // The arc length up to u, against the closed form of the sub-curve
    // [0, u] (de Casteljau split: control points P0, lerp(P0,P1,u), B(u)).
    const double u = 0.37;
    const Vec2 q1 = k.p0 + u * (k.p1 - k.p0);
    EXPECT_NEAR(c.ArcLengthAt(u), ClosedFormLength(k.p0, q1, c.Evaluate(u)), 1e-9);
  }
}

TEST(BezierTest, CurvatureOfTheUnitParabolaVertex) {
  // B(u) = (2u - 1, (2u - 1)^2): the parabola y = x^2, curvature 2 at the vertex.
  const QuadraticBezier c({-1, 1}, {0, -1}, {1, 1});
  EXPECT_NEAR(c.CurvatureAt(0.5), 2.0, 1e-12);
  const QuadraticBezier mirrored({1, 1}, {0, -1}, {-1, 1});  // Traversed right-turning.
  EXPECT_NEAR(mirrored.CurvatureAt(0.5), -2.0, 1e-12);
}

TEST(BezierTest, ZeroLengthCurveUsesFallbackTangent) {
  const QuadraticBezier c({3, 4}, {3, 4}, {3, 4}, Vec2(0, 2));
  EXPECT_EQ(c.length(), 0.0);
  EXPECT_EQ(c.PointAtArcLength(5.0), Vec2(3, 4));
  EXPECT_EQ(c.TangentAtArcLength(0.0), Vec2(0, 1));
  EXPECT_EQ(QuadraticBezier().TangentAt(0.5), Vec2(1, 0));
}

// ---- Proposals --------------------------------------------------------------------

struct PoseCase {
  Vec2 start;
  double start_heading;
  Vec2 goal;
  double goal_heading;
};

TEST(ProposalTest, BoundaryConditionsHold) {
  const std::vector<PoseCase> cases = {
      {{0, 0}, 0.0, {20, 8}, 0.6},
      {{5, -3}, 1.2, {-4, 18}, 2.4},
      {{0, 0}, 0.0, {15, -15}, -kPi / 2},
      {{10, 10}, -2.5, {-5, -2}, -1.9},
      {{0, 0}, 0.0, {0, 10}, 0.75 * kPi},  // U-turn, legs within the reach limit.
  };
  for (const auto& k : cases) {
    SCOPED_TRACE(testing::Message() << "goal " << k.goal.transpose());
    auto p = MakeBezierProposalFromHeadings(k.start, k.start_heading, k.goal, k.goal_heading);
    ASSERT_TRUE(p.ok()) << p.status();
    EXPECT_EQ(p->rule, ProposalRule::kTangentIntersection);
    const QuadraticBezier& c = p->curve;
    EXPECT_EQ(c.Evaluate(0.0), k.start);
    EXPECT_EQ(c.Evaluate(1.0), k.goal);
    EXPECT_LT(AngleError(HeadingOf(c.Derivative(0.0)), k.start_heading), 1e-9);
    EXPECT_LT(AngleError(HeadingOf(c.Derivative(1.0)), k.goal_heading), 1e-9);
    EXPECT_LT(AngleError(HeadingOf(c.TangentAtArcLength(0.0)), k.start_heading), 1e-9);
    EXPECT_LT(AngleError(HeadingOf(c.TangentAtArcLength(c.length())), k.goal_heading), 1e-9);
    // P1 lies on both tangent lines (the intersection): zero cross products.
    EXPECT_NEAR(Cross(c.p1() - k.start, HeadingVector(k.start_heading)), 0.0, 1e-9);
    EXPECT_NEAR(Cross(k.goal - c.p1(), HeadingVector(k.goal_heading)), 0.0, 1e-9);
  }
}

TEST(ProposalTest, QuarterCircleControlPointIsTheTangentIntersection) {
  const double r = 12.0;
  auto p = MakeBezierProposal({0, 0}, {1, 0}, {r, r}, {0, 1});
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->rule, ProposalRule::kTangentIntersection);
  EXPECT_EQ(p->curve.p1(), Vec2(r, 0));
  // Rotated by 30 degrees and shifted: the corner of the turn moves with it.
  const double a = kPi / 6;
  const Vec2 o(3, -4);
  auto q = MakeBezierProposalFromHeadings(o, a, o + r * HeadingVector(a) + r * HeadingVector(a + kPi / 2),
                                          a + kPi / 2);
  ASSERT_TRUE(q.ok());
  EXPECT_NEAR((q->curve.p1() - (o + r * HeadingVector(a))).norm(), 0.0, 1e-12);
  // B(0.5) = (P0 + 2 P1 + P2) / 4 = (0.75 R, 0.25 R): 0.75 sqrt(2) R (~6% more
  // than R) from the circle's centre.
  EXPECT_NEAR((p->curve.Evaluate(0.5) - Vec2(0, r)).norm(), 0.75 * std::sqrt(2.0) * r, 1e-12);
}

TEST(ProposalTest, UTurnInsideReachUsesTheIntersection) {
  auto p = MakeBezierProposal({0, 0}, {1, 0}, {0, 10}, {-1, 1});
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->rule, ProposalRule::kTangentIntersection);
  EXPECT_NEAR((p->curve.p1() - Vec2(10, 0)).norm(), 0.0, 1e-12);
}

struct DegenerateCase {
  std::string name;
  Vec2 start, start_tangent, goal, goal_tangent;
  ProposalRule rule;
  Vec2 p1;  // Expected middle control point.
};

TEST(ProposalTest, APointLikeHairpinFallsBackToTheStartTangent) {
  // Seen on real data with untrained weights: the goal sits 3 mm short of the
  // tangent intersection, facing back, so the curve would turn 161 degrees
  // within millimetres.
  const Vec2 goal(35.668617380506845, 0.00095896169554091082);
  auto p = MakeBezierProposalFromHeadings(Vec2(0, 0), 0.0, goal, 2.8164248800742646);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->rule, ProposalRule::kStartTangent);
  EXPECT_TRUE(FrenetFrame::FromCurve(p->curve).ok());
  // A tight turn (apex radius 0.25 m) keeps the intersection rule.
  auto u_turn = MakeBezierProposalFromHeadings(Vec2(10, 10), -2.5, Vec2(-5, -2), -1.9);
  ASSERT_TRUE(u_turn.ok());
  EXPECT_EQ(u_turn->rule, ProposalRule::kTangentIntersection);
}

TEST(FrenetTest, FrameFollowsATightHairpin) {
  // A hairpin whose apex is sharper than the 0.25 m sampling: the pieces are
  // split until each turns by at most about 20 degrees.
  const QuadraticBezier curve(Vec2(0, 0), Vec2(4, 0.5), Vec2(0, 1));
  auto frame = FrenetFrame::FromCurve(curve);
  ASSERT_TRUE(frame.ok()) << frame.status();
  EXPECT_NEAR(frame->length(), curve.length(), 1e-9);
  const Vec2 q = frame->FromFrenet(0.5 * curve.length(), 0.0);
  EXPECT_LT((q - curve.PointAtArcLength(0.5 * curve.length())).norm(), 1e-3);
}

TEST(ProposalTest, DegenerateCasesFallBackSanely) {
  const Vec2 east(1, 0);
  const std::vector<DegenerateCase> cases = {
      {"straight ahead (parallel, collinear)", {0, 0}, east, {30, 0}, east,
       ProposalRule::kStartTangent, {15, 0}},
      {"lane change (parallel, offset)", {0, 0}, east, {30, 3.5}, east,
       ProposalRule::kStartTangent, {15, 0}},
      {"intersection behind the start", {0, 0}, east, {30, 5}, HeadingVector(0.1),
       ProposalRule::kStartTangent, {15, 0}},
      {"intersection beyond the goal", {0, 0}, east, {30, 5}, HeadingVector(-0.3),
       ProposalRule::kStartTangent, {15, 0}},
      {"goal heading points back (antiparallel)", {0, 0}, east, {30, 0}, {-1, 0},
       ProposalRule::kStartTangent, {15, 0}},
      {"legs too long, goal ahead", {0, 0}, east, {2, 8}, HeadingVector(kPi - 0.3),
       ProposalRule::kStartTangent, {1, 0}},
      {"goal behind, parallel", {0, 0}, east, {-20, 3}, east, ProposalRule::kStraightChord,
       {-10, 1.5}},
      {"goal behind, tangents diverge", {0, 0}, east, {-20, 3}, HeadingVector(0.2),
       ProposalRule::kStraightChord, {-10, 1.5}},
      {"legs too long, goal behind", {0, 0}, east, {-2, 8}, HeadingVector(kPi - 0.3),
       ProposalRule::kStraightChord, {-1, 4}},
      {"unknown start tangent", {0, 0}, {0, 0}, {10, 10}, {0, 1}, ProposalRule::kStartTangent,
       {5, 5}},
      {"zero distance", {3, 4}, {0, 1}, {3, 4}, east, ProposalRule::kStationary, {3, 4}},
      {"sub-millimetre distance", {3, 4}, {0, 1}, {3.0004, 4}, east, ProposalRule::kStationary,
       {3, 4}},
  };
  for (const auto& k : cases) {
    SCOPED_TRACE(k.name);
    auto p = MakeBezierProposal(k.start, k.start_tangent, k.goal, k.goal_tangent);
    ASSERT_TRUE(p.ok()) << p.status();
    const QuadraticBezier& c = p->curve;
    EXPECT_EQ(p->rule, k.rule) << ProposalRuleName(p->rule);
    EXPECT_TRUE(AllFinite(c));
    EXPECT_NEAR((c.p1() - k.p1).norm(), 0.0, 1e-12);
    EXPECT_EQ(c.Evaluate(0.0), k.start);
    if (p->rule == ProposalRule::kStationary) {
      EXPECT_EQ(c.p2(), k.start);
      EXPECT_EQ(c.length(), 0.0);
      EXPECT_EQ(c.TangentAt(0.0), k.start_tangent.normalized());
      continue;
    }
    EXPECT_EQ(c.Evaluate(1.0), k.goal);
    // No loop, no backtracking: progress along the chord never decreases and
    // the curve never stops (no cusp) inside (0, 1).
    const Vec2 chord = (k.goal - k.start).normalized();
    double prev = -1e-12;
    for (int i = 0; i <= 2000; ++i) {
      const double u = i / 2000.0;
      const double progress = (c.Evaluate(u) - k.start).dot(chord);
      EXPECT_GE(progress, prev - 1e-12) << "u=" << u;
      prev = progress;
      if (i > 0 && i < 2000) {
        EXPECT_GT(c.Derivative(u).norm(), 0.0);
      }
    }
    EXPECT_NEAR(prev, (k.goal - k.start).norm(), 1e-12);
    if (p->rule == ProposalRule::kStartTangent && k.start_tangent.norm() > 0) {
      EXPECT_LT(AngleError(HeadingOf(c.Derivative(0.0)), HeadingOf(k.start_tangent)), 1e-12);
    }
  }
}

TEST(ProposalTest, NonFiniteInputIsAnError) {
  const double nan = std::nan("");
  EXPECT_FALSE(MakeBezierProposal({nan, 0}, {1, 0}, {10, 0}, {1, 0}).ok());
  EXPECT_FALSE(MakeBezierProposal({0, 0}, {1, 0}, {10, 0}, {INFINITY, 0}).ok());
  EXPECT_FALSE(MakeBezierProposalFromHeadings({0, 0}, nan, {10, 0}, 0.0).ok());
}

// ---- Rollout ---------------------------------------------------------------------

QuadraticBezier StraightCurve(double length) {
  return QuadraticBezier({0, 0}, {0.5 * length, 0}, {length, 0});
}

TEST(RolloutTest, SpeedMatchingTheCurveGivesZeroAcceleration) {
  const QuadraticBezier c = StraightCurve(30.0);
  ASSERT_EQ(c.length(), 30.0);
  auto r = RolloutConstantAcceleration(c, 10.0, 3.0, 30);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->profile.acceleration, 0.0);
  EXPECT_FALSE(r->profile.stop_time.has_value());
  ASSERT_EQ(r->positions.size(), 30u);
  for (int k = 0; k < 30; ++k) {
    const double t = 0.1 * (k + 1);
    EXPECT_NEAR(r->times[k], t, 1e-12);
    EXPECT_NEAR((r->positions[k] - Vec2(10.0 * t, 0.0)).norm(), 0.0, 1e-9);
    EXPECT_EQ(r->speeds[k], 10.0);
    EXPECT_EQ(r->headings[k], 0.0);
  }
  EXPECT_EQ(r->times.back(), 3.0);
  EXPECT_EQ(r->arc_lengths.back(), 30.0);
}

TEST(RolloutTest, AcceleratesToCoverTheCurveInTime) {
  const QuadraticBezier c = StraightCurve(50.0);
  auto r = RolloutConstantAcceleration(c, 5.0, 3.0, 30);
  ASSERT_TRUE(r.ok());
  const double a = 2.0 * (50.0 - 15.0) / 9.0;
  EXPECT_NEAR(r->profile.acceleration, a, 1e-12);
  EXPECT_EQ(r->profile.Speed(0.0), 5.0);
  EXPECT_EQ(r->arc_lengths.back(), 50.0);
  EXPECT_EQ(r->positions.back(), Vec2(50, 0));
  double prev = 0.0;
  for (size_t k = 0; k < r->times.size(); ++k) {
    const double t = r->times[k];
    EXPECT_NEAR(r->arc_lengths[k], 5.0 * t + 0.5 * a * t * t, 1e-9);
    EXPECT_NEAR(r->speeds[k], 5.0 + a * t, 1e-12);
    EXPECT_GT(r->arc_lengths[k], prev);
    prev = r->arc_lengths[k];
  }
}

TEST(RolloutTest, DeceleratesWithoutStoppingWhenTheCurveIsLongEnough) {
  // v0 T / 2 = 15 < L = 20: supp. A's a applies and the speed stays positive.
  auto r = RolloutConstantAcceleration(StraightCurve(20.0), 10.0, 3.0, 30);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->profile.acceleration, -20.0 / 9.0, 1e-12);
  EXPECT_FALSE(r->profile.stop_time.has_value());
  EXPECT_NEAR(r->speeds.back(), 10.0 - 20.0 / 3.0, 1e-12);
  EXPECT_EQ(r->arc_lengths.back(), 20.0);
  // Exactly at v0 T = 2 L the speed reaches 0 at T, still without the stop rule.
  auto edge = RolloutConstantAcceleration(StraightCurve(15.0), 10.0, 3.0, 30);
  ASSERT_TRUE(edge.ok());
  EXPECT_FALSE(edge->profile.stop_time.has_value());
  EXPECT_NEAR(edge->speeds.back(), 0.0, 1e-12);
  EXPECT_EQ(edge->arc_lengths.back(), 15.0);
}

TEST(RolloutTest, StopsAtTheEndInsteadOfReversing) {
  // Supp. A's a = 2(5 - 30)/9 would reverse the actor at t = 1.8 s.
  const QuadraticBezier c = StraightCurve(5.0);
  auto r = RolloutConstantAcceleration(c, 10.0, 3.0, 30);
  ASSERT_TRUE(r.ok());
  ASSERT_TRUE(r->profile.stop_time.has_value());
  EXPECT_EQ(*r->profile.stop_time, 1.0);  // 2 L / v0.
  EXPECT_EQ(r->profile.acceleration, -10.0);  // -v0^2 / (2 L).
  EXPECT_NEAR(r->arc_lengths[4], 10.0 * 0.5 - 5.0 * 0.25, 1e-12);  // t = 0.5 s.
  double prev = 0.0;
  for (size_t k = 0; k < r->times.size(); ++k) {
    EXPECT_GE(r->speeds[k], 0.0);
    EXPECT_GE(r->arc_lengths[k], prev);
    prev = r->arc_lengths[k];
    if (r->times[k] >= 1.0 - 1e-12) {
      EXPECT_EQ(r->arc_lengths[k], 5.0) << "t=" << r->times[k];
      EXPECT_EQ(r->positions[k], Vec2(5, 0));
      EXPECT_EQ(r->speeds[k], 0.0);
    } else {
      EXPECT_LT(r->arc_lengths[k], 5.0);
      EXPECT_GT(r->speeds[k], 0.0);
    }
  }
}

TEST(RolloutTest, FollowsACurvedProposalToTheGoal) {
  auto p = MakeBezierProposalFromHeadings({0, 0}, 0.0, {20, 8}, 0.6);
  ASSERT_TRUE(p.ok());
  const QuadraticBezier& c = p->curve;
  auto r = RolloutConstantAcceleration(c, 8.0, 3.0, 30);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->arc_lengths.back(), c.length());
  EXPECT_EQ(r->positions.back(), Vec2(20, 8));
  EXPECT_LT(AngleError(r->headings.back(), 0.6), 1e-9);
  double prev_s = 0.0;
  Vec2 prev_p(0, 0);
  for (size_t k = 0; k < r->times.size(); ++k) {
    const double s = r->arc_lengths[k];
    EXPECT_NEAR(c.ArcLengthAt(c.ParameterAtArcLength(s)), s, 1e-9);
    // A chord is never longer than the arc it spans, and for these short
    // steps it is nearly as long.
    const double step = (r->positions[k] - prev_p).norm();
    EXPECT_LE(step, s - prev_s + 1e-9);
    EXPECT_GE(step, 0.99 * (s - prev_s));
    prev_s = s;
    prev_p = r->positions[k];
  }
}

TEST(RolloutTest, StationaryProposalStaysPutFacingTheActorHeading) {
  auto p = MakeBezierProposal({3, 4}, {0, 1}, {3, 4}, {1, 0});
  ASSERT_TRUE(p.ok());
  auto r = RolloutConstantAcceleration(p->curve, 5.0, 3.0, 30);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r->profile.stop_time, 0.0);
  for (size_t k = 0; k < r->times.size(); ++k) {
    EXPECT_EQ(r->positions[k], Vec2(3, 4));
    EXPECT_EQ(r->speeds[k], 0.0);
    EXPECT_NEAR(r->headings[k], kPi / 2, 1e-15);
  }
}

TEST(RolloutTest, FromRestAndBadArguments) {
  auto r = RolloutConstantAcceleration(StraightCurve(9.0), 0.0, 3.0, 3);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->profile.acceleration, 2.0);
  EXPECT_NEAR(r->arc_lengths[0], 1.0, 1e-12);
  EXPECT_NEAR(r->arc_lengths[1], 4.0, 1e-12);
  EXPECT_EQ(r->arc_lengths[2], 9.0);
  auto negative = RolloutConstantAcceleration(StraightCurve(9.0), -1.0, 3.0, 3);
  ASSERT_TRUE(negative.ok());
  EXPECT_EQ(negative->profile.initial_speed, 0.0);
  EXPECT_FALSE(RolloutConstantAcceleration(StraightCurve(9.0), 1.0, 0.0, 30).ok());
  EXPECT_FALSE(RolloutConstantAcceleration(StraightCurve(9.0), 1.0, 3.0, 0).ok());
  EXPECT_FALSE(RolloutConstantAcceleration(StraightCurve(9.0), std::nan(""), 3.0, 30).ok());
  EXPECT_FALSE(MakeAccelerationProfile(-1.0, 1.0, 3.0).ok());
}

// ---- Frenet frame ------------------------------------------------------------------

TEST(FrenetTest, StraightLineCoordinatesAndSign) {
  auto f = FrenetFrame::FromPolyline({{0, 0}, {10, 0}, {20, 0}});
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->length(), 20.0);
  EXPECT_EQ(f->ToFrenet({5, 2}), Vec2(5, 2));
  EXPECT_EQ(f->ToFrenet({5, -2}), Vec2(5, -2));   // Right of the line: d < 0.
  EXPECT_EQ(f->ToFrenet({25, 1}), Vec2(25, 1));   // Beyond the end.
  EXPECT_EQ(f->ToFrenet({-3, -1}), Vec2(-3, -1)); // Before the start.
  EXPECT_EQ(f->FromFrenet(25, 1), Vec2(25, 1));
  EXPECT_EQ(f->FromFrenet(-3, -1), Vec2(-3, -1));

  // A rotated line: heading (0.6, 0.8), so left is (-0.8, 0.6).
  auto g = FrenetFrame::FromPolyline({{1, 1}, {4, 5}, {7, 9}});
  ASSERT_TRUE(g.ok());
  const Vec2 q = Vec2(1, 1) + 7.0 * Vec2(0.6, 0.8) + 2.0 * Vec2(-0.8, 0.6);
  EXPECT_NEAR((g->ToFrenet(q) - Vec2(7, 2)).norm(), 0.0, 1e-12);
  for (double s = -4.0; s <= 14.0; s += 0.7) {
    for (double d : {-30.0, -2.5, 0.0, 0.4, 9.0}) {
      EXPECT_NEAR((g->ToFrenet(g->FromFrenet(s, d)) - Vec2(s, d)).norm(), 0.0, 1e-9);
    }
  }
}

// Points on a circle of radius r about `center`, counter-clockwise from angle
// a0 in steps of da (clockwise when da < 0).
std::vector<Vec2> CirclePoints(const Vec2& center, double r, double a0, double da, int n) {
  std::vector<Vec2> out;
  for (int i = 0; i < n; ++i) out.push_back(center + r * HeadingVector(a0 + da * i));
  return out;
}

TEST(FrenetTest, RoundTripOnACurvedPolyline) {
  // 120 degrees of a left-turning circle of radius 20, vertices 0.5 m apart.
  const double r = 20.0;
  const double da = 0.025;
  const Vec2 center(0, r);
  const auto pts = CirclePoints(center, r, -kPi / 2, da, 85);
  auto f = FrenetFrame::FromPolyline(pts);
  ASSERT_TRUE(f.ok()) << f.status();
  int checked = 0;
  for (double s = -5.0; s <= f->length() + 5.0; s += 0.37) {
    for (double d : {-10.0, -6.0, -2.5, 0.0, 1.0, 4.2, 8.0, 12.0}) {
      const Vec2 back = f->ToFrenet(f->FromFrenet(s, d));
      EXPECT_NEAR(back.x(), s, 1e-9) << "d=" << d;
      EXPECT_NEAR(back.y(), d, 1e-9) << "s=" << s;
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
  // Vertex 40: its normal points exactly at the centre (regular polygon).
  const Vec2 inward = (center - pts[40]).normalized();
  const Vec2 inside = f->ToFrenet(pts[40] + 3.0 * inward);
  EXPECT_NEAR(inside.x(), f->stations()[40], 1e-12);
  EXPECT_NEAR(inside.y(), 3.0, 1e-12);  // Centre side of a left turn: d > 0.
  EXPECT_NEAR(f->ToFrenet(pts[40] - 3.0 * inward).y(), -3.0, 1e-12);
  // The other way round: points near the curve survive x, y -> (s, d) -> x, y.
  for (double x = -6.0; x <= 22.0; x += 1.3) {
    for (double y = -4.0; y <= 30.0; y += 1.1) {
      const Vec2 q(x, y);
      if (std::abs((q - center).norm() - r) > 12.0) continue;  // Inside the band only.
      EXPECT_NEAR((f->FromFrenet(f->ToFrenet(q)) - q).norm(), 0.0, 1e-9) << q.transpose();
    }
  }
}

TEST(FrenetTest, FrameOfAProposalUsesTheCurveArcLength) {
  auto p = MakeBezierProposalFromHeadings({0, 0}, 0.0, {20, 8}, 0.6);
  ASSERT_TRUE(p.ok());
  const QuadraticBezier& c = p->curve;
  auto f = FrenetFrame::FromCurve(c, 0.25);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->length(), c.length());
  EXPECT_EQ(f->points().back(), c.p2());
  // Chord sag of a 0.25 m piece: h^2 kappa / 8 < 1e-3 m for kappa < 0.1 / m.
  for (double s = 0.0; s <= c.length(); s += 0.31) {
    EXPECT_LT((f->FromFrenet(s, 0.0) - c.PointAtArcLength(s)).norm(), 1e-3);
    const Vec2 sd = f->ToFrenet(c.PointAtArcLength(s));
    EXPECT_NEAR(sd.x(), s, 1e-3);
    EXPECT_NEAR(sd.y(), 0.0, 1e-3);
  }
  // Beyond the end the frame continues along the goal heading.
  const Vec2 ahead = f->FromFrenet(c.length() + 4.0, 0.0);
  EXPECT_NEAR((ahead - (c.p2() + 4.0 * HeadingVector(0.6))).norm(), 0.0, 1e-12);
  EXPECT_LT(AngleError(HeadingOf(f->TangentAt(c.length() + 1.0)), 0.6), 1e-12);
  EXPECT_LT(AngleError(HeadingOf(f->TangentAt(-2.0)), 0.0), 1e-12);
  // At the vertices the frame's normal is the curve's.
  for (size_t k = 0; k < f->stations().size(); k += 7) {
    const double st = f->stations()[k];
    EXPECT_NEAR((f->NormalAt(st) - LeftNormal(c.TangentAtArcLength(st))).norm(), 0.0, 1e-12);
  }
  // Round trip in the curve's frame, beyond both ends included.
  for (double s = -3.0; s <= c.length() + 3.0; s += 0.53) {
    for (double d : {-5.0, -1.0, 0.0, 2.0, 5.0}) {
      EXPECT_NEAR((f->ToFrenet(f->FromFrenet(s, d)) - Vec2(s, d)).norm(), 0.0, 1e-9);
    }
  }

  // A stationary proposal's frame is the line along the actor's heading.
  auto still = MakeBezierProposal({3, 4}, {0, 1}, {3, 4}, {1, 0});
  ASSERT_TRUE(still.ok());
  auto g = FrenetFrame::FromCurve(still->curve);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->FromFrenet(2.0, 1.0), Vec2(2, 6));
  EXPECT_EQ(g->ToFrenet({2, 6}), Vec2(2, 1));
}

TEST(FrenetTest, ResidualsRoundTrip) {
  auto p = MakeBezierProposalFromHeadings({0, 0}, 0.0, {15, -15}, -kPi / 2);
  ASSERT_TRUE(p.ok());
  auto r = RolloutConstantAcceleration(p->curve, 6.0, 3.0, 30);
  ASSERT_TRUE(r.ok());
  auto f = FrenetFrame::FromCurve(p->curve);
  ASSERT_TRUE(f.ok());
  std::vector<Vec2> residuals;
  for (int k = 0; k < 30; ++k) residuals.push_back(Vec2(0.1 * k - 1.0, 0.05 * k - 0.7));
  auto xy = ApplyFrenetResiduals(*f, r->arc_lengths, residuals);
  ASSERT_TRUE(xy.ok());
  auto back = FrenetResiduals(*f, r->arc_lengths, *xy);
  ASSERT_TRUE(back.ok());
  for (int k = 0; k < 30; ++k) {
    EXPECT_NEAR(((*back)[k] - residuals[k]).norm(), 0.0, 1e-9) << k;
  }
  // Zero residuals reproduce the proposal up to the chord sag.
  auto plain = ApplyFrenetResiduals(*f, r->arc_lengths, std::vector<Vec2>(30, Vec2::Zero()));
  ASSERT_TRUE(plain.ok());
  for (int k = 0; k < 30; ++k) EXPECT_LT(((*plain)[k] - r->positions[k]).norm(), 1e-3);
  EXPECT_FALSE(ApplyFrenetResiduals(*f, r->arc_lengths, std::vector<Vec2>(29)).ok());
  EXPECT_FALSE(FrenetResiduals(*f, r->arc_lengths, std::vector<Vec2>(31)).ok());
}

TEST(FrenetTest, RejectsUnusablePolylines) {
  EXPECT_FALSE(FrenetFrame::FromPolyline({{1, 1}}).ok());
  EXPECT_FALSE(FrenetFrame::FromPolyline({{1, 1}, {1, 1}, {1, 1}}).ok());
  EXPECT_FALSE(FrenetFrame::FromPolyline({{0, 0}, {1, 0}, {0, 0}}).ok());  // Turns back.
  EXPECT_FALSE(FrenetFrame::FromPolyline({{0, 0}, {std::nan(""), 0}}).ok());
  EXPECT_FALSE(FrenetFrame::FromPolylineWithStations({{0, 0}, {1, 0}}, {0.0, 0.0}).ok());
  EXPECT_FALSE(FrenetFrame::FromCurve(StraightCurve(5.0), 0.0).ok());
  // Consecutive duplicates are dropped, not fatal.
  auto f = FrenetFrame::FromPolyline({{0, 0}, {0, 0}, {2, 0}, {2, 0}, {4, 0}});
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->points().size(), 3u);
}

// ---- Curvature --------------------------------------------------------------------

TEST(CurvatureTest, PointsOnACircleGiveOneOverR) {
  const double r = 15.0;
  const Vec2 center(2, -3);
  const auto ccw = CirclePoints(center, r, 0.3, 0.001, 200);  // 1.5 cm apart.
  const auto cw = CirclePoints(center, r, 0.3, -0.001, 200);
  for (int i : {0, 1, 57, 198, 199}) {
    EXPECT_NEAR(PolylineCurvature(ccw, i), 1.0 / r, 1e-6) << i;
    EXPECT_NEAR(PolylineCurvature(cw, i), -1.0 / r, 1e-6) << i;
  }
  // Menger curvature is exact for any spacing.
  const auto coarse = CirclePoints(center, r, 0.0, 0.4, 10);
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(PolylineCurvature(coarse, i), 1.0 / r, 1e-12);
  EXPECT_NEAR(ThreePointCurvature({r, 0}, {0, r}, {-r, 0}), 1.0 / r, 1e-15);
}

TEST(CurvatureTest, DegenerateInputsGiveZero) {
  const std::vector<Vec2> line = {{0, 0}, {1, 1}, {2, 2}, {3, 3}};
  for (int i = 0; i < 4; ++i) EXPECT_EQ(PolylineCurvature(line, i), 0.0);
  EXPECT_EQ(PolylineCurvature(line, 4), 0.0);
  EXPECT_EQ(PolylineCurvature(line, -1), 0.0);
  const std::vector<Vec2> two = {{0, 0}, {1, 0}};
  EXPECT_EQ(PolylineCurvature(two, 0), 0.0);
  EXPECT_EQ(ThreePointCurvature({1, 1}, {1, 1}, {2, 5}), 0.0);
}

TEST(CurvatureTest, SegmentCurvatureOnOneMetreChordsOfACircle) {
  const double r = 20.0;
  const double delta = 2.0 * std::asin(1.0 / (2.0 * r));  // Each chord is 1 m.
  const double expected = delta / (r * std::sin(delta));
  for (double sign : {1.0, -1.0}) {
    const auto p = CirclePoints({0, 0}, r, 1.0, sign * delta, 4);
    const Chord a{p[0], p[1]}, b{p[1], p[2]}, c{p[2], p[3]};
    EXPECT_NEAR((b.end - b.start).norm(), 1.0, 1e-12);
    EXPECT_NEAR(SegmentCurvature(&a, b, &c), sign * expected, 1e-12);
    EXPECT_NEAR(SegmentCurvature(&a, b, &c), sign / r, 1e-6 + delta * delta / (6.0 * r));
    // One-sided at lane ends: same value on a circle.
    EXPECT_NEAR(SegmentCurvature(nullptr, b, &c), sign * expected, 1e-12);
    EXPECT_NEAR(SegmentCurvature(&a, b, nullptr), sign * expected, 1e-12);
    EXPECT_EQ(SegmentCurvature(nullptr, b, nullptr), 0.0);
  }
  const Chord s0{{0, 0}, {1, 0}}, s1{{1, 0}, {2, 0}}, s2{{2, 0}, {3, 0}};
  EXPECT_EQ(SegmentCurvature(&s0, s1, &s2), 0.0);
  // Across the +-pi seam the turn is still the short way round.
  // Heading west, the headings straddle the +-pi seam (-pi + 0.01 -> pi - 0.01):
  // a right turn of 2 atan(0.01) over the 1 m between the centres.
  const Chord w0{{1, 0.01}, {0, 0}}, w1{{0, 0}, {-1, 0.01}};
  EXPECT_NEAR(SegmentCurvature(&w0, w1, nullptr), -2.0 * std::atan(0.01), 1e-12);
}

}  // namespace
}  // namespace lanercnn::model
