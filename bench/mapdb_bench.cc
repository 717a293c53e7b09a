// Map store benchmarks on the real shared maps (skipped when absent):
//   BM_IngestLargestMap     parse + segment + write the largest shared map
//   BM_LoadRegion/<size>    R*Tree region load into a RegionGraph on an INTERACTION map
//   BM_NearestSegment       heading-filtered nearest-node query on a loaded region
//   BM_QuerySegments        plain SQLite R*Tree box query with exact refinement
// Run: build/bench/mapdb_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <random>

#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"

namespace lanercnn::mapdb {
namespace {

std::filesystem::path DataDir() {
  const char* env = std::getenv("LANERCNN_DATA");
  return env && *env ? env : LANERCNN_DEFAULT_DATA;
}

std::filesystem::path TempDb(const std::string& name) {
  const auto p = std::filesystem::temp_directory_path() / ("lanercnn_bench_" + name + ".db");
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(p.string() + suffix);
  return p;
}

void BM_IngestLargestMap(benchmark::State& state) {
  const auto file = DataDir() / "argoverse1/map_centerlines/MIA_lane_centerlines.csv";
  auto bytes = ReadFile(file.string());
  if (!bytes.ok()) {
    state.SkipWithError("shared data absent: argoverse1/map_centerlines/MIA_lane_centerlines.csv");
    return;
  }
  int64_t segments = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const auto db = TempDb("ingest");
    auto store = MapStore::Open(db.string());
    state.ResumeTiming();
    auto graph = ImportMap(*bytes, file.string(), MapFormat::kUnspecified, {});
    if (!graph.ok()) { state.SkipWithError(std::string(graph.status().message()).c_str()); return; }
    IngestRequest req;
    req.map_id = "MIA";
    req.source_name = file.filename().string();
    auto info = (*store)->Ingest(req, *graph);
    if (!info.ok()) { state.SkipWithError(std::string(info.status().message()).c_str()); return; }
    segments = info->segment_count;
  }
  state.counters["segments"] = static_cast<double>(segments);
  state.counters["segments/s"] =
      benchmark::Counter(static_cast<double>(segments), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_IngestLargestMap)->Unit(benchmark::kMillisecond)->Iterations(2);

// One INTERACTION map in a store, opened once for the region benchmarks.
struct InteractionFixture {
  std::unique_ptr<MapStore> store;
  MapInfo info;
  bool ok = false;
  InteractionFixture() {
    const auto file = DataDir() / "interaction/maps/DR_USA_Intersection_MA.osm";
    auto bytes = ReadFile(file.string());
    if (!bytes.ok()) return;
    auto graph = ImportMap(*bytes, file.string(), MapFormat::kUnspecified, {});
    if (!graph.ok()) return;
    auto s = MapStore::Open(TempDb("region").string());
    if (!s.ok()) return;
    store = std::move(*s);
    IngestRequest req;
    req.map_id = "DR_USA_Intersection_MA";
    req.source_name = "DR_USA_Intersection_MA.osm";
    auto i = store->Ingest(req, *graph);
    if (!i.ok()) return;
    info = *i;
    ok = true;
  }
};

InteractionFixture& Interaction() {
  static InteractionFixture* f = new InteractionFixture();
  return *f;
}

Point2 RandomPointIn(const Box2& b, std::mt19937& rng) {
  std::uniform_real_distribution<double> ux(b.min_x, b.max_x), uy(b.min_y, b.max_y);
  return {ux(rng), uy(rng)};
}

void BM_LoadRegion(benchmark::State& state) {
  auto& f = Interaction();
  if (!f.ok) { state.SkipWithError("shared data absent: interaction/maps/DR_USA_Intersection_MA.osm"); return; }
  const double half = static_cast<double>(state.range(0)) / 2;
  std::mt19937 rng(7);
  int64_t nodes = 0;
  for (auto _ : state) {
    const Point2 c = RandomPointIn(f.info.bbox, rng);
    auto region = f.store->LoadRegion(f.info.map_id, Box2::Around(c, half));
    if (!region.ok()) { state.SkipWithError(std::string(region.status().message()).c_str()); return; }
    nodes += static_cast<int64_t>(region->segments().size());
    benchmark::DoNotOptimize(region);
  }
  state.counters["nodes/region"] =
      benchmark::Counter(static_cast<double>(nodes), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_LoadRegion)->Arg(50)->Arg(100)->Arg(200)->Unit(benchmark::kMicrosecond);

void BM_QuerySegments(benchmark::State& state) {
  auto& f = Interaction();
  if (!f.ok) { state.SkipWithError("shared data absent"); return; }
  std::mt19937 rng(11);
  for (auto _ : state) {
    auto segs = f.store->QuerySegments(f.info.map_id, Box2::Around(RandomPointIn(f.info.bbox, rng), 50));
    benchmark::DoNotOptimize(segs);
  }
}
BENCHMARK(BM_QuerySegments)->Unit(benchmark::kMicrosecond);

void BM_NearestSegment(benchmark::State& state) {
  auto& f = Interaction();
  if (!f.ok) { state.SkipWithError("shared data absent"); return; }
  auto region = f.store->LoadRegion(f.info.map_id, f.info.bbox);
  if (!region.ok()) { state.SkipWithError("region load failed"); return; }
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> heading(-3.14159, 3.14159);
  for (auto _ : state) {
    auto hits = region->Nearest(RandomPointIn(f.info.bbox, rng), 1, heading(rng), 0.785);
    benchmark::DoNotOptimize(hits);
  }
  state.counters["nodes"] = static_cast<double>(region->segments().size());
}
BENCHMARK(BM_NearestSegment)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace lanercnn::mapdb

BENCHMARK_MAIN();
