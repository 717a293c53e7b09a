#include "lanercnn/input/resample.h"

#include <cmath>
#include <numbers>
#include <vector>

#include "gtest/gtest.h"

namespace lanercnn::input {
namespace {

constexpr double kDt = 0.1;

ResampleOptions Recorded() {
  ResampleOptions o;
  o.max_interpolation_gap = 0.15;
  return o;
}

TimedState At(double t, double x, double y = 0.0) { return {t, x, y, std::nullopt, std::nullopt, std::nullopt}; }

const GridStep* Find(const std::vector<GridStep>& steps, int64_t k) {
  for (const GridStep& s : steps) {
    if (s.step == k) return &s;
  }
  return nullptr;
}

TEST(ResampleTest, AStateOnAStepIsThatStepBitForBit) {
  // 0.1 * 3 is not 0.3 in binary: on-step means within the tolerance.
  std::vector<TimedState> states;
  for (int i = 0; i < 5; ++i) {
    states.push_back({i / 10.0, 1000.0 + 0.1 * i, -3.3 * i, 3.1 - 0.05 * i, 0.7 * i, -0.2});
  }
  const auto steps = ResampleToGrid(states, 0.0, kDt, 0, 100, Recorded());
  ASSERT_EQ(steps.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(steps[i].step, i);
    const GridState& g = steps[i].state;
    EXPECT_TRUE(g.valid);
    EXPECT_EQ(g.x, states[i].x);
    EXPECT_EQ(g.y, states[i].y);
    EXPECT_EQ(g.heading, states[i].heading);
    EXPECT_EQ(g.vx, states[i].vx);
    EXPECT_EQ(g.vy, states[i].vy);
  }
}

TEST(ResampleTest, StepsBetweenCloseStatesAreInterpolatedAlongTheShorterArc) {
  // 10 Hz with a few milliseconds of jitter, as Argoverse 2 sensor logs have.
  std::vector<TimedState> states = {{0.003, 0.0, 0.0, 3.1, 1.0, 0.0},
                                    {0.102, 1.0, 2.0, -3.1, 3.0, 0.0},
                                    {0.199, 2.0, 4.0, -3.0, std::nullopt, std::nullopt}};
  const auto steps = ResampleToGrid(states, 0.0, kDt, 0, 10, Recorded());
  // Step 0 (t = 0) is before the first state: masked.
  ASSERT_EQ(steps.size(), 1u);
  const GridState& g = steps[0].state;
  EXPECT_EQ(steps[0].step, 1);
  const double f = (0.1 - 0.003) / (0.102 - 0.003);
  EXPECT_DOUBLE_EQ(g.x, f);
  EXPECT_DOUBLE_EQ(g.y, 2 * f);
  ASSERT_TRUE(g.heading.has_value());
  // From 3.1 to -3.1 the short way is through pi, not through 0.
  EXPECT_NEAR(std::remainder(*g.heading - (3.1 + f * (2 * std::numbers::pi - 6.2)), 2 * std::numbers::pi), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(*g.vx, 1.0 + 2.0 * f);
  // Step 2 (t = 0.2) is after the last state and nothing is extrapolated.
  EXPECT_EQ(Find(steps, 2), nullptr);
}

TEST(ResampleTest, AHeadingOrVelocityOnOneSideOnlyIsTheNearerStatesOrNone) {
  std::vector<TimedState> states = {{0.0, 0.0, 0.0, 1.0, std::nullopt, std::nullopt},
                                    {0.3, 3.0, 0.0, std::nullopt, 1.0, 0.0}};
  ResampleOptions o;
  const auto steps = ResampleToGrid(states, 0.0, kDt, 0, 3, o);
  ASSERT_EQ(steps.size(), 4u);
  EXPECT_EQ(steps[1].state.heading, 1.0);           // Nearer the first state.
  EXPECT_EQ(steps[2].state.heading, std::nullopt);  // Nearer the second.
  EXPECT_EQ(steps[1].state.vx, std::nullopt);       // Only one side has a velocity.
  EXPECT_EQ(steps[3].state.vx, 1.0);                // On the second state: its own.
}

TEST(ResampleTest, AGapLongerThanTheLargestBridgedOneStaysMasked) {
  // A missing recorded frame: states 0.2 s apart.
  std::vector<TimedState> states = {At(0.0, 0.0), At(0.1, 1.0), At(0.3, 3.0)};
  const auto recorded = ResampleToGrid(states, 0.0, kDt, 0, 10, Recorded());
  ASSERT_EQ(recorded.size(), 3u);
  EXPECT_EQ(recorded[0].step, 0);
  EXPECT_EQ(recorded[1].step, 1);
  EXPECT_EQ(recorded[2].step, 3);
  // Bridged when the options allow it.
  ResampleOptions wide;
  wide.max_interpolation_gap = 0.25;
  const auto bridged = ResampleToGrid(states, 0.0, kDt, 0, 10, wide);
  ASSERT_EQ(bridged.size(), 4u);
  EXPECT_DOUBLE_EQ(bridged[2].state.x, 2.0);
}

TEST(ResampleTest, ExtrapolatesForwardWithinTheHorizonOnly) {
  ResampleOptions o;
  o.max_extrapolation = 0.25;
  // Recorded velocity.
  std::vector<TimedState> with_velocity = {{0.0, 5.0, 1.0, 0.5, 2.0, -1.0}};
  auto steps = ResampleToGrid(with_velocity, 0.0, kDt, -5, 5, o);
  ASSERT_EQ(steps.size(), 3u) << "steps 0, 1 and 2; none before the state, none past 0.25 s";
  EXPECT_EQ(steps[0].step, 0);
  EXPECT_DOUBLE_EQ(steps[2].state.x, 5.0 + 2.0 * 0.2);
  EXPECT_DOUBLE_EQ(steps[2].state.y, 1.0 - 1.0 * 0.2);
  EXPECT_EQ(steps[2].state.heading, 0.5);
  EXPECT_EQ(steps[2].state.vx, 2.0);
  // Without one: the velocity of the last two states.
  std::vector<TimedState> positions = {At(0.0, 0.0), At(0.1, 1.0)};
  steps = ResampleToGrid(positions, 0.0, kDt, 0, 10, o);
  ASSERT_NE(Find(steps, 3), nullptr);
  EXPECT_NEAR(Find(steps, 3)->state.x, 3.0, 1e-12);
  EXPECT_EQ(Find(steps, 3)->state.vx, std::nullopt);
  // One state without a velocity is held.
  steps = ResampleToGrid(std::vector<TimedState>{At(0.0, 7.0)}, 0.0, kDt, 0, 10, o);
  ASSERT_EQ(steps.size(), 3u);
  EXPECT_EQ(steps[2].state.x, 7.0);
}

TEST(ResampleTest, KeepsToTheStepRange) {
  std::vector<TimedState> states;
  for (int i = 0; i < 50; ++i) states.push_back(At(i / 10.0, i));
  const auto steps = ResampleToGrid(states, 0.0, kDt, 10, 19, Recorded());
  ASSERT_EQ(steps.size(), 10u);
  EXPECT_EQ(steps.front().step, 10);
  EXPECT_EQ(steps.back().step, 19);
  EXPECT_TRUE(ResampleToGrid(states, 0.0, kDt, 5, 4, Recorded()).empty());
  EXPECT_TRUE(ResampleToGrid(states, 0.0, 0.0, 0, 4, Recorded()).empty());
}

TEST(ResampleTest, LeavesOutStatesOutOfOrderOrOffTheClockAndVisitsOnlyStepsNearStates) {
  std::vector<TimedState> states = {At(0.0, 0.0), At(0.1, 1.0),   At(0.05, 9.0),  // Out of order.
                                    At(NAN, 9.0), At(1e300, 9.0), At(1e9, 2.0)};  // A jump far ahead.
  const auto steps = ResampleToGrid(states, 0.0, kDt, 0, INT64_MAX, Recorded());
  ASSERT_EQ(steps.size(), 3u);
  EXPECT_EQ(steps[1].state.x, 1.0);
  EXPECT_EQ(steps[2].step, 10000000000);
  EXPECT_EQ(steps[2].state.x, 2.0);
}

TEST(ResampleTest, NoStatesNoSteps) {
  EXPECT_TRUE(ResampleToGrid({}, 0.0, kDt, 0, 10, Recorded()).empty());
}

}  // namespace
}  // namespace lanercnn::input
