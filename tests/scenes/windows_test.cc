#include "lanercnn/scenes/windows.h"

#include <set>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace lanercnn::scenes {
namespace {

Actor Track(const std::string& id, ActorType type, int first_frame, int last_frame,
            std::set<int> missing = {}) {
  Actor a;
  a.id = id;
  a.type = type;
  for (int f = first_frame; f <= last_frame; ++f) {
    if (missing.count(f)) continue;
    a.states.push_back({0.1 * f, 1.0 * f, 2.0, 0.0, 10.0, 0.0});
  }
  return a;
}

Scene MakeScene() {
  Scene s;
  s.source = "test";
  s.recording_id = "rec";
  s.map_id = "map";
  s.actors.push_back(Track("car", ActorType::kVehicle, 0, 99));         // frames 0..99
  s.actors.push_back(Track("late", ActorType::kTruck, 30, 99));         // starts at 30
  s.actors.push_back(Track("holey", ActorType::kVehicle, 0, 99, {55})); // one missing frame
  s.actors.push_back(Track("walker", ActorType::kPedestrian, 0, 99));
  return s;
}

TEST(MakeWindowsTest, PresentsEveryStrideWithFullyObservedVehicleTargets) {
  const std::vector<Window> w = MakeWindows(MakeScene(), {});
  // Presents 19, 29, ..., 69 (69 + 30 = 99 is the last frame).
  ASSERT_EQ(w.size(), 6u);
  EXPECT_EQ(w[0].present_frame, 19);
  EXPECT_EQ(w.back().present_frame, 69);
  EXPECT_EQ(w[0].id, "rec@19");
  EXPECT_NEAR(w[0].present_time, 1.9, 1e-12);
  // At 19: car and holey are targets (holey's gap at 55 is outside 0..49); walker is context.
  ASSERT_EQ(w[0].target_indices.size(), 2u);
  EXPECT_EQ(w[0].tracks[0].id, "car");
  EXPECT_EQ(w[0].tracks[1].id, "holey");
  EXPECT_EQ(w[0].tracks.size(), 3u) << "late is not observed at frame 19";
  // At 49, late (from 30) is fully observed from 30..79; holey misses 55.
  const Window& w49 = w[3];
  ASSERT_EQ(w49.present_frame, 49);
  std::vector<std::string> targets;
  for (int i : w49.target_indices) targets.push_back(w49.tracks[i].id);
  EXPECT_THAT(targets, ::testing::ElementsAre("car", "late"));
  const WindowTrack& holey = w49.tracks[2];
  EXPECT_EQ(holey.id, "holey");
  EXPECT_FALSE(holey.steps[55 - 30].valid);
  EXPECT_TRUE(holey.steps[54 - 30].valid);
}

// Found by fuzz_scenes_interaction (and the Argoverse 2 readers): one state
// with a timestamp far in the future made MakeWindows allocate a slot per
// frame of the jump (terabytes) and walk every frame looking for presents.
TEST(MakeWindowsTest, AHugeTimestampJumpCostsNothing) {
  Scene s = MakeScene();
  Actor jumper = Track("jumper", ActorType::kVehicle, 0, 60);
  jumper.states.push_back({1e13, 0.0, 0.0, 0.0, 0.0, 0.0});   // 10^14 frames later.
  jumper.states.push_back({1e300, 0.0, 0.0, 0.0, 0.0, 0.0});  // Beyond any int64 frame.
  s.actors.push_back(jumper);
  const std::vector<Window> w = MakeWindows(s, {});
  // The same presents as without the jump; jumper is a target where 0..60 covers the window.
  ASSERT_EQ(w.size(), 6u);
  EXPECT_EQ(w.back().present_frame, 69);
  int jumper_targets = 0;
  for (const Window& win : w) {
    for (int i : win.target_indices) jumper_targets += win.tracks[i].id == "jumper";
  }
  EXPECT_EQ(jumper_targets, 2) << "presents 19 and 29 (29 + 30 <= 60)";
}

TEST(MakeWindowsTest, WindowsNeverSpanAGapAndResumeAfterIt) {
  Scene s;
  s.recording_id = "gap";
  s.actors.push_back(Track("car", ActorType::kVehicle, 0, 59));
  Actor later = Track("car", ActorType::kVehicle, 1000, 1059);
  s.actors[0].states.insert(s.actors[0].states.end(), later.states.begin(), later.states.end());
  const std::vector<Window> w = MakeWindows(s, {});
  std::vector<int64_t> presents;
  for (const Window& win : w) presents.push_back(win.present_frame);
  // Presents 19, 29 before the gap; on the same stride grid after it:
  // 1019 + 30 <= 1059 and 1029 + 30 <= 1059.
  EXPECT_THAT(presents, ::testing::ElementsAre(19, 29, 1019, 1029));
}

TEST(MakeWindowsTest, TrackStepsLineUpWithTheGrid) {
  const std::vector<Window> w = MakeWindows(MakeScene(), {});
  const WindowTrack& car = w[0].tracks[0];
  ASSERT_EQ(car.steps.size(), 50u);
  EXPECT_DOUBLE_EQ(car.steps[0].x, 0.0);
  EXPECT_DOUBLE_EQ(w[0].present(car).x, 19.0);
  EXPECT_DOUBLE_EQ(car.steps[49].x, 49.0);
  EXPECT_EQ(car.steps[49].vx, 10.0);
}

TEST(MakeWindowsTest, JitteredTimestampsSnapToTheGrid) {
  Scene s = MakeScene();
  for (ActorState& st : s.actors[0].states) st.t += 0.02;  // within 0.3 dt
  const std::vector<Window> w = MakeWindows(s, {});
  ASSERT_FALSE(w.empty());
  EXPECT_EQ(w[0].tracks[0].id, "car");
  for (ActorState& st : s.actors[0].states) st.t += 0.03;  // now 0.05 = 0.5 dt off
  const std::vector<Window> off = MakeWindows(s, {});
  for (const Window& x : off) {
    for (int i : x.target_indices) EXPECT_NE(x.tracks[i].id, "car");
  }
}

TEST(MakeWindowsTest, PerTrackCapIsDeterministicAndSeeded) {
  WindowOptions o;
  o.max_windows_per_track = 2;
  o.seed = 7;
  auto presents_of = [](const std::vector<Window>& ws, const std::string& id) {
    std::vector<int64_t> p;
    for (const Window& w : ws)
      for (int i : w.target_indices)
        if (w.tracks[i].id == id) p.push_back(w.present_frame);
    return p;
  };
  const auto a = MakeWindows(MakeScene(), o);
  const auto b = MakeWindows(MakeScene(), o);
  EXPECT_EQ(presents_of(a, "car"), presents_of(b, "car"));
  EXPECT_EQ(presents_of(a, "car").size(), 2u);
  EXPECT_EQ(presents_of(a, "late").size(), 2u);
  // Some seed picks a different pair for "car" (6 candidates, 15 pairs).
  bool differs = false;
  for (uint64_t seed = 8; seed < 40 && !differs; ++seed) {
    o.seed = seed;
    differs = presents_of(MakeWindows(MakeScene(), o), "car") != presents_of(a, "car");
  }
  EXPECT_TRUE(differs);
}

TEST(MakeWindowsTest, FocalOnlyAndConfigurablePast) {
  Scene s = MakeScene();
  s.focal_actor_ids = {"late"};
  WindowOptions o;
  o.targets = TargetRule::kFocalOnly;
  o.past_steps = 10;  // the INTERACTION benchmark's 1 s
  const auto w = MakeWindows(s, o);
  ASSERT_FALSE(w.empty());
  EXPECT_EQ(w[0].present_frame, 39);  // 30 + 10 - 1, on the stride grid 9, 19, 29, 39
  for (const Window& x : w) {
    ASSERT_EQ(x.target_indices.size(), 1u);
    EXPECT_EQ(x.tracks[0].id, "late");
    EXPECT_EQ(x.tracks[0].steps.size(), 40u);
  }
  o.targets = TargetRule::kAllFullyObserved;
  const auto all = MakeWindows(MakeScene(), o);
  EXPECT_EQ(all[0].target_indices.size(), 3u) << "car, holey and walker";
}

TEST(WithPastStepsTest, PrependsUnobservedStepsAndKeepsThePresent) {
  WindowOptions o;
  o.past_steps = 10;
  const Window w = MakeWindows(MakeScene(), o).front();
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
  const Window w = MakeWindows(MakeScene(), {}).front();  // 20 past steps.
  const Window shorter = WithPastSteps(w, 5);
  EXPECT_EQ(shorter.past_steps, 5);
  ASSERT_EQ(shorter.tracks[0].steps.size(), 35u);
  EXPECT_EQ(shorter.tracks[0].steps[0].x, w.tracks[0].steps[15].x);
  EXPECT_EQ(shorter.present(shorter.tracks[0]).x, w.present(w.tracks[0]).x);
  EXPECT_EQ(WithPastSteps(shorter, 20).tracks[0].steps.size(), 50u);
}

}  // namespace
}  // namespace lanercnn::scenes
