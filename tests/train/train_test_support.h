// Scenes for the trainer tests: the model tests' hand-made 5-actor scene, and
// a real INTERACTION window when the shared data is present.
#ifndef LANERCNN_TESTS_TRAIN_TRAIN_TEST_SUPPORT_H_
#define LANERCNN_TESTS_TRAIN_TRAIN_TEST_SUPPORT_H_

#include <memory>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_ingest.h"
#include "lanercnn/model/scene_input.h"
#include "lanercnn/scenes/dataset.h"
#include "lanercnn/scenes/windows.h"
#include "lanercnn/train/sample.h"
#include "model/model_test_scene.h"
#include "test_support.h"

namespace lanercnn::testing {

struct TestScene {
  std::unique_ptr<mapdb::MapStore> store;
  input::Window window;
  std::optional<mapdb::RegionGraph> region;
};

inline std::vector<int32_t> AllTracks(const input::Window& w) {
  std::vector<int32_t> t(w.tracks.size());
  std::iota(t.begin(), t.end(), 0);
  return t;
}

// The fixture scene of tests/model (5 actors on the small map), with its
// region loaded for every track.
inline TestScene FixtureScene(const std::string& name, const model::ModelConfig& config = {}) {
  TestScene s;
  s.store = StoreWithMovedMap({}, name);
  s.window = MovedScene({});
  auto region = s.store->LoadRegion("m", model::SceneRegion(s.window, AllTracks(s.window), config));
  EXPECT_TRUE(region.ok()) << region.status();
  s.region.emplace(*std::move(region));
  return s;
}

// `w` with every track's future filled by continuing its last past
// displacement (constant velocity), so every track is fully observed; the
// fixture scene has no future of its own.
inline input::Window WithConstantVelocityFuture(input::Window w) {
  for (input::WindowTrack& t : w.tracks) {
    const int p = w.past_steps - 1;
    double vx = 0, vy = 0;
    if (p > 0 && t.steps[p - 1].valid && t.steps[p].valid) {
      vx = t.steps[p].x - t.steps[p - 1].x;
      vy = t.steps[p].y - t.steps[p - 1].y;
    }
    for (int k = 1; k <= w.future_steps; ++k) {
      input::GridState& g = t.steps[p + k];
      g = t.steps[p];
      g.x += k * vx;
      g.y += k * vy;
    }
  }
  return w;
}

// A training sample of FixtureScene(name) with constant-velocity futures
// (every track supervised).
inline train::TrainingSample FixtureSample(const std::string& name,
                                           const model::ModelConfig& config = {}) {
  auto scene = FixtureScene(name, config);
  const input::Window w = WithConstantVelocityFuture(scene.window);
  auto s = train::BuildSample(*scene.region, w, config, {});
  EXPECT_TRUE(s.ok()) << s.status();
  return s.ok() ? *std::move(s) : train::TrainingSample{};
}

// A busy window of the first INTERACTION recording under DataDir() (the
// window with the most tracks), its map ingested into a
// temporary store. nullopt (with the reason in `why`) when the data is absent.
inline std::optional<TestScene> InteractionScene(const std::string& name, std::string* why,
                                                 const model::ModelConfig& config = {}) {
  auto recordings = scenes::ListRecordings(DataDir(), scenes::Source::kInteraction);
  if (!recordings.ok() || recordings->empty()) {
    *why = "no INTERACTION recordings under " + DataDir().string();
    return std::nullopt;
  }
  const scenes::Recording& r = recordings->front();
  auto read = scenes::LoadRecording(r);
  EXPECT_TRUE(read.ok()) << read.status();
  if (!read.ok()) return std::nullopt;
  std::vector<input::Window> windows = scenes::MakeWindows(read->scene, {});
  if (windows.empty()) {
    *why = "no windows in " + r.recording_id;
    return std::nullopt;
  }
  size_t best = 0;
  for (size_t i = 0; i < windows.size(); ++i) {
    if (windows[i].tracks.size() > windows[best].tracks.size()) best = i;
  }
  TestScene s;
  auto store = mapdb::MapStore::Open((MakeTempDir(name) / "maps.db").string());
  EXPECT_TRUE(store.ok()) << store.status();
  s.store = std::move(*store);
  EXPECT_TRUE(mapdb::EnsureMapFile(*s.store, r.map_id, r.map_path).ok());
  s.window = windows[best];
  auto region = s.store->LoadRegion(s.window.map_id,
                                    model::SceneRegion(s.window, AllTracks(s.window), config));
  EXPECT_TRUE(region.ok()) << region.status();
  if (!region.ok()) return std::nullopt;
  s.region.emplace(*std::move(region));
  return s;
}

}  // namespace lanercnn::testing

#endif  // LANERCNN_TESTS_TRAIN_TRAIN_TEST_SUPPORT_H_
