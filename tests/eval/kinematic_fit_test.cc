// Tests of the multi-modal kinematic fit: the candidate grid, the greedy
// selection with its swaps on hand-made samples whose answer is known, the
// probabilities as smoothed win counts, and the C++ it writes.
#include "kinematic_fit.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace lanercnn::eval {
namespace {

using model::KinematicMode;

constexpr double kPi = std::numbers::pi;

// An actor at the origin moving east at 1 m/s that, after 1 s, is at
// (x_end, 0).
KinematicFitSample EastThenAt(double x_end) {
  KinematicFitSample s;
  s.motion.vx = 1.0;
  s.motion.speed = 1.0;
  s.motion.heading = 0.0;
  s.motion.heading_known = true;
  s.motion.speed_along_heading = 1.0;
  s.final_truth = {x_end, 0.0};
  return s;
}

bool Same(const KinematicMode& a, double offset, double scale, double start) {
  return std::abs(a.heading_offset_rad - offset) < 1e-12 && a.speed_scale == scale &&
         a.start_speed_mps == start;
}

TEST(KinematicFitTest, CandidatesStartWithConstantVelocityAndStayPutOnce) {
  for (const KinematicCandidateGrid& grid : {DefaultMovingGrid(), DefaultStationaryGrid()}) {
    const std::vector<KinematicMode> c = CandidateModes(grid);
    ASSERT_FALSE(c.empty());
    EXPECT_TRUE(Same(c[0], 0.0, 1.0, 0.0));
    EXPECT_EQ(std::count_if(c.begin(), c.end(),
                            [](const KinematicMode& m) {
                              return m.speed_scale == 0.0 && m.start_speed_mps == 0.0;
                            }),
              1);
    for (size_t i = 0; i < c.size(); ++i) {
      for (size_t j = i + 1; j < c.size(); ++j) EXPECT_FALSE(c[i] == c[j]) << i << " " << j;
    }
  }
  // 24 offsets x 13 non-zero scales (constant velocity among them), and staying put.
  EXPECT_EQ(CandidateModes(DefaultMovingGrid()).size(), 24u * 13u + 1u);
}

TEST(KinematicFitTest, SwapsUndoAGreedyPickThatLaterPicksMakeRedundant) {
  // Ten actors reverse at 1 m/s, ten at 3 m/s, three at 2.2 m/s. Greedy
  // takes "reverse at 2" first (best alone), then one of 1 or 3; the best
  // three with constant velocity are 1 and 3.
  std::vector<KinematicFitSample> samples;
  for (int i = 0; i < 10; ++i) samples.push_back(EastThenAt(-1.0));
  for (int i = 0; i < 10; ++i) samples.push_back(EastThenAt(-3.0));
  for (int i = 0; i < 3; ++i) samples.push_back(EastThenAt(-2.2));
  KinematicCandidateGrid grid;
  grid.heading_offsets_deg = {0.0, 180.0};
  grid.speed_scales = {1.0, 2.0, 3.0};
  grid.start_speeds_mps = {0.0};
  const std::vector<KinematicMode> candidates = CandidateModes(grid);
  auto fit = FitKinematicModes(samples, candidates, 3, 1.0);
  ASSERT_TRUE(fit.ok()) << fit.status();
  ASSERT_EQ(fit->modes.size(), 3u);
  EXPECT_EQ(fit->samples, samples.size());
  // Wins: "reverse at 3" takes its ten and the three at 2.2, "reverse at 1"
  // its ten, constant velocity none; add-one smoothed over 23 + 3.
  EXPECT_TRUE(Same(fit->modes[0], kPi, 3.0, 0.0));
  EXPECT_TRUE(Same(fit->modes[1], kPi, 1.0, 0.0));
  EXPECT_TRUE(Same(fit->modes[2], 0.0, 1.0, 0.0));
  EXPECT_DOUBLE_EQ(fit->modes[0].probability, 14.0 / 26.0);
  EXPECT_DOUBLE_EQ(fit->modes[1].probability, 11.0 / 26.0);
  EXPECT_DOUBLE_EQ(fit->modes[2].probability, 1.0 / 26.0);
  EXPECT_TRUE(Same(fit->chosen_order[0], 0.0, 1.0, 0.0)) << "constant velocity keeps slot 0";
  EXPECT_NEAR(fit->set.mean_min_fde, 3 * 0.8 / 23.0, 1e-12);
  EXPECT_NEAR(fit->constant_velocity.mean_min_fde, (10 * 2.0 + 10 * 4.0 + 3 * 3.2) / 23.0, 1e-12);
  EXPECT_NEAR(fit->most_probable.mean_min_fde, (10 * 2.0 + 3 * 0.8) / 23.0, 1e-12);
  EXPECT_DOUBLE_EQ(fit->set.miss_rate, 0.0);
  EXPECT_NEAR(fit->constant_velocity.miss_rate, 13.0 / 23.0, 1e-12);
}

TEST(KinematicFitTest, NeverWorseThanConstantVelocityAndDeterministic) {
  // Walkers drifting left and right of their velocity, some slowing down.
  std::vector<KinematicFitSample> samples;
  for (int i = 0; i < 200; ++i) {
    const double turn = 0.01 * ((i * 37) % 41 - 20);
    const double speed = 1.0 - 0.004 * ((i * 13) % 50);
    KinematicFitSample s = EastThenAt(0.0);
    s.motion.position = {0.5 * i, -0.25 * i};
    s.final_truth = {s.motion.position.x + 3.0 * speed * std::cos(turn),
                     s.motion.position.y + 3.0 * speed * std::sin(turn)};
    samples.push_back(s);
  }
  const std::vector<KinematicMode> candidates = CandidateModes(DefaultMovingGrid());
  auto a = FitKinematicModes(samples, candidates, 6, 3.0);
  auto b = FitKinematicModes(samples, candidates, 6, 3.0);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(a->modes, b->modes);
  ASSERT_EQ(a->modes.size(), 6u);
  EXPECT_LT(a->set.mean_min_fde, a->constant_velocity.mean_min_fde);
  double sum = 0.0;
  for (size_t i = 0; i < a->modes.size(); ++i) {
    sum += a->modes[i].probability;
    if (i > 0) {
      EXPECT_LE(a->modes[i].probability, a->modes[i - 1].probability);
    }
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_NEAR(ScoreModes(samples, a->modes, 6, 3.0).mean_min_fde, a->set.mean_min_fde, 1e-12);
}

TEST(KinematicFitTest, RefusesWhatItCannotFit) {
  const std::vector<KinematicMode> candidates = CandidateModes(DefaultMovingGrid());
  const std::vector<KinematicFitSample> one = {EastThenAt(1.0)};
  EXPECT_EQ(FitKinematicModes({}, candidates, 6, 3.0).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FitKinematicModes(one, candidates, 0, 3.0).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FitKinematicModes(one, candidates, 6, 0.0).status().code(),
            absl::StatusCode::kInvalidArgument);
  const std::vector<KinematicMode> no_cv(candidates.begin() + 1, candidates.end());
  EXPECT_EQ(FitKinematicModes(one, no_cv, 6, 3.0).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(KinematicFitTest, WritesTheModesAsACxxArray) {
  const std::vector<KinematicMode> modes = {{0.0, 1.0, 0.0, 0.75},
                                            {-15.0 * kPi / 180.0, 0.5, 0.25, 0.25}};
  EXPECT_EQ(KinematicModesCpp("kTestModes", modes),
            "constexpr std::array<KinematicMode, 2> kTestModes = {{\n"
            "    {Deg(0), 1, 0, 0.750000},\n"
            "    {Deg(-15), 0.5, 0.25, 0.250000},\n"
            "}};\n");
}

}  // namespace
}  // namespace lanercnn::eval
