#include "lanercnn/scenes/windows.h"

#include <set>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace lanercnn::scenes {
namespace {

Actor Track(const std::string& id, input::ActorType type, int first_frame, int last_frame,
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
  s.actors.push_back(Track("car", input::ActorType::kVehicle, 0, 99));         // frames 0..99
  s.actors.push_back(Track("late", input::ActorType::kTruck, 30, 99));         // starts at 30
  s.actors.push_back(Track("holey", input::ActorType::kVehicle, 0, 99, {55})); // one missing frame
  s.actors.push_back(Track("walker", input::ActorType::kPedestrian, 0, 99));
  return s;
}

TEST(WindowIdTest, NamesThePresentTimeToTheMillisecondWithOneDecimalKept) {
  EXPECT_EQ(WindowId("DR_USA_Intersection_MA/vehicle_tracks_010", 52.0),
            "DR_USA_Intersection_MA/vehicle_tracks_010@52.0");
  EXPECT_EQ(WindowId("r", 11.0000000001), "r@11.0");
  EXPECT_EQ(WindowId("r", 0.1 + 0.2), "r@0.3");
  EXPECT_EQ(WindowId("r", 12.345), "r@12.345");
  EXPECT_EQ(WindowId("r", 12.34), "r@12.34");
  EXPECT_EQ(WindowId("r", 0.0), "r@0.0");
  EXPECT_EQ(WindowId("r", -0.25), "r@-0.25");
  EXPECT_EQ(WindowId("log", 1634567890.3), "log@1634567890.3");  // Epoch-second clocks.
}

TEST(MakeWindowsTest, IdsFollowTheRecordingsClockNotItsFirstState) {
  Scene s = MakeScene();
  for (Actor& a : s.actors) {
    for (ActorState& st : a.states) st.t += 100.0;  // The file's clock starts at 100 s.
  }
  const std::vector<input::Window> w = MakeWindows(s, {});
  ASSERT_FALSE(w.empty());
  EXPECT_EQ(w[0].present_frame, 19);
  EXPECT_EQ(w[0].id, "rec@101.9");
}

TEST(MakeWindowsTest, PresentsEveryStrideWithFullyObservedVehicleTargets) {
  const std::vector<input::Window> w = MakeWindows(MakeScene(), {});
  // Presents 19, 29, ..., 69 (69 + 30 = 99 is the last frame).
  ASSERT_EQ(w.size(), 6u);
  EXPECT_EQ(w[0].present_frame, 19);
  EXPECT_EQ(w.back().present_frame, 69);
  EXPECT_EQ(w[0].id, "rec@1.9");  // The present time on the recording's clock.
  EXPECT_NEAR(w[0].present_time, 1.9, 1e-12);
  // At 19: car and holey are targets (holey's gap at 55 is outside 0..49); walker is context.
  ASSERT_EQ(w[0].target_indices.size(), 2u);
  EXPECT_EQ(w[0].tracks[0].id, "car");
  EXPECT_EQ(w[0].tracks[1].id, "holey");
  EXPECT_EQ(w[0].tracks.size(), 3u) << "late is not observed at frame 19";
  // At 49, late (from 30) is fully observed from 30..79; holey misses 55.
  const input::Window& w49 = w[3];
  ASSERT_EQ(w49.present_frame, 49);
  std::vector<std::string> targets;
  for (int i : w49.target_indices) targets.push_back(w49.tracks[i].id);
  EXPECT_THAT(targets, ::testing::ElementsAre("car", "late"));
  const input::WindowTrack& holey = w49.tracks[2];
  EXPECT_EQ(holey.id, "holey");
  EXPECT_FALSE(holey.steps[55 - 30].valid);
  EXPECT_TRUE(holey.steps[54 - 30].valid);
}

// Found by fuzz_scenes_interaction (and the Argoverse 2 readers): one state
// with a timestamp far in the future made MakeWindows allocate a slot per
// frame of the jump (terabytes) and walk every frame looking for presents.
TEST(MakeWindowsTest, AHugeTimestampJumpCostsNothing) {
  Scene s = MakeScene();
  Actor jumper = Track("jumper", input::ActorType::kVehicle, 0, 60);
  jumper.states.push_back({1e13, 0.0, 0.0, 0.0, 0.0, 0.0});   // 10^14 frames later.
  jumper.states.push_back({1e300, 0.0, 0.0, 0.0, 0.0, 0.0});  // Beyond any int64 frame.
  s.actors.push_back(jumper);
  const std::vector<input::Window> w = MakeWindows(s, {});
  // The same presents as without the jump; jumper is a target where 0..60 covers the window.
  ASSERT_EQ(w.size(), 6u);
  EXPECT_EQ(w.back().present_frame, 69);
  int jumper_targets = 0;
  for (const input::Window& win : w) {
    for (int i : win.target_indices) jumper_targets += win.tracks[i].id == "jumper";
  }
  EXPECT_EQ(jumper_targets, 2) << "presents 19 and 29 (29 + 30 <= 60)";
}

TEST(MakeWindowsTest, WindowsNeverSpanAGapAndResumeAfterIt) {
  Scene s;
  s.recording_id = "gap";
  s.actors.push_back(Track("car", input::ActorType::kVehicle, 0, 59));
  Actor later = Track("car", input::ActorType::kVehicle, 1000, 1059);
  s.actors[0].states.insert(s.actors[0].states.end(), later.states.begin(), later.states.end());
  const std::vector<input::Window> w = MakeWindows(s, {});
  std::vector<int64_t> presents;
  for (const input::Window& win : w) presents.push_back(win.present_frame);
  // Presents 19, 29 before the gap; on the same stride grid after it:
  // 1019 + 30 <= 1059 and 1029 + 30 <= 1059.
  EXPECT_THAT(presents, ::testing::ElementsAre(19, 29, 1019, 1029));
}

TEST(MakeWindowsTest, TrackStepsLineUpWithTheGrid) {
  const std::vector<input::Window> w = MakeWindows(MakeScene(), {});
  const input::WindowTrack& car = w[0].tracks[0];
  ASSERT_EQ(car.steps.size(), 50u);
  EXPECT_DOUBLE_EQ(car.steps[0].x, 0.0);
  EXPECT_DOUBLE_EQ(w[0].present(car).x, 19.0);
  EXPECT_DOUBLE_EQ(car.steps[49].x, 49.0);
  EXPECT_EQ(car.steps[49].vx, 10.0);
}

TEST(MakeWindowsTest, StatesOffTheGridAreInterpolatedOntoIt) {
  Scene s = MakeScene();
  for (ActorState& st : s.actors[0].states) st.t += 0.02;  // x = 10 (t - 0.02)
  const std::vector<input::Window> w = MakeWindows(s, {});
  auto car_at = [&](int64_t present) -> const input::WindowTrack* {
    for (const input::Window& x : w) {
      if (x.present_frame != present) continue;
      for (int i : x.target_indices) {
        if (x.tracks[i].id == "car") return &x.tracks[i];
      }
    }
    return nullptr;
  };
  // Frame 0 is before the car's first state: masked, so the first window
  // does not have the car as a target; the next one does.
  EXPECT_EQ(car_at(19), nullptr);
  const input::WindowTrack* car = car_at(29);
  ASSERT_NE(car, nullptr);
  for (int i = 0; i < 50; ++i) {
    ASSERT_TRUE(car->steps[i].valid) << i;
    EXPECT_NEAR(car->steps[i].x, 10 + i - 0.2, 1e-9) << i;
    EXPECT_EQ(car->steps[i].vx, 10.0) << i;
  }
}

TEST(MakeWindowsTest, StatesOnTheGridAreTheStepsBitForBit) {
  Scene s = MakeScene();
  // Timestamps k / 10, not 0.1 * k (they differ in the last bit), and
  // positions no interpolation would reproduce exactly.
  for (size_t k = 0; k < s.actors[0].states.size(); ++k) {
    s.actors[0].states[k].t = static_cast<double>(k) / 10.0;
    s.actors[0].states[k].x = 1.0 / 3.0 + 0.1 * static_cast<double>(k);
    s.actors[0].states[k].heading = k % 2 == 0 ? 3.14159 : -3.14159;
  }
  const input::Window w = MakeWindows(s, {}).front();
  ASSERT_EQ(w.tracks[0].id, "car");
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(w.tracks[0].steps[i].x, s.actors[0].states[i].x) << i;
    EXPECT_EQ(w.tracks[0].steps[i].heading, s.actors[0].states[i].heading) << i;
  }
}

TEST(MakeWindowsTest, PerTrackCapIsDeterministicAndSeeded) {
  WindowOptions o;
  o.max_windows_per_track = 2;
  o.seed = 7;
  auto presents_of = [](const std::vector<input::Window>& ws, const std::string& id) {
    std::vector<int64_t> p;
    for (const input::Window& w : ws)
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
  for (const input::Window& x : w) {
    ASSERT_EQ(x.target_indices.size(), 1u);
    EXPECT_EQ(x.tracks[0].id, "late");
    EXPECT_EQ(x.tracks[0].steps.size(), 40u);
  }
  o.targets = TargetRule::kAllFullyObserved;
  const auto all = MakeWindows(MakeScene(), o);
  EXPECT_EQ(all[0].target_indices.size(), 3u) << "car, holey and walker";
}

}  // namespace
}  // namespace lanercnn::scenes
