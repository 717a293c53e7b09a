#include "lanercnn/model/kinematics.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <span>
#include <vector>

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


// A straight track at velocity (vx, vy) ending at (x0, y0), given velocity
// and heading, of `type`.
input::WindowTrack Straight(double x0, double y0, double vx, double vy,
                            input::ActorType type = input::ActorType::kPedestrian) {
  input::WindowTrack t;
  t.id = "straight";
  t.type = type;
  for (int i = 0; i < 20; ++i) {
    const double time = (i - 19) * 0.1;
    input::GridState s;
    s.valid = true;
    s.x = x0 + vx * time;
    s.y = y0 + vy * time;
    s.vx = vx;
    s.vy = vy;
    s.heading = std::atan2(vy, vx);
    t.steps.push_back(s);
  }
  return t;
}

TEST(KinematicsTest, AKinematicModeTurnsAndScalesTheVelocity) {
  auto m = EstimateMotion(Straight(1.0, 2.0, 2.0, 0.0), 20, 0.1);
  ASSERT_TRUE(m.ok()) << m.status();
  // (0, 1, 0) is constant velocity, bit for bit.
  EXPECT_EQ(KinematicModeRollout(*m, {0.0, 1.0, 0.0, 1.0}, 30, 0.1),
            ConstantVelocityRollout(*m, 30, 0.1));
  // 90 degrees left at half speed: north at 1 m/s.
  const std::vector<mapdb::Point2> left =
      KinematicModeRollout(*m, {std::numbers::pi / 2, 0.5, 0.0, 1.0}, 30, 0.1);
  ASSERT_EQ(left.size(), 30u);
  EXPECT_NEAR(left.back().x, 1.0, 1e-12);
  EXPECT_NEAR(left.back().y, 2.0 + 3.0, 1e-12);
  // A start speed adds along the heading, then turns with the offset.
  const mapdb::Point2 v = KinematicModeVelocity(*m, {-std::numbers::pi / 2, 0.0, 1.5, 1.0});
  EXPECT_NEAR(v.x, 0.0, 1e-12);
  EXPECT_NEAR(v.y, -1.5, 1e-12);
}

TEST(KinematicsTest, MultiModalRolloutTakesTheSetOfItsMotionAndRenormalises) {
  constexpr KinematicMode kMoving[] = {
      {0.0, 1.0, 0.0, 0.5}, {0.3, 1.0, 0.0, 0.3}, {-0.3, 1.0, 0.0, 0.2}};
  constexpr KinematicMode kStill[] = {{0.0, 0.0, 0.0, 0.6}, {0.0, 0.0, 1.0, 0.4}};
  const KinematicModeSet set{kMoving, kStill};
  auto walking = EstimateMotion(Straight(0.0, 0.0, 1.2, 0.0), 20, 0.1);
  ASSERT_TRUE(walking.ok());
  ASSERT_FALSE(walking->stationary);
  const auto all = MultiModalKinematicRollout(*walking, set, 6, 30, 0.1);
  ASSERT_EQ(all.size(), 3u);
  EXPECT_DOUBLE_EQ(all[0].probability, 0.5);
  EXPECT_DOUBLE_EQ(all[2].probability, 0.2);
  EXPECT_EQ(all[1].positions, KinematicModeRollout(*walking, kMoving[1], 30, 0.1));
  // K below the set: the first K, their probabilities summing to 1.
  const auto two = MultiModalKinematicRollout(*walking, set, 2, 30, 0.1);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_DOUBLE_EQ(two[0].probability, 0.625);
  EXPECT_DOUBLE_EQ(two[1].probability, 0.375);
  EXPECT_TRUE(MultiModalKinematicRollout(*walking, set, 0, 30, 0.1).empty());

  auto standing = EstimateMotion(Straight(5.0, 5.0, 0.0, 0.0), 20, 0.1);
  ASSERT_TRUE(standing.ok());
  ASSERT_TRUE(standing->stationary);
  const auto still = MultiModalKinematicRollout(*standing, set, 6, 30, 0.1);
  ASSERT_EQ(still.size(), 2u);
  for (const mapdb::Point2& p : still[0].positions) EXPECT_EQ(p, (mapdb::Point2{5.0, 5.0}));
  EXPECT_NEAR(std::hypot(still[1].positions.back().x - 5.0, still[1].positions.back().y - 5.0),
              3.0, 1e-12);
}

TEST(KinematicsTest, FittedSetsAreSortedProbabilitiesHoldingConstantVelocity) {
  const KinematicModeTable& table = FittedKinematicModes();
  const KinematicModeSet* sets[] = {&table.pedestrian, &table.cyclist, &table.other};
  for (const KinematicModeSet* set : sets) {
    for (std::span<const KinematicMode> modes : {set->moving, set->stationary}) {
      ASSERT_FALSE(modes.empty());
      EXPECT_LE(modes.size(), 6u) << "no more modes than the network gives";
      double sum = 0.0;
      for (size_t i = 0; i < modes.size(); ++i) {
        EXPECT_GT(modes[i].probability, 0.0);
        if (i > 0) {
          EXPECT_LE(modes[i].probability, modes[i - 1].probability);
        }
        sum += modes[i].probability;
      }
      EXPECT_NEAR(sum, 1.0, 1e-5);
      EXPECT_TRUE(std::any_of(modes.begin(), modes.end(), [](const KinematicMode& k) {
        return k.heading_offset_rad == 0.0 && k.speed_scale == 1.0 && k.start_speed_mps == 0.0;
      }));
    }
  }
  EXPECT_EQ(&table.For(input::ActorType::kPedestrian), &table.pedestrian);
  EXPECT_EQ(&table.For(input::ActorType::kCyclist), &table.cyclist);
  EXPECT_EQ(&table.For(input::ActorType::kMotorcyclist), &table.other);
  EXPECT_EQ(&table.For(input::ActorType::kVehicle), &table.other);
}

TEST(KinematicsTest, AStandingPedestriansLikeliestForecastIsToStay) {
  auto m = EstimateMotion(Straight(3.0, -1.0, 0.0, 0.0), 20, 0.1);
  ASSERT_TRUE(m.ok());
  const auto modes =
      MultiModalKinematicRollout(*m, FittedKinematicModes().pedestrian, 6, 30, 0.1);
  ASSERT_FALSE(modes.empty());
  double staying = 0.0;  // Probability of the modes that end within 0.5 m.
  for (const KinematicForecastMode& k : modes) {
    if (std::hypot(k.positions.back().x - 3.0, k.positions.back().y + 1.0) < 0.5) {
      staying += k.probability;
    }
  }
  EXPECT_GT(staying, 0.5);
  EXPECT_LT(std::hypot(modes[0].positions.back().x - 3.0, modes[0].positions.back().y + 1.0),
            0.5);
}

}  // namespace
}  // namespace lanercnn::model
