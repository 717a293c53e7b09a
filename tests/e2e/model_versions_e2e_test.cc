// End to end: two model versions served side by side from a model
// repository (model_version_policy latest 2, labels stable = 1 and
// canary = 2). Requests pinned by version or label are answered by that
// version; the default follows "stable", not the highest version; a version
// or label not served is FAILED_PRECONDITION; GetServerStatus lists both
// with their labels and model-card metrics; a reload keeps the policy; a
// map rule sends requests that pin no model on "highway_*" maps to canary.
#include <filesystem>

#include "e2e/e2e_support.h"

namespace lanercnn::testing {
namespace {

namespace fs = std::filesystem;

class ModelVersionsE2E : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto dir = MakeTempDir("model_versions_e2e");
    const fs::path repo = dir / "models";
    for (int v : {1, 2}) {
      fs::create_directories(repo / std::to_string(v));
      WriteWeights((repo / std::to_string(v) / "model.safetensors").string(), 10 + v,
                   v == 2 ? R"({"min_ade": 1.25, "miss_rate": 0.5})" : "");
    }
    server::ServerConfig config = TestConfig(dir);
    config.model_repository = repo.string();
    config.model_version_policy.latest = 2;
    config.model_labels = {{"stable", 1}, {"canary", 2}};
    config.map_models = {{"highway_*", "canary"}};
    server_ = StartTestServer(config, dir).release();
    ASSERT_NE(server_, nullptr);
    IngestDemoMap(*server_->client);
    IngestDemoMap(*server_->client, "highway_demo");
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  client::Client& client() { return *server_->client; }

  // The version and weights hash that answered `request`.
  std::pair<int64_t, std::string> Answer(const v1::PredictRequest& request) {
    auto r = client().Predict(request);
    EXPECT_TRUE(r.ok()) << r.error.ToString();
    return {r.value.model().version(), r.value.model().weights_sha256()};
  }

  static TestServer* server_;
};
TestServer* ModelVersionsE2E::server_ = nullptr;

TEST_F(ModelVersionsE2E, PinnedRequestsAreAnsweredByTheirVersionAndTheDefaultFollowsTheLabel) {
  v1::PredictRequest request = DemoRequest();
  const auto by_default = Answer(request);
  EXPECT_EQ(by_default.first, 1);  // "stable", although 2 is higher.
  request.set_model_version(2);
  const auto v2 = Answer(request);
  EXPECT_EQ(v2.first, 2);
  EXPECT_NE(v2.second, by_default.second);  // Really another engine.
  request.set_model_version(1);
  EXPECT_EQ(Answer(request), by_default);
  request.set_model_version(0);
  request.set_model_label("canary");
  EXPECT_EQ(Answer(request), v2);
  request.set_model_label("stable");
  EXPECT_EQ(Answer(request), by_default);

  // Different weights, different forecasts.
  v1::PredictRequest a = DemoRequest();
  a.set_model_version(1);
  v1::PredictRequest b = DemoRequest();
  b.set_model_version(2);
  auto ra = client().Predict(a);
  auto rb = client().Predict(b);
  ASSERT_TRUE(ra.ok() && rb.ok());
  EXPECT_NE(ra.value.forecasts(0).modes(0).waypoints(29).x(),
            rb.value.forecasts(0).modes(0).waypoints(29).x());

  // Both at once in one batch.
  auto batch = client().PredictBatch({a, b});
  ASSERT_TRUE(batch.ok()) << batch.error.ToString();
  EXPECT_EQ(batch.value.items(0).response().model().version(), 1);
  EXPECT_EQ(batch.value.items(1).response().model().version(), 2);
}

TEST_F(ModelVersionsE2E, AVersionOrLabelNotServedIsFailedPrecondition) {
  v1::PredictRequest request = DemoRequest();
  request.set_model_version(3);
  auto r = client().Predict(request);
  EXPECT_EQ(r.error.code, grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(r.error.reason(), "ERROR_REASON_MODEL_VERSION_UNAVAILABLE");
  EXPECT_NE(r.error.message.find("serves versions 1,2"), std::string::npos) << r.error.message;
  request.set_model_version(0);
  request.set_model_label("beta");
  r = client().Predict(request);
  EXPECT_EQ(r.error.code, grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(r.error.reason(), "ERROR_REASON_MODEL_VERSION_UNAVAILABLE");
  request.set_model_version(2);  // Both set.
  request.set_model_label("canary");
  r = client().Predict(request);
  EXPECT_EQ(r.error.code, grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(ModelVersionsE2E, StatusListsBothVersionsAndReloadKeepsThePolicy) {
  auto s = client().GetServerStatus();
  ASSERT_TRUE(s.ok()) << s.error.ToString();
  ASSERT_EQ(s.value.served_models_size(), 2);
  EXPECT_EQ(s.value.model().version(), 1);
  const v1::ServedModel& one = s.value.served_models(0);
  const v1::ServedModel& two = s.value.served_models(1);
  EXPECT_EQ(one.model().version(), 1);
  EXPECT_TRUE(one.is_default());
  ASSERT_EQ(one.labels_size(), 1);
  EXPECT_EQ(one.labels(0), "stable");
  EXPECT_TRUE(one.model().val_metrics().empty());
  EXPECT_EQ(two.model().version(), 2);
  EXPECT_FALSE(two.is_default());
  ASSERT_EQ(two.labels_size(), 1);
  EXPECT_EQ(two.labels(0), "canary");
  EXPECT_DOUBLE_EQ(two.model().val_metrics().at("min_ade"), 1.25);

  auto reload = client().ReloadModel();
  ASSERT_TRUE(reload.ok()) << reload.error.ToString();
  EXPECT_EQ(reload.value.model().version(), 1);
  s = client().GetServerStatus();
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.value.served_models_size(), 2);
  v1::PredictRequest request = DemoRequest();
  request.set_model_label("canary");
  EXPECT_EQ(Answer(request).first, 2);
}

TEST_F(ModelVersionsE2E, TheMapRuleAnswersOnItsMapsAndAPinOverridesIt) {
  v1::PredictRequest request = DemoRequest();
  request.set_map_id("highway_demo");
  auto r = client().Predict(request);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  EXPECT_EQ(r.value.model().version(), 2);
  EXPECT_EQ(r.value.model_label(), "canary");
  request.set_model_label("stable");
  r = client().Predict(request);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  EXPECT_EQ(r.value.model().version(), 1);
  EXPECT_EQ(r.value.model_label(), "stable");
  r = client().Predict(DemoRequest());  // No rule for demo_intersection.
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  EXPECT_EQ(r.value.model().version(), 1);
  EXPECT_EQ(r.value.model_label(), "");

  auto s = client().GetServerStatus();
  ASSERT_TRUE(s.ok()) << s.error.ToString();
  ASSERT_EQ(s.value.map_models_size(), 1);
  EXPECT_EQ(s.value.map_models(0).maps(), "highway_*");
  EXPECT_EQ(s.value.map_models(0).model_label(), "canary");
}

}  // namespace
}  // namespace lanercnn::testing
