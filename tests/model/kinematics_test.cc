#include "lanercnn/model/kinematics.h"

#include <cmath>
#include <numbers>

#include "gtest/gtest.h"

namespace lanercnn::model {
namespace {

// A track on a circle of radius r at speed v, positions only, 20 past steps.
input::WindowTrack OnACircle(double r, double v, double dt) {
  input::WindowTrack t;
  t.id = "circle";
  for (int i = 0; i < 20; ++i) {
    const double a = v * (i - 19) * dt / r;
    t.steps.push_back({true, r * std::sin(a), r - r * std::cos(a), {}, {}, {}});
  }
  return t;
}

TEST(KinematicsTest, CtrvContinuesACircleExactlyAndConstantVelocityLeavesIt) {
  const double r = 25.0, v = 8.0, dt = 0.1;
  auto m = EstimateMotion(OnACircle(r, v, dt), 20, dt);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_NEAR(m->yaw_rate, v / r, 1e-6);
  EXPECT_NEAR(m->speed_along_heading, v, 1e-6);
  const std::vector<mapdb::Point2> ctrv = CtrvRollout(*m, 30, dt);
  const std::vector<mapdb::Point2> cv = ConstantVelocityRollout(*m, 30, dt);
  ASSERT_EQ(ctrv.size(), 30u);
  ASSERT_EQ(cv.size(), 30u);
  for (int k = 0; k < 30; ++k) {
    const double a = v * (k + 1) * dt / r;
    EXPECT_NEAR(ctrv[k].x, r * std::sin(a), 1e-5) << k;
    EXPECT_NEAR(ctrv[k].y, r - r * std::cos(a), 1e-5) << k;
  }
  // Constant velocity goes straight at the fitted speed, off the circle.
  const double ux = cv[29].x - cv[0].x, uy = cv[29].y - cv[0].y;
  const double wx = cv[14].x - cv[0].x, wy = cv[14].y - cv[0].y;
  EXPECT_NEAR(ux * wy - uy * wx, 0.0, 1e-9);
  EXPECT_NEAR(std::hypot(cv[1].x - cv[0].x, cv[1].y - cv[0].y), m->speed * dt, 1e-9);
  EXPECT_GT(std::hypot(cv.back().x - ctrv.back().x, cv.back().y - ctrv.back().y), 5.0);
}

TEST(KinematicsTest, AStoppedActorStaysAndAnUnobservedTrackIsRefused) {
  input::WindowTrack still;
  still.id = "still";
  for (int i = 0; i < 20; ++i) still.steps.push_back({true, 4.0, -2.0, {}, {}, {}});
  auto m = EstimateMotion(still, 20, 0.1);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->stationary);
  for (const mapdb::Point2& p : CtrvRollout(*m, 30, 0.1)) {
    EXPECT_EQ(p.x, 4.0);
    EXPECT_EQ(p.y, -2.0);
  }
  input::WindowTrack unseen;
  unseen.id = "unseen";
  unseen.steps.resize(20);
  EXPECT_EQ(EstimateMotion(unseen, 20, 0.1).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(IsObserved(input::GridState{true, NAN, 0.0, {}, {}, {}}));
}

}  // namespace
}  // namespace lanercnn::model
