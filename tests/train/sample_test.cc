// History truncation of training samples (sample.h).
#include "lanercnn/train/sample.h"

#include <map>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "sample_cache.h"
#include "train/train_test_support.h"

namespace lanercnn::train {
namespace {

// A window of `tracks` fully observed tracks (20 past + 30 future steps).
input::Window ManyTracks(int tracks) {
  input::Window w;
  w.id = "rec@4.2";
  w.past_steps = 20;
  w.future_steps = 30;
  for (int t = 0; t < tracks; ++t) {
    input::WindowTrack track;
    track.id = "actor-" + std::to_string(t);
    for (int i = 0; i < 50; ++i) track.steps.push_back({true, 1.0 * i, 2.0 * t, 0.0, {}, {}});
    w.tracks.push_back(track);
  }
  w.target_indices = {0, 1};
  return w;
}

int ObservedPast(const input::Window& w, const input::WindowTrack& t) {
  int n = 0;
  for (int i = 0; i < w.past_steps; ++i) n += t.steps[i].valid ? 1 : 0;
  return n;
}

TEST(TruncateHistoriesTest, KeepsTheLastStepsOfTheDrawnShareOfTracks) {
  const input::Window w = ManyTracks(2000);
  SampleOptions options;
  options.truncation.probability = 0.4;
  options.truncation.min_steps = 2;
  const input::Window t = TruncateHistories(w, options);
  ASSERT_EQ(t.tracks.size(), w.tracks.size());
  int truncated = 0;
  std::map<int, int> lengths;
  for (size_t k = 0; k < t.tracks.size(); ++k) {
    const int kept = ObservedPast(t, t.tracks[k]);
    if (kept == 20) continue;
    ++truncated;
    ++lengths[kept];
    for (int i = 0; i < 20; ++i) {
      // The kept steps are the last ones, and unchanged.
      EXPECT_EQ(t.tracks[k].steps[i].valid, i >= 20 - kept) << k << " " << i;
      if (t.tracks[k].steps[i].valid) {
        EXPECT_EQ(t.tracks[k].steps[i].x, w.tracks[k].steps[i].x);
      }
    }
    // The future is never touched.
    for (int i = 20; i < 50; ++i) ASSERT_TRUE(t.tracks[k].steps[i].valid);
  }
  EXPECT_NEAR(truncated / 2000.0, 0.4, 0.04);
  // Every length of [2, 19] is drawn, none outside it.
  EXPECT_EQ(lengths.size(), 18u);
  EXPECT_EQ(lengths.begin()->first, 2);
  EXPECT_EQ(lengths.rbegin()->first, 19);
  EXPECT_EQ(t.target_indices, w.target_indices);
}

TEST(TruncateHistoriesTest, DeterministicPerWindowAndOffByDefault) {
  const input::Window w = ManyTracks(50);
  const input::Window same = TruncateHistories(w, {});
  for (size_t k = 0; k < w.tracks.size(); ++k) EXPECT_EQ(ObservedPast(same, same.tracks[k]), 20);
  SampleOptions options;
  options.truncation.probability = 1.0;
  options.truncation.min_steps = 5;
  const input::Window a = TruncateHistories(w, options);
  const input::Window b = TruncateHistories(w, options);
  input::Window other_id = w;
  other_id.id = "rec@4.3";
  const input::Window c = TruncateHistories(other_id, options);
  int differ = 0;
  for (size_t k = 0; k < w.tracks.size(); ++k) {
    EXPECT_EQ(ObservedPast(a, a.tracks[k]), ObservedPast(b, b.tracks[k]));
    EXPECT_GE(ObservedPast(a, a.tracks[k]), 5);
    EXPECT_LT(ObservedPast(a, a.tracks[k]), 20);
    differ += ObservedPast(a, a.tracks[k]) != ObservedPast(c, c.tracks[k]) ? 1 : 0;
  }
  EXPECT_GT(differ, 25) << "another window draws other lengths";
}

TEST(TruncateHistoriesTest, SamplesEncodeTheTruncatedWindowAndHaveTheirOwnCacheKey) {
  auto scene = lanercnn::testing::FixtureScene("sample_truncated");
  const input::Window w = lanercnn::testing::WithConstantVelocityFuture(scene.window);
  SampleOptions options;
  options.truncation.probability = 1.0;
  auto sample = BuildSample(*scene.region, w, model::ModelConfig{}, options);
  ASSERT_TRUE(sample.ok()) << sample.status();
  const input::Window truncated = TruncateHistories(w, options);
  for (size_t k = 0; k < w.tracks.size(); ++k) {
    EXPECT_EQ(ObservedPast(sample->window, sample->window.tracks[k]),
              ObservedPast(truncated, truncated.tracks[k]));
  }
  auto direct = model::EncodeScene(*scene.region, truncated, lanercnn::testing::AllTracks(truncated),
                                   model::ModelConfig{});
  ASSERT_TRUE(direct.ok()) << direct.status();
  EXPECT_TRUE(sample->input.node_features == direct->node_features);
  EXPECT_EQ(sample->input.shortcut_valid, direct->shortcut_valid);
  EXPECT_FALSE(sample->labels.empty()) << "truncated targets are still supervised";
  EXPECT_NE(CacheKey({}, {}, options), CacheKey({}, {}, SampleOptions{}));
}

}  // namespace
}  // namespace lanercnn::train
