// RealTrackScenes: scenes of real recorded traffic on a real map, shared by the
// engine and twin benchmarks (bench/engine_bench.cc, bench/twin_bench.cc).
//
// Promises:
//  * Tracks are up to kMaxSceneActors (128) real vehicle tracks of
//    DR_USA_Intersection_MA, taken window after window (a present every 50
//    steps; 20 past + 30 future steps) of its recordings in recording-id
//    order, from as many recordings as it takes. Each track keeps its own
//    present-aligned steps, so Scene(n) is n real tracks on the map, every one
//    a target. Scene(n) is always the same scene and a prefix of Scene(m) for
//    n < m; the first 64 are the tracks of the README's engine table.
//  * store() is a temporary SQLite store holding that map alone, under its id;
//    its files are removed when the process exits.
//  * engine() runs models/lanercnn_interaction.safetensors when that file
//    loads, else NetworkWeights::Random(ModelConfig{}, 1); weights_label()
//    says which ("shipped" or "random").
//  * Missing data never fails the process: without the map or its recordings
//    under $LANERCNN_DATA (default ../shared/data), error() says what is
//    missing and where it looked, and SkipUnlessReady() skips the benchmark
//    with that message (also when a scene asks for more tracks than found).
// Built once per process on the first Get() (ingests the map and reads
// recordings: a few seconds); read-only afterwards, so benchmarks may share it.
#ifndef LANERCNN_BENCH_REAL_TRACK_SCENES_H_
#define LANERCNN_BENCH_REAL_TRACK_SCENES_H_

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <numeric>
#include <string>
#include <system_error>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/model/engine.h"
#include "lanercnn/model/network.h"
#include "lanercnn/model/scene_input.h"
#include "lanercnn/scenes/dataset.h"
#include "lanercnn/scenes/windows.h"

namespace lanercnn::bench {

inline constexpr const char* kSceneMap = "DR_USA_Intersection_MA";
inline constexpr int kMaxSceneActors = 128;

// $LANERCNN_DATA, else the build's default (../shared/data of the sources).
inline std::filesystem::path DataDir() {
  const char* env = std::getenv("LANERCNN_DATA");
  return env && *env ? env : LANERCNN_DEFAULT_DATA;
}

// A SQLite file (with its -wal and -shm) in the temporary folder, named after
// `name` and the process id; removed when created and when destroyed.
class TempStoreFile {
 public:
  explicit TempStoreFile(const std::string& name)
      : path_((std::filesystem::temp_directory_path() /
               ("lanercnn_bench_" + std::to_string(::getpid()) + "_" + name + ".db"))
                  .string()) {
    Remove();
  }
  TempStoreFile(const TempStoreFile&) = delete;
  TempStoreFile& operator=(const TempStoreFile&) = delete;
  ~TempStoreFile() { Remove(); }

  const std::string& path() const { return path_; }

 private:
  void Remove() const {
    std::error_code ignored;
    for (const char* suffix : {"", "-wal", "-shm"}) {
      std::filesystem::remove(path_ + suffix, ignored);
    }
  }
  std::string path_;
};

// 0, 1, ..., n - 1: every track of a scene of n actors.
inline std::vector<int32_t> FirstTracks(int n) {
  std::vector<int32_t> tracks(n);
  std::iota(tracks.begin(), tracks.end(), 0);
  return tracks;
}

class RealTrackScenes {
 public:
  // The process-wide instance, built on first use.
  static const RealTrackScenes& Get() {
    static const RealTrackScenes instance;
    return instance;
  }

  RealTrackScenes(const RealTrackScenes&) = delete;
  RealTrackScenes& operator=(const RealTrackScenes&) = delete;

  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  int num_tracks() const { return static_cast<int>(tracks_.size()); }

  // False (and the benchmark skipped with the reason) when the data is
  // absent or fewer than `actors` tracks were found.
  bool SkipUnlessReady(benchmark::State& state, int actors = 1) const {
    std::string why = error_;
    if (why.empty() && actors > num_tracks()) {
      why = "only " + std::to_string(num_tracks()) + " vehicle tracks of " + kSceneMap +
            " found, " + std::to_string(actors) + " asked for";
    }
    if (why.empty()) return true;
    state.SkipWithError(why.c_str());
    return false;
  }

  // Holds kSceneMap only. MapStore is thread-safe, hence usable from const.
  mapdb::MapStore& store() const { return *store_; }
  const model::Engine& engine() const { return *engine_; }
  const std::string& weights_label() const { return weights_label_; }

  // The first `actors` tracks as one window; every track is a target.
  // Requires 1 <= actors <= num_tracks().
  input::Window Scene(int actors) const {
    input::Window w;
    w.id = "bench";
    w.map_id = kSceneMap;
    w.past_steps = kPastSteps;
    w.future_steps = kFutureSteps;
    w.tracks.assign(tracks_.begin(), tracks_.begin() + actors);
    w.target_indices = FirstTracks(actors);
    return w;
  }

  // The region every LaneRoI of `window` needs (engine().config()).
  absl::StatusOr<mapdb::RegionGraph> LoadRegion(const input::Window& window) const {
    const std::vector<int32_t> all = FirstTracks(static_cast<int>(window.tracks.size()));
    return store_->LoadRegion(kSceneMap, model::SceneRegion(window, all, engine_->config()));
  }

 private:
  static constexpr int kPastSteps = 20;
  static constexpr int kFutureSteps = 30;
  static constexpr int kStrideSteps = 50;

  RealTrackScenes() : store_file_("real_track_scenes") {
    LoadWeights();  // Before the data, so engine() exists even when it is absent.
    if (!IngestMap()) return;
    CollectTracks();
  }

  void LoadWeights() {
    const std::string shipped =
        std::string(LANERCNN_SOURCE_DIR) + "/models/lanercnn_interaction.safetensors";
    if (std::filesystem::exists(shipped)) {
      auto engine = model::Engine::Load(shipped);
      if (engine.ok()) {
        engine_ = std::make_unique<model::Engine>(*std::move(engine));
        weights_label_ = "shipped";
        return;
      }
    }
    engine_ =
        std::make_unique<model::Engine>(model::NetworkWeights::Random(model::ModelConfig{}, 1));
    weights_label_ = "random";
  }

  bool IngestMap() {
    const auto osm = DataDir() / "interaction/maps" / (std::string(kSceneMap) + ".osm");
    auto bytes = mapdb::ReadFile(osm.string());
    if (!bytes.ok()) {
      error_ = "shared data absent: cannot read " + osm.string() + " (set LANERCNN_DATA)";
      return false;
    }
    auto graph = mapdb::ImportMap(*bytes, osm.string(), mapdb::MapFormat::kUnspecified, {});
    if (!graph.ok()) {
      error_ = "cannot import " + osm.string() + ": " + std::string(graph.status().message());
      return false;
    }
    auto store = mapdb::MapStore::Open(store_file_.path());
    if (!store.ok()) {
      error_ = "cannot open " + store_file_.path() + ": " + std::string(store.status().message());
      return false;
    }
    store_ = *std::move(store);
    mapdb::IngestRequest request;
    request.map_id = kSceneMap;
    request.source_name = osm.filename().string();
    if (auto info = store_->Ingest(request, *graph); !info.ok()) {
      error_ = "cannot ingest " + osm.string() + ": " + std::string(info.status().message());
      return false;
    }
    return true;
  }

  void CollectTracks() {
    auto recordings = scenes::ListRecordings(DataDir(), scenes::Source::kInteraction);
    if (!recordings.ok()) {
      error_ = "no INTERACTION recordings under " + DataDir().string() + ": " +
               std::string(recordings.status().message());
      return;
    }
    scenes::WindowOptions options;
    options.past_steps = kPastSteps;
    options.future_steps = kFutureSteps;
    options.stride_steps = kStrideSteps;
    for (const scenes::Recording& r : *recordings) {
      if (r.map_id != kSceneMap) continue;
      auto read = scenes::LoadRecording(r);
      if (!read.ok()) continue;
      for (const input::Window& w : scenes::MakeWindows(read->scene, options)) {
        for (const input::WindowTrack& t : w.tracks) {
          if (t.type != input::ActorType::kVehicle) continue;
          tracks_.push_back(t);
          if (num_tracks() == kMaxSceneActors) return;
        }
      }
    }
    if (tracks_.empty()) {
      error_ = std::string("no vehicle tracks of ") + kSceneMap + " under " +
               (DataDir() / "interaction/recorded_trackfiles").string();
    }
  }

  TempStoreFile store_file_;  // Declared first: outlives the store on it.
  std::unique_ptr<mapdb::MapStore> store_;
  std::unique_ptr<model::Engine> engine_;
  std::string weights_label_;
  std::vector<input::WindowTrack> tracks_;
  std::string error_;
};

}  // namespace lanercnn::bench

#endif  // LANERCNN_BENCH_REAL_TRACK_SCENES_H_
