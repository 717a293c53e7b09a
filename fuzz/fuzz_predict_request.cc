// libFuzzer target: a PredictRequest as the server receives it (protobuf
// binary, or its proto3 JSON form when the input starts with '{' so that
// `lanercnn-client predict --print-request` output seeds the corpus), through
// the server's validation and scene building and, when it passes, the engine
// itself on the demo map with seeded random weights. Whatever validation
// accepts must be forecast or skipped without a crash, a sanitizer report or
// a non-finite waypoint.
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "google/protobuf/util/json_util.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/model/engine.h"
#include "lanercnn/model/network.h"
#include "lanercnn/model/scene_input.h"
#include "scene_request.h"
#include "validation.h"

namespace {

using namespace lanercnn;

struct Fixture {
  std::unique_ptr<model::Engine> engine;
  std::unique_ptr<mapdb::RegionGraph> region;
  mapdb::Box2 bounds;
  server::ServerLimits limits;
  server::ForecastPolicy policy;
};

[[noreturn]] void Die(const std::string& what) {
  std::fprintf(stderr, "fuzz_predict_request: %s\n", what.c_str());
  std::abort();
}

// The demo map (LANERCNN_SOURCE_DIR/data/demo_intersection.osm) in a
// temporary store, loaded whole as one region.
Fixture& GetFixture() {
  static Fixture* fixture = [] {
    auto* f = new Fixture;
    const std::string osm = std::string(LANERCNN_SOURCE_DIR) + "/data/demo_intersection.osm";
    auto bytes = mapdb::ReadFile(osm);
    if (!bytes.ok()) Die(std::string(bytes.status().message()));
    auto graph =
        mapdb::ImportMap(*bytes, "demo_intersection.osm", mapdb::MapFormat::kUnspecified, {});
    if (!graph.ok()) Die(std::string(graph.status().message()));
    const auto db = std::filesystem::temp_directory_path() /
                    ("fuzz_predict_request_" + std::to_string(::getpid()) + ".db");
    std::filesystem::remove(db);
    auto store = mapdb::MapStore::Open(db.string());
    if (!store.ok()) Die(std::string(store.status().message()));
    mapdb::IngestRequest request;
    request.map_id = "demo";
    request.format = mapdb::MapFormat::kLanelet2Osm;
    request.source_name = "demo_intersection.osm";
    auto info = (*store)->Ingest(request, *graph);
    if (!info.ok()) Die(std::string(info.status().message()));
    f->bounds = info->bbox;
    auto region = (*store)->LoadRegion("demo", mapdb::Box2::Around({0, 0}, 500));
    if (!region.ok()) Die(std::string(region.status().message()));
    f->region = std::make_unique<mapdb::RegionGraph>(*std::move(region));
    store->reset();
    std::filesystem::remove(db);
    f->engine = std::make_unique<model::Engine>(
        model::NetworkWeights::Random(model::ModelConfig{}, /*seed=*/7));
    f->limits.max_actors_per_request = 32;  // Keeps each run fast; the rule is the same.
    return f;
  }();
  return *fixture;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Fixture& f = GetFixture();
  v1::PredictRequest request;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  if (!bytes.empty() && bytes[0] == '{') {
    if (!google::protobuf::util::JsonStringToMessage(bytes, &request).ok()) return 0;
  } else if (!request.ParseFromString(bytes)) {
    return 0;
  }
  const model::ModelConfig& mc = f.engine->config();
  if (!server::ValidatePredictRequest(request, f.limits, mc.num_modes).ok()) return 0;
  if (!server::CheckMapDistance(request, f.bounds, f.limits.max_distance_from_map).ok()) return 0;
  server::GridSpec grid;
  grid.past_steps = mc.past_steps;
  grid.future_steps = mc.future_steps;
  grid.dt = mc.dt;
  grid.history_seconds = mc.past_steps * mc.dt;
  const server::SceneRequest scene = server::BuildSceneRequest(request, f.policy, grid);
  if (scene.targets.empty()) return 0;
  model::PredictOptions options;
  options.num_modes = request.num_modes() > 0 ? std::min(request.num_modes(), mc.num_modes) : 0;
  auto prediction = f.engine->Predict(scene.window, *f.region, scene.targets, options);
  if (!prediction.ok())
    Die("engine error on a valid request: " + std::string(prediction.status().message()));
  for (const model::ActorForecast& actor : prediction->actors) {
    for (const model::ModeForecast& mode : actor.modes) {
      for (const auto& p : mode.positions) {
        if (!std::isfinite(p.x()) || !std::isfinite(p.y())) Die("non-finite waypoint");
      }
    }
  }
  return 0;
}
