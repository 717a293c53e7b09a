// End-to-end test support: a real lanercnn server (in-process, on a free
// loopback port) with random model weights written to a temp file and a
// fresh map store, driven through the real client library.
#ifndef LANERCNN_TESTS_E2E_E2E_SUPPORT_H_
#define LANERCNN_TESTS_E2E_E2E_SUPPORT_H_

#include <cmath>
#include <filesystem>
#include <memory>
#include <string>

#include "gtest/gtest.h"
#include "lanercnn/client/client.h"
#include "scene_file.h"
#include "logging.h"
#include "server.h"
#include "server/server_test_support.h"
#include "test_support.h"

namespace lanercnn::testing {

// A config for a test server in `dir`: loopback, port 0, small pools.
inline server::ServerConfig TestConfig(const std::filesystem::path& dir) {
  server::ServerConfig c;
  c.listen = "127.0.0.1:0";
  c.store = (dir / "maps.db").string();
  c.weights = (dir / "weights.safetensors").string();
  c.workers = 2;
  c.engine_threads = 1;
  c.map_workers = 2;
  c.drain_timeout_seconds = 10;
  c.log_level = "warn";
  return c;
}

struct TestServer {
  std::filesystem::path dir;
  std::unique_ptr<server::Server> server;
  std::unique_ptr<client::Client> client;

  client::ClientOptions ClientOptionsFor(std::string token = "") const {
    client::ClientOptions o;
    o.target = server->address();
    o.timeout_seconds = 120;  // Sanitizer builds are slow; no wall-clock bound is tested.
    o.token = std::move(token);
    o.max_attempts = 1;  // Each call is one attempt: the tests count them.
    return o;
  }
};

// Starts a server with `config` (whose weights file is written first).
inline std::unique_ptr<TestServer> StartTestServer(server::ServerConfig config,
                                                   const std::filesystem::path& dir,
                                                   server::StartOptions options = {}) {
  EXPECT_TRUE(server::SetupLogging("text", config.log_level).ok());
  auto ts = std::make_unique<TestServer>();
  ts->dir = dir;
  if (!std::filesystem::exists(config.weights) && config.model_repository.empty()) {
    WriteWeights(config.weights);
  }
  auto s = server::Server::Start(config, options);
  EXPECT_TRUE(s.ok()) << s.status();
  if (!s.ok()) return nullptr;
  ts->server = *std::move(s);
  ts->client = std::make_unique<client::Client>(ts->ClientOptionsFor(config.auth_token));
  return ts;
}

inline std::string DemoMapPath() { return SourcePath("data/demo_intersection.osm").string(); }
inline std::string DemoScenePath() {
  return SourcePath("client/examples/demo_intersection_scene.json").string();
}

inline v1::PredictRequest DemoRequest() {
  auto r = client::ReadSceneFile(DemoScenePath(), {});
  EXPECT_TRUE(r.ok()) << r.status();
  return r.ok() ? *r : v1::PredictRequest();
}

// The first message of an IngestMap upload.
inline v1::IngestMapHeader UploadHeader(const std::string& map_id, const std::string& file_name) {
  v1::IngestMapHeader h;
  h.set_map_id(map_id);
  h.set_file_name(file_name);
  return h;
}

// Ingests the demo map through the client; returns its version.
inline int64_t IngestDemoMap(client::Client& c, const std::string& map_id = "demo_intersection") {
  auto r = c.IngestMapFile(DemoMapPath(), map_id);
  EXPECT_TRUE(r.ok()) << r.error.ToString();
  return r.value.version();
}

}  // namespace lanercnn::testing

#endif  // LANERCNN_TESTS_E2E_E2E_SUPPORT_H_
