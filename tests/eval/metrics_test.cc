// Hand-computed cases for the Argoverse and INTERACTION metrics and their
// aggregation. Every expected number is worked out in a comment; the inputs
// are chosen so that the arithmetic is exact in binary (dyadic fractions,
// 3-4-5 triangles), so most checks are EXPECT_EQ, not EXPECT_NEAR.
#include "lanercnn/eval/metrics.h"

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/eval/prediction.h"
#include "nlohmann/json.hpp"

namespace lanercnn::eval {
namespace {

using ::testing::HasSubstr;
using mapdb::Point2;

// The ground truth used by most cases: 4 steps along +x at 10 m/s (dt 0.1 s),
// (1,0) (2,0) (3,0) (4,0); heading 0, speed 10 at the last step.
Trajectory Gt() { return {{1, 0}, {2, 0}, {3, 0}, {4, 0}}; }
constexpr FinalState kAlongX{.heading_rad = 0.0, .speed_mps = 10.0};

// Gt() shifted by (dx, dy) at every step: ADE = FDE = |(dx, dy)|.
Trajectory Shifted(double dx, double dy) {
  Trajectory t = Gt();
  for (Point2& p : t) {
    p.x += dx;
    p.y += dy;
  }
  return t;
}

// Gt() exactly, except the last point shifted by (dx, dy): ADE = |d| / 4.
Trajectory LastShifted(double dx, double dy) {
  Trajectory t = Gt();
  t.back().x += dx;
  t.back().y += dy;
  return t;
}

TargetMetrics MustCompute(const MultiModalPrediction& p, const Trajectory& gt = Gt(),
                          const FinalState& fs = kAlongX, const MetricsOptions& o = {}) {
  absl::StatusOr<TargetMetrics> m = ComputeTargetMetrics(p, gt, fs, o);
  EXPECT_TRUE(m.ok()) << m.status();
  return m.ok() ? *m : TargetMetrics{};
}

// ---- Argoverse metrics -------------------------------------------------------

TEST(MetricsTest, StraightLineWithKnownOffsets) {
  // Mode 0: errors per step (0,1) (0,2) (0,3) (3,4) -> 1, 2, 3, 5.
  //   ADE = 11 / 4 = 2.75, FDE = 5.
  MultiModalPrediction p;
  p.modes = {{{1, 1}, {2, 2}, {3, 3}, {7, 4}}};
  p.probabilities = {0.7};
  const TargetMetrics m = MustCompute(p);
  ASSERT_EQ(m.by_k.size(), 2u);
  EXPECT_EQ(m.num_modes, 1u);
  const MetricsAtK& k1 = *m.At(1);
  EXPECT_EQ(k1.min_ade, 2.75);
  EXPECT_EQ(k1.min_fde, 5.0);
  EXPECT_TRUE(k1.miss);  // 5 > 2.
  // One mode: normalised probability 0.7 / 0.7 = 1, brier = 5 + 0.
  EXPECT_EQ(k1.best_probability, 1.0);
  EXPECT_EQ(k1.brier_min_fde, 5.0);
  EXPECT_FALSE(k1.fewer_modes_than_k);
  // Lateral error 4 > 1 m: an INTERACTION miss.
  EXPECT_TRUE(k1.interaction_miss);
  const MetricsAtK& k6 = *m.At(6);
  EXPECT_EQ(k6.min_ade, 2.75);
  EXPECT_EQ(k6.min_fde, 5.0);
  EXPECT_TRUE(k6.fewer_modes_than_k);
  EXPECT_EQ(k6.modes_used, 1u);
  EXPECT_EQ(m.At(3), nullptr);
}

TEST(MetricsTest, SlowStraightLineAndConstantLateralOffset) {
  // Mode 0 runs at half speed: x = 0.5, 1, 1.5, 2 -> errors 0.5, 1, 1.5, 2:
  //   ADE = 5 / 4 = 1.25, FDE = 2.0 (exactly the threshold: not a miss).
  // Mode 1 is Gt() shifted 1.5 m left: ADE = FDE = 1.5.
  MultiModalPrediction p;
  p.modes = {{{0.5, 0}, {1, 0}, {1.5, 0}, {2, 0}}, Shifted(0, 1.5)};
  p.probabilities = {0.5, 0.5};
  const TargetMetrics m = MustCompute(p);
  EXPECT_EQ(m.At(1)->min_ade, 1.25);
  EXPECT_EQ(m.At(1)->min_fde, 2.0);
  EXPECT_FALSE(m.At(1)->miss);
  EXPECT_EQ(m.At(6)->best_mode, 1u);
  EXPECT_EQ(m.At(6)->min_ade, 1.5);
  EXPECT_EQ(m.At(6)->min_fde, 1.5);
  // brier6 = 1.5 + (1 - 0.5)^2 = 1.75.
  EXPECT_EQ(m.At(6)->brier_min_fde, 1.75);
}

TEST(MetricsTest, MissIsStrictlyGreaterThanTwoMetres) {
  MultiModalPrediction at;
  at.modes = {LastShifted(0, -2.0)};  // FDE = 2.0 exactly.
  at.probabilities = {1};
  EXPECT_EQ(MustCompute(at).At(1)->min_fde, 2.0);
  EXPECT_FALSE(MustCompute(at).At(1)->miss);
  EXPECT_FALSE(MustCompute(at).At(6)->miss);

  MultiModalPrediction over;
  over.modes = {LastShifted(2.001, 0)};  // FDE = 2.001.
  over.probabilities = {1};
  EXPECT_TRUE(MustCompute(over).At(1)->miss);
}

TEST(MetricsTest, MinAdeFollowsTheBestFdeModeNotTheBestAde) {
  // Mode 0: exact until the last step, then 1.5 m off: ADE 0.375, FDE 1.5.
  // Mode 1: 1 m off everywhere:                        ADE 1.0,   FDE 1.0.
  // Best FDE is mode 1, so minADE6 = 1.0 even though mode 0's ADE is lower.
  MultiModalPrediction p;
  p.modes = {LastShifted(0, 1.5), Shifted(0, 1)};
  p.probabilities = {0.75, 0.25};
  const TargetMetrics m = MustCompute(p);
  EXPECT_EQ(m.At(1)->best_mode, 0u);
  EXPECT_EQ(m.At(1)->min_ade, 0.375);
  EXPECT_EQ(m.At(1)->min_fde, 1.5);
  EXPECT_EQ(m.At(6)->best_mode, 1u);
  EXPECT_EQ(m.At(6)->min_ade, 1.0);
  EXPECT_EQ(m.At(6)->min_fde, 1.0);
  // Mode 1's probability 0.25 (sum 1): brier6 = 1 + 0.75^2 = 1.5625.
  EXPECT_EQ(m.At(6)->best_probability, 0.25);
  EXPECT_EQ(m.At(6)->brier_min_fde, 1.5625);
}

TEST(MetricsTest, FdeTieGoesToTheLowerIndexForAdeAndBrier) {
  // Mode 0: 1 m left everywhere: ADE 1,    FDE 1.
  // Mode 1: exact, last point 1 m right: ADE 0.25, FDE 1 (a tie).
  // Mode 2: 3 m off: FDE 3.
  // Lower index wins: minADE6 = 1 (mode 1 would give 0.25).
  // Probabilities 0.375, 0.125, 0 (sorted, sum 0.5): mode 0 -> 0.75,
  // brier6 = 1 + 0.25^2 = 1.0625 (mode 1 would give 0.25 -> 1.5625).
  MultiModalPrediction p;
  p.modes = {Shifted(0, 1), LastShifted(0, -1), Shifted(0, 3)};
  p.probabilities = {0.375, 0.125, 0.0};
  const TargetMetrics m = MustCompute(p);
  const MetricsAtK& k6 = *m.At(6);
  EXPECT_EQ(k6.best_mode, 0u);
  EXPECT_EQ(k6.min_fde, 1.0);
  EXPECT_EQ(k6.min_ade, 1.0);
  EXPECT_EQ(k6.best_probability, 0.75);
  EXPECT_EQ(k6.brier_min_fde, 1.0625);

  // The same tie with the tied modes swapped: now the exact-until-last mode
  // is first and wins: minADE = 0.25, its probability 0.75.
  std::swap(p.modes[0], p.modes[1]);
  const TargetMetrics swapped_metrics = MustCompute(p);
  const MetricsAtK& swapped = *swapped_metrics.At(6);
  EXPECT_EQ(swapped.best_mode, 0u);
  EXPECT_EQ(swapped.min_ade, 0.25);
  EXPECT_EQ(swapped.brier_min_fde, 1.0625);
}

TEST(MetricsTest, FewerModesThanKUsesTheModesGiven) {
  // K = 6 with 2 modes (no padding):
  // Mode 0: 3 m left: ADE = FDE = 3.  Mode 1: 0.5 m ahead: ADE = FDE = 0.5.
  // Probabilities 0.375, 0.125 (sum 0.5).
  MultiModalPrediction p;
  p.modes = {Shifted(0, 3), Shifted(0.5, 0)};
  p.probabilities = {0.375, 0.125};
  const TargetMetrics m = MustCompute(p, Gt(), kAlongX, MetricsOptions{.ks = {1, 2, 6}});
  ASSERT_EQ(m.by_k.size(), 3u);
  // K=1: mode 0 alone, probability 1: brier1 = minFDE1 = 3; a miss.
  EXPECT_EQ(m.by_k[0].k, 1u);
  EXPECT_EQ(m.by_k[0].min_fde, 3.0);
  EXPECT_EQ(m.by_k[0].brier_min_fde, 3.0);
  EXPECT_TRUE(m.by_k[0].miss);
  EXPECT_TRUE(m.by_k[0].interaction_miss);  // Lateral 3 > 1.
  EXPECT_FALSE(m.by_k[0].fewer_modes_than_k);
  // K=2 and K=6 both see modes 0-1: mode 1 best, 0.125 / 0.5 = 0.25,
  // brier = 0.5 + 0.75^2 = 1.0625. Only K=6 is short of modes.
  for (size_t i : {1u, 2u}) {
    SCOPED_TRACE(m.by_k[i].k);
    EXPECT_EQ(m.by_k[i].modes_used, 2u);
    EXPECT_EQ(m.by_k[i].best_mode, 1u);
    EXPECT_EQ(m.by_k[i].min_ade, 0.5);
    EXPECT_EQ(m.by_k[i].min_fde, 0.5);
    EXPECT_FALSE(m.by_k[i].miss);
    EXPECT_EQ(m.by_k[i].brier_min_fde, 1.0625);
    EXPECT_FALSE(m.by_k[i].interaction_miss);  // Longitudinal 0.5 < 2.
  }
  EXPECT_FALSE(m.by_k[1].fewer_modes_than_k);
  EXPECT_TRUE(m.by_k[2].fewer_modes_than_k);
}

TEST(MetricsTest, OnlyTheTopKModesCountAndBrierNormalisesOverThem) {
  // 7 modes, unnormalised probabilities 4, 1, 1, 1, 0.5, 0.5, 0.25 (sorted,
  // as the contract and Argoverse's own sort agree). Mode 6 is exact (FDE 0)
  // but ranked 7th, so K=6 ignores it and its probability.
  // Modes 0-5 are shifted 1, 2, 3, 4, 5, 6 m left: best is mode 0, FDE 1,
  // normalised 4 / 8 = 0.5 (4 / 8.25 had mode 6 counted), brier6 = 1.25.
  MultiModalPrediction p;
  for (int i = 1; i <= 6; ++i) p.modes.push_back(Shifted(0, i));
  p.modes.push_back(Gt());
  p.probabilities = {4, 1, 1, 1, 0.5, 0.5, 0.25};
  const TargetMetrics m = MustCompute(p);
  EXPECT_EQ(m.num_modes, 7u);
  const MetricsAtK& k6 = *m.At(6);
  EXPECT_EQ(k6.modes_used, 6u);
  EXPECT_FALSE(k6.fewer_modes_than_k);
  EXPECT_EQ(k6.best_mode, 0u);
  EXPECT_EQ(k6.min_fde, 1.0);
  EXPECT_EQ(k6.best_probability, 0.5);
  EXPECT_EQ(k6.brier_min_fde, 1.25);
  // Mode 0's lateral error is exactly 1 m, not over it: a hit, so no miss.
  EXPECT_FALSE(k6.interaction_miss);
}

TEST(MetricsTest, BrierWithUnnormalisedProbabilities) {
  // Probabilities 3 and 1 (sum 4). Mode 1 (0.5 m behind) is best at K=6:
  // 1 / 4 = 0.25 -> brier6 = 0.5 + 0.5625 = 1.0625. K=1: 3 / 3 = 1 ->
  // brier1 = minFDE1 = 1.
  MultiModalPrediction p;
  p.modes = {Shifted(0, 1), Shifted(-0.5, 0)};
  p.probabilities = {3, 1};
  const TargetMetrics m = MustCompute(p);
  EXPECT_EQ(m.At(1)->best_probability, 1.0);
  EXPECT_EQ(m.At(1)->brier_min_fde, 1.0);
  EXPECT_EQ(m.At(6)->best_probability, 0.25);
  EXPECT_EQ(m.At(6)->brier_min_fde, 1.0625);
}

TEST(MetricsTest, AllZeroProbabilitiesAreUniform) {
  // Four modes, all probability 0: uniform 1/4 at K=6 -> (0.75)^2 = 0.5625;
  // best is mode 2 (0.5 m off): brier6 = 0.5 + 0.5625 = 1.0625. K=1: 1/1.
  MultiModalPrediction p;
  p.modes = {Shifted(0, 2), Shifted(0, 1), Shifted(0, 0.5), Shifted(0, 3)};
  p.probabilities = {0, 0, 0, 0};
  const TargetMetrics m = MustCompute(p);
  EXPECT_EQ(m.At(6)->best_mode, 2u);
  EXPECT_EQ(m.At(6)->best_probability, 0.25);
  EXPECT_EQ(m.At(6)->brier_min_fde, 1.0625);
  EXPECT_EQ(m.At(1)->best_probability, 1.0);
  EXPECT_EQ(m.At(1)->brier_min_fde, 2.0);
}

TEST(MetricsTest, OneStepHorizonWorks) {
  // A 1-step ground truth: ADE = FDE. Error (3, 4) -> 5.
  MultiModalPrediction p;
  p.modes = {{{3, 4}}};
  p.probabilities = {1};
  const TargetMetrics m = MustCompute(p, {{0, 0}}, kAlongX);
  EXPECT_EQ(m.At(6)->min_ade, 5.0);
  EXPECT_EQ(m.At(6)->min_fde, 5.0);
}

// ---- INTERACTION miss rule ---------------------------------------------------

TEST(InteractionTest, LongitudinalThresholdBySpeed) {
  EXPECT_EQ(InteractionLongitudinalThreshold(0.0), 1.0);
  EXPECT_EQ(InteractionLongitudinalThreshold(0.5), 1.0);
  EXPECT_EQ(InteractionLongitudinalThreshold(1.39), 1.0);
  EXPECT_EQ(InteractionLongitudinalThreshold(1.4), 1.0);  // Linear part starts at 1.
  // 1 + (6.2 - 1.4) / (11 - 1.4) = 1 + 4.8 / 9.6 = 1.5, exact in doubles.
  EXPECT_EQ(InteractionLongitudinalThreshold(6.2), 1.5);
  EXPECT_EQ(InteractionLongitudinalThreshold(11.0), 2.0);
  EXPECT_EQ(InteractionLongitudinalThreshold(30.0), 2.0);
  // 1 + 3.2 / 9.6 = 4/3.
  EXPECT_NEAR(InteractionLongitudinalThreshold(4.6), 4.0 / 3.0, 1e-15);
}

TEST(InteractionTest, LateralOverOneMetreMisses) {
  const Point2 gt{4, 0};
  EXPECT_TRUE(InteractionModeMisses({4, 1.1}, gt, {0.0, 10.0}));
  EXPECT_TRUE(InteractionModeMisses({4, -1.1}, gt, {0.0, 10.0}));
  EXPECT_FALSE(InteractionModeMisses({4, 0.9}, gt, {0.0, 10.0}));
  EXPECT_FALSE(InteractionModeMisses({4, 1.0}, gt, {0.0, 10.0}));  // Strict.
}

TEST(InteractionTest, LongitudinalThresholdDependsOnSpeed) {
  const Point2 gt{4, 0};
  const Point2 ahead{5.5, 0};  // Longitudinal error exactly 1.5.
  EXPECT_TRUE(InteractionModeMisses(ahead, gt, {0.0, 0.5}));    // Threshold 1.
  EXPECT_TRUE(InteractionModeMisses({2.5, 0}, gt, {0.0, 0.5}));  // Behind too.
  EXPECT_FALSE(InteractionModeMisses(ahead, gt, {0.0, 11.0}));  // Threshold 2.
  // At 6.2 m/s the threshold is exactly 1.5: 1.5 is a hit, just above misses.
  EXPECT_FALSE(InteractionModeMisses(ahead, gt, {0.0, 6.2}));
  EXPECT_TRUE(InteractionModeMisses({5.5 + 1e-9, 0}, gt, {0.0, 6.2}));
  EXPECT_FALSE(InteractionModeMisses({5.49, 0}, gt, {0.0, 6.2}));
}

TEST(InteractionTest, HeadingNinetyDegreesRotatesTheError) {
  const Point2 gt{10, 20};
  const FinalState north{.heading_rad = std::numbers::pi / 2, .speed_mps = 11.0};
  // World error (1.5, 0) is 1.5 m to the RIGHT of a northbound actor:
  // lateral -1.5 -> miss (unrotated it would be a 1.5 m longitudinal hit).
  const FrameError e = ErrorInHeadingFrame({11.5, 20}, gt, north.heading_rad);
  EXPECT_NEAR(e.longitudinal_m, 0.0, 1e-12);
  EXPECT_NEAR(e.lateral_m, -1.5, 1e-12);
  EXPECT_TRUE(InteractionModeMisses({11.5, 20}, gt, north));
  // World error (0, 1.8) is 1.8 m ahead: threshold 2 at 11 m/s -> hit
  // (unrotated it would be a 1.8 m lateral miss).
  EXPECT_FALSE(InteractionModeMisses({10, 21.8}, gt, north));
}

TEST(InteractionTest, HeadingOneThirtyFiveDegreesRotatesTheError) {
  const double h = 0.75 * std::numbers::pi;
  const double r = std::sqrt(0.5);  // |cos 135| = sin 135.
  const Point2 gt{0, 0};
  // World error (1.2, 0): longitudinal 1.2 cos135 = -0.8485, lateral
  // -1.2 sin135 = -0.8485: both under 1 m -> hit even at 0.5 m/s (unrotated,
  // 1.2 m longitudinal > 1 m would miss).
  const FrameError e = ErrorInHeadingFrame({1.2, 0}, gt, h);
  EXPECT_NEAR(e.longitudinal_m, -1.2 * r, 1e-12);
  EXPECT_NEAR(e.lateral_m, -1.2 * r, 1e-12);
  EXPECT_FALSE(InteractionModeMisses({1.2, 0}, gt, {h, 0.5}));
  // 1.5 m along the heading, (-1.5 r, 1.5 r): longitudinal 1.5: miss at
  // 0.5 m/s (threshold 1), hit at 11 m/s (threshold 2).
  const Point2 along{-1.5 * r, 1.5 * r};
  EXPECT_NEAR(ErrorInHeadingFrame(along, gt, h).longitudinal_m, 1.5, 1e-12);
  EXPECT_NEAR(ErrorInHeadingFrame(along, gt, h).lateral_m, 0.0, 1e-12);
  EXPECT_TRUE(InteractionModeMisses(along, gt, {h, 0.5}));
  EXPECT_FALSE(InteractionModeMisses(along, gt, {h, 11.0}));
  // 1.1 m to the left of the heading, 1.1 (-sin135, cos135) = (-1.1 r, -1.1 r):
  // lateral 1.1 -> miss at any speed.
  const Point2 left{-1.1 * r, -1.1 * r};
  EXPECT_NEAR(ErrorInHeadingFrame(left, gt, h).lateral_m, 1.1, 1e-12);
  EXPECT_TRUE(InteractionModeMisses(left, gt, {h, 11.0}));
}

TEST(InteractionTest, TargetMissesOnlyWhenAllTopKModesMiss) {
  // Mode 0: 1.5 m lateral (miss). Mode 1: 0.5 m lateral (hit).
  MultiModalPrediction p;
  p.modes = {Shifted(0, 1.5), Shifted(0, 0.5)};
  p.probabilities = {0.5, 0.5};
  const TargetMetrics m = MustCompute(p);
  EXPECT_TRUE(m.At(1)->interaction_miss);   // Only mode 0 counts.
  EXPECT_FALSE(m.At(6)->interaction_miss);  // Mode 1 hits.

  // A hit ranked 7th does not save K=6.
  MultiModalPrediction seven;
  for (int i = 0; i < 6; ++i) seven.modes.push_back(Shifted(0, 1.5 + i));
  seven.modes.push_back(Gt());
  seven.probabilities.assign(7, 1.0);
  EXPECT_TRUE(MustCompute(seven).At(6)->interaction_miss);
}

TEST(InteractionTest, TargetLevelRuleUsesTheGivenFinalState) {
  // 1.5 m ahead at the last step, computed through ComputeTargetMetrics:
  // a miss at 0.5 m/s, a hit at 6.2 m/s (threshold exactly 1.5).
  MultiModalPrediction p;
  p.modes = {LastShifted(1.5, 0)};
  p.probabilities = {1};
  EXPECT_TRUE(MustCompute(p, Gt(), {0.0, 0.5}).At(1)->interaction_miss);
  EXPECT_FALSE(MustCompute(p, Gt(), {0.0, 6.2}).At(1)->interaction_miss);
  // Rotated: the same world error for a northbound actor is 1.5 m lateral.
  EXPECT_TRUE(MustCompute(p, Gt(), {std::numbers::pi / 2, 6.2}).At(1)->interaction_miss);
}

TEST(EstimateFinalStateTest, FromTheLastTwoPoints) {
  // Last step (1,0) -> (1,1): 1 m in 0.1 s = 10 m/s, heading +y = pi/2.
  absl::StatusOr<FinalState> s = EstimateFinalState({{0, 0}, {1, 0}, {1, 1}}, 0.1);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_DOUBLE_EQ(s->speed_mps, 10.0);
  EXPECT_DOUBLE_EQ(s->heading_rad, std::numbers::pi / 2);
}

TEST(EstimateFinalStateTest, SlowActorLooksFurtherBackForItsHeading) {
  // Last step moves 0.01 m (0.1 m/s): shorter than 0.1 m, so the heading comes
  // from (0,0) -> (0.01, 1): atan2(1, 0.01).
  absl::StatusOr<FinalState> s = EstimateFinalState({{0, 0}, {0, 1}, {0.01, 1}}, 0.1);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_DOUBLE_EQ(s->speed_mps, 0.1);
  EXPECT_DOUBLE_EQ(s->heading_rad, std::atan2(1.0, 0.01));
  // Stopped for the last step: speed 0, heading from the earlier motion.
  s = EstimateFinalState({{0, 0}, {0, -1}, {0, -1}}, 0.1);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->speed_mps, 0.0);
  EXPECT_DOUBLE_EQ(s->heading_rad, -std::numbers::pi / 2);
  // Never moved: the fallback heading.
  s = EstimateFinalState({{2, 2}, {2, 2}}, 0.1, 0.1, 0.25);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->speed_mps, 0.0);
  EXPECT_EQ(s->heading_rad, 0.25);
}

TEST(EstimateFinalStateTest, RejectsWhatItCannotEstimate) {
  EXPECT_THAT(EstimateFinalState({{0, 0}}, 0.1).status().message(), HasSubstr("need 2"));
  EXPECT_THAT(EstimateFinalState({{0, 0}, {1, 0}}, 0.0).status().message(),
              HasSubstr("time step"));
  EXPECT_THAT(EstimateFinalState({{0, 0}, {NAN, 0}}, 0.1).status().message(),
              HasSubstr("ground truth step 1 is not finite"));
}

// ---- Validation --------------------------------------------------------------

TEST(ValidationTest, RejectsBadPredictionsWithClearMessages) {
  auto message = [](const MultiModalPrediction& p) {
    absl::StatusOr<TargetMetrics> m = ComputeTargetMetrics(p, Gt(), kAlongX);
    EXPECT_FALSE(m.ok());
    EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
    return std::string(m.status().message());
  };
  EXPECT_EQ(message({}), "prediction has no modes");

  MultiModalPrediction p{.modes = {Gt(), Gt()}, .probabilities = {1}};
  EXPECT_EQ(message(p), "prediction has 1 probabilities for 2 modes (need one per mode)");

  p = {.modes = {Gt(), {{1, 0}, {2, 0}, {3, 0}}}, .probabilities = {0.5, 0.5}};
  EXPECT_EQ(message(p), "prediction mode 1 has 3 steps, expected 4 (the ground-truth horizon)");

  p = {.modes = {Gt(), Gt()}, .probabilities = {0.5, 0.5}};
  p.modes[0][2].y = INFINITY;
  EXPECT_EQ(message(p), "prediction mode 0 step 2 is not finite (3, inf)");

  p = {.modes = {Gt(), Gt()}, .probabilities = {0.5, NAN}};
  EXPECT_EQ(message(p), "prediction probability 1 is not finite (nan)");

  p = {.modes = {Gt(), Gt()}, .probabilities = {1.5, -0.5}};
  EXPECT_EQ(message(p), "prediction probability 1 is -0.5; probabilities must be >= 0");

  EXPECT_EQ(ValidatePrediction({.modes = {Gt()}, .probabilities = {1}}, 0).message(),
            "prediction horizon must be at least 1 step");
  EXPECT_TRUE(ValidatePrediction({.modes = {Gt()}, .probabilities = {1}}, 4).ok());
}

TEST(ValidationTest, RejectsBadGroundTruthFinalStateAndOptions) {
  const MultiModalPrediction p{.modes = {Gt()}, .probabilities = {1}};
  EXPECT_EQ(ComputeTargetMetrics(p, {}, kAlongX).status().message(), "ground truth is empty");
  EXPECT_THAT(ComputeTargetMetrics(p, Gt(), {0.0, -1.0}).status().message(),
              HasSubstr("finite speed >= 0"));
  EXPECT_THAT(ComputeTargetMetrics(p, Gt(), {NAN, 1.0}).status().message(),
              HasSubstr("finite heading"));
  EXPECT_EQ(ComputeTargetMetrics(p, Gt(), kAlongX, {.ks = {}}).status().message(),
            "metrics need at least one K");
  EXPECT_EQ(ComputeTargetMetrics(p, Gt(), kAlongX, {.ks = {0, 6}}).status().message(),
            "K must be >= 1");
  EXPECT_EQ(ComputeTargetMetrics(p, Gt(), kAlongX, {.ks = {6, 1}}).status().message(),
            "K values must be strictly increasing (1 follows 6)");
  // Finite coordinates whose difference overflows.
  const MultiModalPrediction far{.modes = {{{1e308, 0}, {1e308, 0}, {1e308, 0}, {1e308, 0}}},
                                 .probabilities = {1}};
  EXPECT_THAT(ComputeTargetMetrics(far, {{-1e308, 0}, {-1e308, 0}, {-1e308, 0}, {-1e308, 0}},
                                   kAlongX)
                  .status()
                  .message(),
              HasSubstr("overflow"));
}

// ---- Accumulator -------------------------------------------------------------

// A hand-made TargetMetrics for ks {1, 6}.
TargetMetrics Made(double ade1, double fde1, double ade6, double fde6, double brier6,
                   bool imiss6, bool fewer6 = false) {
  TargetMetrics m;
  m.by_k.resize(2);
  m.by_k[0] = {.k = 1, .modes_used = 1, .min_ade = ade1, .min_fde = fde1, .miss = fde1 > 2.0,
               .brier_min_fde = fde1};
  m.by_k[1] = {.k = 6, .modes_used = fewer6 ? 2u : 6u, .min_ade = ade6, .min_fde = fde6,
               .miss = fde6 > 2.0, .brier_min_fde = brier6, .interaction_miss = imiss6,
               .fewer_modes_than_k = fewer6};
  return m;
}

TEST(AccumulatorTest, CountsWindowsDistinctlyAndAveragesOverTargets) {
  MetricsAccumulator acc;
  // Source "b" added first to check the sort. b: one window "w1", one target.
  ASSERT_TRUE(acc.Add("b", "w1", Made(4, 8, 3, 6, 7, true)).ok());
  // Source "a": window w1 with two targets, w2 with one: 2 windows, 3 targets.
  ASSERT_TRUE(acc.Add("a", "w1", Made(1, 2, 0.5, 1, 1.5, false)).ok());
  ASSERT_TRUE(acc.Add("a", "w1", Made(2, 4, 1.0, 2, 2.5, false)).ok());
  ASSERT_TRUE(acc.Add("a", "w2", Made(3, 6, 1.5, 3, 3.5, true, true)).ok());

  const std::vector<MetricsRow> rows = acc.Rows();
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].name, "a");
  EXPECT_EQ(rows[1].name, "b");
  EXPECT_EQ(rows[2].name, "all");
  EXPECT_EQ(rows[0].windows, 2u);
  EXPECT_EQ(rows[0].targets, 3u);
  EXPECT_EQ(rows[1].windows, 1u);
  EXPECT_EQ(rows[1].targets, 1u);
  // "a"/w1 and "b"/w1 are different windows.
  EXPECT_EQ(rows[2].windows, 3u);
  EXPECT_EQ(rows[2].targets, 4u);

  // a: minADE1 (1+2+3)/3 = 2, minFDE1 (2+4+6)/3 = 4, MR1 (0+1+1)/3 = 2/3,
  //    minFDE6 (1+2+3)/3 = 2, MR6 1/3, brier6 (1.5+2.5+3.5)/3 = 2.5,
  //    INTERACTION MR6 1/3, one target short of modes.
  const MeanMetricsAtK& a1 = rows[0].by_k[0];
  const MeanMetricsAtK& a6 = rows[0].by_k[1];
  EXPECT_EQ(a1.k, 1u);
  EXPECT_EQ(a1.min_ade, 2.0);
  EXPECT_EQ(a1.min_fde, 4.0);
  EXPECT_EQ(a1.miss_rate, 2.0 / 3.0);
  EXPECT_EQ(a6.k, 6u);
  EXPECT_EQ(a6.min_ade, 1.0);
  EXPECT_EQ(a6.min_fde, 2.0);
  EXPECT_EQ(a6.miss_rate, 1.0 / 3.0);
  EXPECT_EQ(a6.brier_min_fde, 2.5);
  EXPECT_EQ(a6.interaction_miss_rate, 1.0 / 3.0);
  EXPECT_EQ(a6.targets_with_fewer_modes, 1u);
  EXPECT_EQ(a1.targets_with_fewer_modes, 0u);
  // all: over 4 targets, not the mean of the two source means:
  //   minFDE6 (1+2+3+6)/4 = 3 (mean of means would be (2+6)/2 = 4),
  //   minADE1 (1+2+3+4)/4 = 2.5, MR6 (0+0+1+1)/4 = 0.5,
  //   brier6 (1.5+2.5+3.5+7)/4 = 3.625, INTERACTION MR6 2/4 = 0.5.
  const MeanMetricsAtK& all1 = rows[2].by_k[0];
  const MeanMetricsAtK& all6 = rows[2].by_k[1];
  EXPECT_EQ(all1.min_ade, 2.5);
  EXPECT_EQ(all1.miss_rate, 0.75);
  EXPECT_EQ(all6.min_fde, 3.0);
  EXPECT_EQ(all6.miss_rate, 0.5);
  EXPECT_EQ(all6.brier_min_fde, 3.625);
  EXPECT_EQ(all6.interaction_miss_rate, 0.5);
  EXPECT_EQ(all6.targets_with_fewer_modes, 1u);
}

TEST(AccumulatorTest, MarkdownExactText) {
  MetricsAccumulator acc;
  // a: minADE1 1, minFDE1 2.5 (miss), minADE6 0.5, minFDE6 1, brier6 1.125.
  // b: minADE1 2, minFDE1 3.5 (miss), minADE6 1.5, minFDE6 3 (miss),
  //    brier6 3.375, INTERACTION miss.
  // all: 1.5, 3, 1, 1, 2, 0.5, (1.125 + 3.375)/2 = 2.25, 0.5.
  ASSERT_TRUE(acc.Add("b", "x", Made(2, 3.5, 1.5, 3, 3.375, true)).ok());
  ASSERT_TRUE(acc.Add("a", "x", Made(1, 2.5, 0.5, 1, 1.125, false)).ok());
  EXPECT_EQ(acc.ToMarkdown(),
            "| source | windows | targets | minADE1 | minFDE1 | MR1 | minADE6 | minFDE6 | MR6 "
            "| brier-minFDE6 | INTERACTION MR6 |\n"
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n"
            "| a | 1 | 1 | 1.000 | 2.500 | 1.000 | 0.500 | 1.000 | 0.000 | 1.125 | 0.000 |\n"
            "| b | 1 | 1 | 2.000 | 3.500 | 1.000 | 1.500 | 3.000 | 1.000 | 3.375 | 1.000 |\n"
            "| all | 2 | 2 | 1.500 | 3.000 | 1.000 | 1.000 | 2.000 | 0.500 | 2.250 | 0.500 |\n");
}

TEST(MetricsTest, InteractionMissesSplitIntoLateralAndLongitudinal) {
  // At 10 m/s the longitudinal threshold is 2 m. Mode A is on the path but 3 m
  // short; mode B is 0.5 m ahead but 1.5 m to the side: both miss.
  MultiModalPrediction on_path;
  on_path.modes = {LastShifted(-3, 0.2), LastShifted(0.5, 1.5)};
  on_path.probabilities = {0.5, 0.5};
  const MetricsAtK longitudinal = *MustCompute(on_path).At(6);
  EXPECT_TRUE(longitudinal.interaction_miss);
  EXPECT_TRUE(longitudinal.interaction_longitudinal_miss);
  // Without mode A every mode is off the path: a lateral miss.
  MultiModalPrediction off_path;
  off_path.modes = {LastShifted(0.5, 1.5), LastShifted(0, -1.2)};
  off_path.probabilities = {0.5, 0.5};
  const MetricsAtK lateral = *MustCompute(off_path).At(6);
  EXPECT_TRUE(lateral.interaction_miss);
  EXPECT_FALSE(lateral.interaction_longitudinal_miss);
  // A hit is neither, even with a mode on the path at the wrong distance.
  MultiModalPrediction hit;
  hit.modes = {LastShifted(-3, 0), LastShifted(0.5, 0.5)};
  hit.probabilities = {0.5, 0.5};
  const MetricsAtK hits = *MustCompute(hit).At(6);
  EXPECT_FALSE(hits.interaction_miss);
  EXPECT_FALSE(hits.interaction_longitudinal_miss);

  MetricsAccumulator acc;
  ASSERT_TRUE(acc.Add("s", "w1", MustCompute(on_path)).ok());
  ASSERT_TRUE(acc.Add("s", "w2", MustCompute(off_path)).ok());
  ASSERT_TRUE(acc.Add("s", "w3", MustCompute(hit)).ok());
  ASSERT_TRUE(acc.Add("s", "w4", MustCompute(on_path)).ok());
  const MeanMetricsAtK all = acc.Rows().back().by_k.back();
  EXPECT_EQ(all.interaction_miss_rate, 0.75);
  EXPECT_EQ(all.interaction_longitudinal_miss_rate, 0.5);
  EXPECT_EQ(all.interaction_lateral_miss_rate, 0.25);
  EXPECT_EQ(acc.MissSplitMarkdown("manoeuvre"),
            "| manoeuvre | targets | INTERACTION MR6 | lateral | longitudinal | longitudinal "
            "share |\n"
            "| --- | ---: | ---: | ---: | ---: | ---: |\n"
            "| s | 4 | 0.750 | 0.250 | 0.500 | 0.667 |\n"
            "| all | 4 | 0.750 | 0.250 | 0.500 | 0.667 |\n");
  const nlohmann::json j = nlohmann::json::parse(acc.ToJson());
  EXPECT_EQ(j["rows"][0]["by_k"][1]["interaction_MR_lateral"].get<double>(), 0.25);
  EXPECT_EQ(j["rows"][0]["by_k"][1]["interaction_MR_longitudinal"].get<double>(), 0.5);
}

TEST(AccumulatorTest, MarkdownNotesTargetsWithFewerModes) {
  MetricsAccumulator acc;
  ASSERT_TRUE(acc.Add("a", "x", Made(1, 1, 1, 1, 1, false, true)).ok());
  ASSERT_TRUE(acc.Add("a", "y", Made(1, 1, 1, 1, 1, false, false)).ok());
  EXPECT_THAT(acc.ToMarkdown(),
              HasSubstr("\nNote: 1 of 2 targets had fewer than 6 modes; their K=6 metrics use "
                        "the modes given (no padding, as in Argoverse).\n"));
}

TEST(AccumulatorTest, EmptyAccumulatorHasAnEmptyAllRow) {
  MetricsAccumulator acc;
  EXPECT_EQ(acc.ToMarkdown(),
            "| source | windows | targets | minADE1 | minFDE1 | MR1 | minADE6 | minFDE6 | MR6 "
            "| brier-minFDE6 | INTERACTION MR6 |\n"
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n"
            "| all | 0 | 0 | - | - | - | - | - | - | - | - |\n");
  const nlohmann::json j = nlohmann::json::parse(acc.ToJson());
  ASSERT_EQ(j["rows"].size(), 1u);
  EXPECT_TRUE(j["rows"][0]["by_k"][0]["minADE"].is_null());
}

TEST(AccumulatorTest, JsonParsesBackWithExactValues) {
  MetricsAccumulator acc;
  // Three targets in "s": minADE1 1, 0, 0 -> mean exactly 1.0 / 3.0 (the
  // Markdown would round it to 0.333; the JSON must not).
  ASSERT_TRUE(acc.Add("s", "w", Made(1, 1, 1, 1, 1, false)).ok());
  ASSERT_TRUE(acc.Add("s", "w", Made(0, 1, 0, 1, 1, false)).ok());
  ASSERT_TRUE(acc.Add("s", "v", Made(0, 1, 0.1, 1, 1.2, true, true)).ok());
  const nlohmann::json j = nlohmann::json::parse(acc.ToJson());
  EXPECT_EQ(j["ks"], nlohmann::json::array({1, 6}));
  EXPECT_EQ(j["miss_threshold_m"].get<double>(), 2.0);
  ASSERT_EQ(j["rows"].size(), 2u);
  const nlohmann::json& s = j["rows"][0];
  EXPECT_EQ(s["name"], "s");
  EXPECT_EQ(s["windows"].get<int>(), 2);
  EXPECT_EQ(s["targets"].get<int>(), 3);
  EXPECT_EQ(s["by_k"][0]["k"].get<int>(), 1);
  EXPECT_EQ(s["by_k"][0]["minADE"].get<double>(), 1.0 / 3.0);
  EXPECT_EQ(s["by_k"][1]["k"].get<int>(), 6);
  // (1 + 0 + 0.1) / 3 and (1 + 1 + 1.2) / 3, as the accumulator computes them.
  EXPECT_EQ(s["by_k"][1]["minADE"].get<double>(), (1.0 + 0.1) / 3.0);
  EXPECT_EQ(s["by_k"][1]["brier_minFDE"].get<double>(), (2.0 + 1.2) / 3.0);
  EXPECT_EQ(s["by_k"][1]["MR"].get<double>(), 0.0);
  EXPECT_EQ(s["by_k"][1]["interaction_MR"].get<double>(), 1.0 / 3.0);
  EXPECT_EQ(s["by_k"][1]["targets_with_fewer_modes"].get<int>(), 1);
  EXPECT_EQ(j["rows"][1]["name"], "all");
  EXPECT_EQ(j["rows"][1]["by_k"][0]["minADE"].get<double>(), 1.0 / 3.0);
}

TEST(AccumulatorTest, RejectsReservedNamesAndMismatchedKs) {
  MetricsAccumulator acc;
  EXPECT_EQ(acc.Add("", "w", Made(1, 1, 1, 1, 1, false)).message(),
            "source name must not be empty");
  EXPECT_THAT(acc.Add("all", "w", Made(1, 1, 1, 1, 1, false)).message(), HasSubstr("reserved"));
  MultiModalPrediction p{.modes = {Gt()}, .probabilities = {1}};
  const TargetMetrics only_k1 = MustCompute(p, Gt(), kAlongX, {.ks = {1}});
  EXPECT_THAT(acc.Add("s", "w", only_k1).message(), HasSubstr("other K values"));
  TargetMetrics nan = Made(1, 1, 1, 1, 1, false);
  nan.by_k[1].min_ade = NAN;
  EXPECT_EQ(acc.Add("s", "w", nan).message(), "target metrics at K=6 are not finite");
  // Nothing was added by the rejected calls.
  EXPECT_EQ(acc.Rows().size(), 1u);
  EXPECT_EQ(acc.Rows()[0].targets, 0u);
}

TEST(AccumulatorTest, EndToEndFromComputedMetrics) {
  // Two computed targets in one window: FDE6 1 and 0.5 -> mean 0.75.
  MetricsAccumulator acc;
  MultiModalPrediction p1{.modes = {Shifted(0, 1)}, .probabilities = {1}};
  MultiModalPrediction p2{.modes = {Shifted(0.5, 0)}, .probabilities = {1}};
  ASSERT_TRUE(acc.Add("interaction", "DR_X/1/0", MustCompute(p1)).ok());
  ASSERT_TRUE(acc.Add("interaction", "DR_X/1/0", MustCompute(p2)).ok());
  const std::vector<MetricsRow> rows = acc.Rows();
  EXPECT_EQ(rows[0].windows, 1u);
  EXPECT_EQ(rows[0].targets, 2u);
  EXPECT_EQ(rows[0].by_k[1].min_fde, 0.75);
  EXPECT_EQ(rows[0].by_k[1].targets_with_fewer_modes, 2u);
}

}  // namespace
}  // namespace lanercnn::eval
