#include "lanercnn/input/window.h"

#include "gtest/gtest.h"

namespace lanercnn::input {
namespace {

// A window of 10 past and 30 future steps whose tracks' x is the step index.
Window Counting(int past_steps) {
  Window w;
  w.past_steps = past_steps;
  w.future_steps = 30;
  for (const char* id : {"a", "b"}) {
    WindowTrack t;
    t.id = id;
    for (int i = 0; i < past_steps + 30; ++i) t.steps.push_back({true, 1.0 * i, 0.0, {}, {}, {}});
    w.tracks.push_back(t);
  }
  w.target_indices = {0};
  return w;
}

TEST(WindowTest, TheGridNamesThePresent) {
  const Window w = Counting(10);
  EXPECT_EQ(w.grid().steps(), 40);
  EXPECT_EQ(w.grid().present_index(), 9);
  EXPECT_EQ(w.present(w.tracks[0]).x, 9.0);
}

TEST(WithPastStepsTest, PrependsUnobservedStepsAndKeepsThePresent) {
  const Window w = Counting(10);
  const Window longer = WithPastSteps(w, 20);
  EXPECT_EQ(longer.past_steps, 20);
  EXPECT_EQ(longer.future_steps, w.future_steps);
  ASSERT_EQ(longer.tracks.size(), w.tracks.size());
  for (size_t t = 0; t < w.tracks.size(); ++t) {
    ASSERT_EQ(longer.tracks[t].steps.size(), 50u);
    for (int i = 0; i < 10; ++i) EXPECT_FALSE(longer.tracks[t].steps[i].valid) << i;
    EXPECT_EQ(longer.present(longer.tracks[t]).x, w.present(w.tracks[t]).x);
    EXPECT_EQ(longer.tracks[t].steps.back().x, w.tracks[t].steps.back().x);
  }
  EXPECT_EQ(longer.target_indices, w.target_indices);
}

TEST(WithPastStepsTest, DropsTheOldestStepsWhenShorter) {
  const Window w = Counting(20);
  const Window shorter = WithPastSteps(w, 5);
  EXPECT_EQ(shorter.past_steps, 5);
  ASSERT_EQ(shorter.tracks[0].steps.size(), 35u);
  EXPECT_EQ(shorter.tracks[0].steps[0].x, w.tracks[0].steps[15].x);
  EXPECT_EQ(shorter.present(shorter.tracks[0]).x, w.present(w.tracks[0]).x);
  EXPECT_EQ(WithPastSteps(shorter, 20).tracks[0].steps.size(), 50u);
}

}  // namespace
}  // namespace lanercnn::input
