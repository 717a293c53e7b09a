// LaneRCNN engine benchmarks on a real map and real tracks (skipped when the
// shared data is absent; bench/real_track_scenes.h builds the scenes):
//   BM_Engine/<actors>   one Predict of a scene of 1 to 128 actors on
//                        DR_USA_Intersection_MA (region preloaded), with the
//                        per-stage times, the stacked node count, the FLOPs of
//                        the network and the GFLOP/s it achieved
//   BM_PredictFromStore/one_map, /all_maps  one Predict of the 32-actor scene
//                        that loads its region from the store (the serving
//                        path), on a store holding DR_USA_Intersection_MA alone
//                        and on one holding every shared map (the files
//                        scripts/ingest-shared-maps.sh ingests; the ingest runs
//                        once per process and takes about a minute): region_ms
//                        and the total should not grow with the store
//   BM_EigenGemm/rows:R/threads:T  a plain Eigen GEMM of LaneConv's fused
//                        shape (R x 15C times 15C x C) on T threads: the
//                        practical ceiling for the GFLOP/s above (the 64-actor
//                        scene has ~8 000 nodes)
// Weights: models/lanercnn_interaction.safetensors when present, else seeded
// random ones (the timings do not depend on the values, apart from decode).
// Run: build/bench/engine_bench [--benchmark_filter=...] [--benchmark_repetitions=3]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "bench/gemm_bench.h"
#include "bench/real_track_scenes.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/model/engine.h"
#include "lanercnn/model/scene_input.h"

namespace lanercnn::model {
namespace {

using bench::FirstTracks;
using bench::kSceneMap;
using bench::RealTrackScenes;

void BM_Engine(benchmark::State& state) {
  const int actors = static_cast<int>(state.range(0));
  const RealTrackScenes& real_scenes = RealTrackScenes::Get();
  if (!real_scenes.SkipUnlessReady(state, actors)) return;
  const Engine& engine = real_scenes.engine();
  const input::Window window = real_scenes.Scene(actors);
  const std::vector<int32_t> all = FirstTracks(actors);
  auto region = real_scenes.LoadRegion(window);
  if (!region.ok()) {
    state.SkipWithError(std::string(region.status().message()).c_str());
    return;
  }
  auto input = EncodeScene(*region, window, all, engine.config());
  const double flops = input.ok() ? static_cast<double>(NetworkFlops(engine.config(), *input)) : 0;
  StageTimings sum;
  int64_t runs = 0;
  int32_t nodes = 0, global = 0, context = 0;
  for (auto _ : state) {
    auto p = engine.Predict(window, *region, all);
    if (!p.ok()) {
      state.SkipWithError(std::string(p.status().message()).c_str());
      return;
    }
    sum.laneroi_ms += p->timings.laneroi_ms;
    sum.features_ms += p->timings.features_ms;
    sum.network_ms += p->timings.network_ms;
    sum.decode_ms += p->timings.decode_ms;
    nodes = p->roi_nodes;
    global = p->global_nodes;
    context = p->context_actors;
    ++runs;
  }
  const double n = static_cast<double>(runs);
  state.counters["nodes"] = nodes;
  state.counters["global_nodes"] = global;
  state.counters["with_roi"] = context;
  state.counters["laneroi_ms"] = sum.laneroi_ms / n;
  state.counters["features_ms"] = sum.features_ms / n;
  state.counters["network_ms"] = sum.network_ms / n;
  state.counters["decode_ms"] = sum.decode_ms / n;
  state.counters["net_GFLOP"] = flops / 1e9;
  state.counters["net_GFLOPs"] = sum.network_ms > 0 ? flops / (1e6 * sum.network_ms / n) : 0;
  state.SetLabel(real_scenes.weights_label() + " weights");
}
BENCHMARK(BM_Engine)
    ->RangeMultiplier(2)
    ->Range(1, bench::kMaxSceneActors)  // 1, 2, 4, ..., 128.
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The map files of the shared data that the importers accept: the files
// scripts/ingest-shared-maps.sh ingests, in its order (sorted within each).
std::vector<std::filesystem::path> SharedMapFiles(const std::filesystem::path& data) {
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  // Files of `dir` named prefix*suffix, sorted; nothing when `dir` is absent.
  const auto add = [&files](const fs::path& dir, const std::string& prefix,
                            const std::string& suffix) {
    std::vector<fs::path> found;
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string name = it->path().filename().string();
      if (it->is_regular_file() && name.size() >= prefix.size() + suffix.size() &&
          name.starts_with(prefix) && name.ends_with(suffix)) {
        found.push_back(it->path());
      }
    }
    std::sort(found.begin(), found.end());
    files.insert(files.end(), found.begin(), found.end());
  };
  // Sorted sub-folders of `dir` whose names start with `prefix`.
  const auto folders = [](const fs::path& dir, const std::string& prefix) {
    std::vector<fs::path> found;
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      if (it->is_directory() && it->path().filename().string().starts_with(prefix)) {
        found.push_back(it->path());
      }
    }
    std::sort(found.begin(), found.end());
    return found;
  };
  add(data / "interaction/maps", "", ".osm");
  add(data / "lanelet2_example", "", ".osm");
  for (const char* suffix : {".xml.gz", ".xml"}) {
    for (const fs::path& d : folders(data, "commonroad_")) add(d, "", suffix);
  }
  for (const fs::path& d : folders(data / "argoverse2/forecasting", "")) {
    add(d, "log_map_archive_", ".json");
  }
  for (const fs::path& d : folders(data / "argoverse2/sensor_logs", "")) {
    add(d / "map", "log_map_archive_", ".json");
  }
  add(data / "argoverse1/map_centerlines", "", "_lane_centerlines.csv");
  return files;
}

// One store holding every shared map under its file stem (the ids
// lanercnn-map ingest gives), DR_USA_Intersection_MA among them. Built once
// per process, on the first BM_PredictFromStore/all_maps.
struct SharedMapsStore {
  bench::TempStoreFile file{"shared_maps"};  // Declared first: outlives the store.
  std::unique_ptr<mapdb::MapStore> store;
  int failed_files = 0;
  double ingest_seconds = 0.0;
  std::string error;

  SharedMapsStore() {
    const std::vector<std::filesystem::path> files = SharedMapFiles(bench::DataDir());
    if (files.empty()) {
      error = "shared data absent: no map files under " + bench::DataDir().string();
      return;
    }
    auto opened = mapdb::MapStore::Open(file.path());
    if (!opened.ok()) {
      error = "cannot open " + file.path() + ": " + std::string(opened.status().message());
      return;
    }
    store = *std::move(opened);
    std::fprintf(stderr, "engine_bench: ingesting %zu shared map files into %s ...\n", files.size(),
                 file.path().c_str());
    const auto start = std::chrono::steady_clock::now();
    for (const std::filesystem::path& f : files) {
      if (absl::Status s = IngestFile(f); !s.ok()) {
        ++failed_files;
        std::fprintf(stderr, "engine_bench: skipped %s: %s\n", f.c_str(),
                     std::string(s.message()).c_str());
      }
    }
    ingest_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "engine_bench: ingested %zu files (%d failed) in %.1f s\n", files.size(),
                 failed_files, ingest_seconds);
    if (!store->GetMap(kSceneMap).ok())
      error = std::string(kSceneMap) + " missing from the shared maps";
  }

  // As lanercnn-map ingest does it: format detected, id = the file stem.
  absl::Status IngestFile(const std::filesystem::path& f) {
    auto bytes = mapdb::ReadFile(f.string());
    if (!bytes.ok()) return bytes.status();
    auto graph = mapdb::ImportMap(*bytes, f.string(), mapdb::MapFormat::kUnspecified, {});
    if (!graph.ok()) return graph.status();
    mapdb::IngestRequest request;
    request.map_id = mapdb::FileStem(f.string());
    request.format =
        mapdb::DetectMapFormat(f.string(), *bytes).value_or(mapdb::MapFormat::kUnspecified);
    request.source_name = f.filename().string();
    return store->Ingest(request, *graph).status();
  }
};

SharedMapsStore& GetSharedMapsStore() {
  static SharedMapsStore shared;
  return shared;
}

enum class StoreContents { kSceneMapOnly, kEverySharedMap };

// The 32-actor scene through Predict(window, regions, targets): the region is
// loaded from the store on every call, as the server does on a cache miss.
void BM_PredictFromStore(benchmark::State& state, StoreContents contents) {
  constexpr int kActors = 32;
  const RealTrackScenes& real_scenes = RealTrackScenes::Get();
  if (!real_scenes.SkipUnlessReady(state, kActors)) return;
  mapdb::MapStore* store = &real_scenes.store();
  if (contents == StoreContents::kEverySharedMap) {
    SharedMapsStore& shared = GetSharedMapsStore();
    if (!shared.error.empty()) {
      state.SkipWithError(shared.error.c_str());
      return;
    }
    store = shared.store.get();
    state.counters["failed_files"] = shared.failed_files;
    state.counters["ingest_s"] = shared.ingest_seconds;
  }
  auto maps = store->ListMaps();
  if (!maps.ok()) {
    state.SkipWithError(std::string(maps.status().message()).c_str());
    return;
  }
  int64_t segments = 0;
  for (const mapdb::MapInfo& m : *maps) segments += m.segment_count;

  const Engine& engine = real_scenes.engine();
  const input::Window window = real_scenes.Scene(kActors);
  const std::vector<int32_t> all = FirstTracks(kActors);
  mapdb::StoreRegionSource regions(*store);
  // One untimed call warms SQLite's page cache, as a serving process would be.
  if (auto p = engine.Predict(window, regions, all); !p.ok()) {
    state.SkipWithError(std::string(p.status().message()).c_str());
    return;
  }
  StageTimings sum;
  int64_t runs = 0;
  for (auto _ : state) {
    auto p = engine.Predict(window, regions, all);
    if (!p.ok()) {
      state.SkipWithError(std::string(p.status().message()).c_str());
      return;
    }
    sum.region_ms += p->timings.region_ms;
    sum.laneroi_ms += p->timings.laneroi_ms;
    sum.features_ms += p->timings.features_ms;
    sum.network_ms += p->timings.network_ms;
    sum.decode_ms += p->timings.decode_ms;
    ++runs;
  }
  const double n = static_cast<double>(runs);
  state.counters["maps"] = static_cast<double>(maps->size());
  state.counters["segments"] = static_cast<double>(segments);
  state.counters["region_ms"] = sum.region_ms / n;
  state.counters["laneroi_ms"] = sum.laneroi_ms / n;
  state.counters["features_ms"] = sum.features_ms / n;
  state.counters["network_ms"] = sum.network_ms / n;
  state.counters["decode_ms"] = sum.decode_ms / n;
  state.counters["total_ms"] = sum.total_ms() / n;
  state.SetLabel(real_scenes.weights_label() + " weights");
}
BENCHMARK_CAPTURE(BM_PredictFromStore, one_map, StoreContents::kSceneMapOnly)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_PredictFromStore, all_maps, StoreContents::kEverySharedMap)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

LANERCNN_REGISTER_GEMM_BENCH(1000, 8000, 40000);

}  // namespace
}  // namespace lanercnn::model

BENCHMARK_MAIN();
