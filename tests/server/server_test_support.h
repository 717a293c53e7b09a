// Shared by the server unit and end-to-end tests: random weights on disk and a store holding
// the demo map.
#ifndef LANERCNN_TESTS_SERVER_SERVER_TEST_SUPPORT_H_
#define LANERCNN_TESTS_SERVER_SERVER_TEST_SUPPORT_H_

#include <filesystem>
#include <memory>
#include <string>

#include "absl/strings/str_format.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/model/network.h"
#include "lanercnn/model/safetensors.h"
#include "lanercnn/v1/forecaster.pb.h"
#include "test_support.h"

namespace lanercnn::testing {

// Random weights; `val_metrics_json`, when set, is stored as the trainer's
// "val_metrics" metadata (the model card).
inline void WriteWeights(const std::string& path, uint32_t seed = 7,
                         const std::string& val_metrics_json = "",
                         const model::ModelConfig& config = {}) {
  model::NetworkWeights w = model::NetworkWeights::Random(config, seed);
  model::SafetensorsWriter writer;
  ASSERT_TRUE(w.AddTo(writer).ok());
  if (!val_metrics_json.empty()) writer.SetMetadata("val_metrics", val_metrics_json);
  ASSERT_TRUE(writer.Write(path).ok());
}

// A model repository with versions 1..n (seed = version, val_metrics
// {"min_ade": v.5}) in a fresh temporary directory.
inline std::filesystem::path MakeRepository(const std::string& name, int n) {
  const auto dir = MakeTempDir(name);
  for (int v = 1; v <= n; ++v) {
    std::filesystem::create_directories(dir / std::to_string(v));
    WriteWeights((dir / std::to_string(v) / "model.safetensors").string(), v,
                 absl::StrFormat(R"({"min_ade": %d.5})", v));
  }
  return dir;
}

// Ingests data/demo_intersection.osm as `map_id`; returns the version.
inline int64_t IngestDemo(mapdb::MapStore& store, const std::string& map_id = "demo") {
  auto bytes = mapdb::ReadFile(SourcePath("data/demo_intersection.osm").string());
  EXPECT_TRUE(bytes.ok());
  auto graph =
      mapdb::ImportMap(*bytes, "demo_intersection.osm", mapdb::MapFormat::kUnspecified, {});
  EXPECT_TRUE(graph.ok()) << graph.status();
  mapdb::IngestRequest req;
  req.map_id = map_id;
  req.format = mapdb::MapFormat::kLanelet2Osm;
  req.source_name = "demo_intersection.osm";
  auto info = store.Ingest(req, *graph);
  EXPECT_TRUE(info.ok()) << info.status();
  return info.ok() ? info->version : 0;
}

// One eastbound car on the demo map's west approach (y = -1.45), 20 states
// at 10 Hz ending at t = 1.9 s, 8 m/s.
inline v1::PredictRequest EastboundCar(const std::string& map_id = "demo") {
  v1::PredictRequest r;
  r.set_map_id(map_id);
  v1::Actor* a = r.add_actors();
  a->set_id("car");
  a->set_type(v1::ACTOR_TYPE_VEHICLE);
  for (int i = 0; i < 20; ++i) {
    v1::ActorState* s = a->add_states();
    s->set_timestamp_us(100000 * i);
    s->set_x(-40.0 + 8.0 * 0.1 * (i - 19));
    s->set_y(-1.45);
    s->set_heading(0.0);
  }
  return r;
}

}  // namespace lanercnn::testing

#endif  // LANERCNN_TESTS_SERVER_SERVER_TEST_SUPPORT_H_
