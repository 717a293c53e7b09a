// End to end: health transitions (NOT_SERVING while loading, SERVING when
// warm, NOT_SERVING while draining), server status, and model reload
// (good, unknown version, broken weights keeping the old model; SIGHUP's
// path) on a model repository.
#include <atomic>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <thread>

#include "e2e/e2e_support.h"

namespace lanercnn::testing {
namespace {

// A latch the loading thread waits on, so the test sees STARTING.
struct Gate {
  std::mutex m;
  std::condition_variable cv;
  bool open = false;
  void Wait() {
    std::unique_lock<std::mutex> lock(m);
    cv.wait(lock, [this] { return open; });
  }
  void Open() {
    std::lock_guard<std::mutex> lock(m);
    open = true;
    cv.notify_all();
  }
};

TEST(AdminE2E, HealthGoesNotServingThenServingThenNotServingOnDrain) {
  const auto dir = MakeTempDir("health_e2e");
  auto gate = std::make_shared<Gate>();
  server::StartOptions options;
  options.load_in_background = true;
  options.before_load = [gate] { gate->Wait(); };
  auto ts = StartTestServer(TestConfig(dir), dir, options);
  ASSERT_NE(ts, nullptr);
  client::Client& c = *ts->client;

  auto h = c.CheckHealth();
  ASSERT_TRUE(h.ok()) << h.error.ToString();
  EXPECT_EQ(h.value, client::Health::kNotServing);
  EXPECT_EQ(c.CheckHealth("lanercnn.v1.Forecaster").value, client::Health::kNotServing);
  auto starting = c.GetServerStatus();
  ASSERT_TRUE(starting.ok());
  EXPECT_EQ(starting.value.state(), v1::SERVING_STATE_STARTING);
  EXPECT_FALSE(starting.value.has_model());
  auto early = c.Predict(DemoRequest());
  EXPECT_EQ(early.error.code, grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(early.error.reason(), "ERROR_REASON_WARMING_UP");
  EXPECT_TRUE(early.error.retry_delay_seconds().has_value());
  EXPECT_EQ(c.ListMaps().error.code, grpc::StatusCode::UNAVAILABLE);

  gate->Open();
  ASSERT_TRUE(ts->server->WaitLoaded().ok());
  EXPECT_EQ(c.CheckHealth().value, client::Health::kServing);
  EXPECT_EQ(c.CheckHealth("lanercnn.v1.Forecaster").value, client::Health::kServing);
  auto serving = c.GetServerStatus(true);
  ASSERT_TRUE(serving.ok());
  EXPECT_EQ(serving.value.state(), v1::SERVING_STATE_SERVING);
  EXPECT_EQ(serving.value.model().version(), 1);
  EXPECT_EQ(serving.value.limits().max_actors_per_request(), 512);
  EXPECT_EQ(serving.value.limits().max_distance_from_map(), 1000.0);
  EXPECT_EQ(serving.value.forecast_policy().forecast_actor_types_size(), 3);
  EXPECT_FALSE(serving.value.auth_required_for_writes());
  IngestDemoMap(c);
  EXPECT_TRUE(c.Predict(DemoRequest()).ok());
  // The stats count the early refusal and the forecast.
  auto counted = c.GetServerStatus();
  ASSERT_TRUE(counted.ok());
  const v1::MethodStats* predict = nullptr;
  for (const auto& m : counted.value.method_stats()) {
    if (m.method() == "Predict") predict = &m;
  }
  ASSERT_NE(predict, nullptr);
  EXPECT_EQ(predict->calls(), 2);
  ASSERT_EQ(predict->by_code_size(), 2);
  EXPECT_EQ(predict->by_code(0).code(), "OK");
  EXPECT_EQ(predict->by_code(1).code(), "UNAVAILABLE");
  EXPECT_EQ(predict->latency_bucket_counts_size(), predict->latency_bucket_upper_bounds_size() + 1);
  EXPECT_GT(predict->latency_p50_seconds(), 0.0);
  EXPECT_EQ(counted.value.queue_depth(), 0);

  // Drain from another thread; health flips before the listener stops.
  std::thread drain([&] { ts->server->Drain(); });
  drain.join();
  EXPECT_EQ(ts->server->core().state(), v1::SERVING_STATE_DRAINING);
  auto after = c.Predict(DemoRequest());
  EXPECT_NE(after.error.code, grpc::StatusCode::OK);
}

TEST(AdminE2E, ReloadSwapsModelsAndKeepsTheOldOneOnFailure) {
  const auto dir = MakeTempDir("reload_e2e");
  std::filesystem::create_directories(dir / "models" / "1");
  WriteWeights((dir / "models" / "1" / "lanercnn.safetensors").string(), 7);
  server::ServerConfig config = TestConfig(dir);
  config.model_repository = (dir / "models").string();
  auto ts = StartTestServer(config, dir);
  ASSERT_NE(ts, nullptr);
  client::Client& c = *ts->client;
  IngestDemoMap(c);
  auto v1_forecast = c.Predict(DemoRequest());
  ASSERT_TRUE(v1_forecast.ok());
  EXPECT_EQ(v1_forecast.value.model().version(), 1);

  // Version 2 appears; reloading the highest picks it up.
  std::filesystem::create_directories(dir / "models" / "2");
  WriteWeights((dir / "models" / "2" / "lanercnn.safetensors").string(), 8);
  auto reload = c.ReloadModel();
  ASSERT_TRUE(reload.ok()) << reload.error.ToString();
  EXPECT_EQ(reload.value.previous_model().version(), 1);
  EXPECT_EQ(reload.value.model().version(), 2);
  EXPECT_NE(reload.value.model().weights_sha256(), reload.value.previous_model().weights_sha256());
  auto v2_forecast = c.Predict(DemoRequest());
  ASSERT_TRUE(v2_forecast.ok());
  EXPECT_EQ(v2_forecast.value.model().version(), 2);

  // Unknown version: NOT_FOUND; version 0: INVALID_ARGUMENT.
  auto missing = c.ReloadModel(9);
  EXPECT_EQ(missing.error.code, grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(missing.error.reason(), "ERROR_REASON_MODEL_VERSION_NOT_FOUND");
  EXPECT_EQ(c.ReloadModel(0).error.code, grpc::StatusCode::INVALID_ARGUMENT);

  // Broken weights in version 3: FAILED_PRECONDITION, version 2 keeps serving.
  std::filesystem::create_directories(dir / "models" / "3");
  {
    std::ofstream bad((dir / "models" / "3" / "lanercnn.safetensors").string(), std::ios::binary);
    bad << "this is not a safetensors file";
  }
  auto broken = c.ReloadModel(3);
  EXPECT_EQ(broken.error.code, grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(broken.error.reason(), "ERROR_REASON_MODEL_LOAD_FAILED");
  auto still = c.Predict(DemoRequest());
  ASSERT_TRUE(still.ok());
  EXPECT_EQ(still.value.model().version(), 2);
  auto status = c.GetServerStatus();
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status.value.model().version(), 2);
  EXPECT_NE(status.value.last_reload_result().find("FAILED_PRECONDITION"), std::string::npos);

  // The SIGHUP path reloads the highest version, which is still broken.
  auto hup = ts->server->Reload();
  EXPECT_EQ(hup.error.code, absl::StatusCode::kFailedPrecondition);
  std::filesystem::remove_all(dir / "models" / "3");
  auto hup2 = ts->server->Reload();
  EXPECT_TRUE(hup2.error.ok()) << hup2.error.message;
  EXPECT_EQ(hup2.response.model().version(), 2);
}

TEST(AdminE2E, ServerRefusesToStartWithoutWeights) {
  const auto dir = MakeTempDir("noweights_e2e");
  server::ServerConfig config = TestConfig(dir);
  config.weights = (dir / "missing.safetensors").string();
  auto s = server::Server::Start(config);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(std::string(s.status().message()).find("missing.safetensors"), std::string::npos);
  EXPECT_NE(std::string(s.status().message()).find("--weights"), std::string::npos);
}

}  // namespace
}  // namespace lanercnn::testing
