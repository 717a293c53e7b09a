// LaneRCNN engine benchmarks on a real map and real tracks (skipped when the
// shared data is absent):
//   BM_Engine/<actors>   one Predict of a scene of 1, 8, 32 or 64 actors on
//                        DR_USA_Intersection_MA (region preloaded), with the
//                        per-stage times, the stacked node count, the FLOPs of
//                        the network and the GFLOP/s it achieved
//   BM_EigenGemm/rows:R/threads:T  a plain Eigen GEMM of LaneConv's fused
//                        shape (R x 15C times 15C x C) on T threads: the
//                        practical ceiling for the GFLOP/s above (the 64-actor
//                        scene has ~8 000 nodes)
// Weights: models/lanercnn_interaction.safetensors when present, else seeded
// random ones (the timings do not depend on the values, apart from decode).
// Run: build/bench/engine_bench [--benchmark_filter=...] [--benchmark_repetitions=3]
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <numeric>

#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/model/engine.h"
#include "lanercnn/model/scene_input.h"
#include "lanercnn/scenes/dataset.h"
#include "lanercnn/scenes/windows.h"

namespace lanercnn::model {
namespace {

std::filesystem::path DataDir() {
  const char* env = std::getenv("LANERCNN_DATA");
  return env && *env ? env : LANERCNN_DEFAULT_DATA;
}

constexpr const char* kMap = "DR_USA_Intersection_MA";

// The map, its region around the scene, and scenes of real tracks: actors
// are taken window after window of one recording (each track keeps its own
// present-aligned steps), so a 64-actor scene is 64 real tracks on the map.
struct Fixture {
  std::string error;
  std::unique_ptr<mapdb::MapStore> store;
  std::vector<scenes::WindowTrack> tracks;
  std::unique_ptr<Engine> engine;
  std::string weights;

  Fixture() {
    const auto osm = DataDir() / "interaction/maps" / (std::string(kMap) + ".osm");
    auto bytes = mapdb::ReadFile(osm.string());
    if (!bytes.ok()) {
      error = "shared data absent: " + osm.string();
      return;
    }
    const auto db = std::filesystem::temp_directory_path() / "lanercnn_engine_bench.db";
    for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(db.string() + s);
    auto store_or = mapdb::MapStore::Open(db.string());
    auto graph = mapdb::ImportMap(*bytes, osm.string(), mapdb::MapFormat::kUnspecified, {});
    if (!store_or.ok() || !graph.ok()) {
      error = "cannot ingest " + osm.string();
      return;
    }
    store = std::move(*store_or);
    mapdb::IngestRequest req;
    req.map_id = kMap;
    req.source_name = osm.filename().string();
    if (!store->Ingest(req, *graph).ok()) {
      error = "ingest failed";
      return;
    }
    auto recordings = scenes::ListRecordings(DataDir(), scenes::Source::kInteraction);
    if (!recordings.ok()) {
      error = "no INTERACTION recordings";
      return;
    }
    for (const scenes::Recording& r : *recordings) {
      if (r.map_id != kMap) continue;
      auto read = scenes::LoadRecording(r);
      if (!read.ok()) continue;
      scenes::WindowOptions options;
      options.stride_steps = 50;
      for (const scenes::Window& w : scenes::MakeWindows(read->scene, options)) {
        for (const scenes::WindowTrack& t : w.tracks) {
          if (t.type == scenes::ActorType::kVehicle) tracks.push_back(t);
          if (tracks.size() >= 64) break;
        }
        if (tracks.size() >= 64) break;
      }
      break;
    }
    if (tracks.size() < 64) {
      error = "fewer than 64 vehicle tracks found";
      return;
    }
    const std::string shipped =
        std::string(LANERCNN_SOURCE_DIR) + "/models/lanercnn_interaction.safetensors";
    if (std::filesystem::exists(shipped)) {
      auto e = Engine::Load(shipped);
      if (e.ok()) {
        engine = std::make_unique<Engine>(*std::move(e));
        weights = "shipped";
      }
    }
    if (!engine) {
      engine = std::make_unique<Engine>(NetworkWeights::Random(ModelConfig{}, 1));
      weights = "random";
    }
  }

  scenes::Window Scene(int actors) const {
    scenes::Window w;
    w.id = "bench";
    w.map_id = kMap;
    w.past_steps = 20;
    w.future_steps = 30;
    w.tracks.assign(tracks.begin(), tracks.begin() + actors);
    w.target_indices.resize(actors);
    std::iota(w.target_indices.begin(), w.target_indices.end(), 0);
    return w;
  }
};

Fixture& GetFixture() {
  static Fixture* f = new Fixture();
  return *f;
}

void BM_Engine(benchmark::State& state) {
  Fixture& f = GetFixture();
  if (!f.error.empty()) {
    state.SkipWithError(f.error.c_str());
    return;
  }
  const int actors = static_cast<int>(state.range(0));
  const scenes::Window window = f.Scene(actors);
  std::vector<int32_t> all(actors);
  std::iota(all.begin(), all.end(), 0);
  auto region = f.store->LoadRegion(kMap, SceneRegion(window, all, f.engine->config()));
  if (!region.ok()) {
    state.SkipWithError(std::string(region.status().message()).c_str());
    return;
  }
  auto input = EncodeScene(*region, window, all, f.engine->config());
  const double flops = input.ok() ? static_cast<double>(NetworkFlops(f.engine->config(), *input)) : 0;
  StageTimings sum;
  int64_t runs = 0;
  int32_t nodes = 0, global = 0, context = 0;
  for (auto _ : state) {
    auto p = f.engine->Predict(window, *region, all);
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
  state.SetLabel(f.weights + " weights");
}
BENCHMARK(BM_Engine)->Arg(1)->Arg(8)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_EigenGemm(benchmark::State& state) {
  const ModelConfig c;
  const Eigen::Index rows = state.range(0);
  const int threads = static_cast<int>(state.range(1));
  const Eigen::Index depth = static_cast<Eigen::Index>(c.num_relations() + 1) * c.channels;
  RowMatrix a = RowMatrix::Random(rows, depth);
  RowMatrix b = RowMatrix::Random(depth, c.channels);
  RowMatrix y(rows, c.channels);
  for (auto _ : state) {
    // Eigen's own threading is off in this build: split the rows by hand,
    // one contiguous block per thread (the best case for a row split).
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int t = 0; t < threads; ++t) {
      const Eigen::Index begin = rows * t / threads, end = rows * (t + 1) / threads;
      y.middleRows(begin, end - begin).noalias() = a.middleRows(begin, end - begin) * b;
    }
    benchmark::DoNotOptimize(y.data());
  }
  const double flops = 2.0 * static_cast<double>(rows) * depth * c.channels;
  state.counters["GFLOPs"] =
      benchmark::Counter(flops / 1e9, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_EigenGemm)
    ->ArgsProduct({{1000, 8000, 40000}, {1, 2}})
    ->ArgNames({"rows", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace lanercnn::model

BENCHMARK_MAIN();
