// End to end: Forecaster.PredictBatch on a real server. Every item gets its
// own status in request order (a good item, one with field violations, one
// on an unknown map, one pinned to a model version not served), the batch
// limits refuse the whole call naming the limit, an empty batch is fine, and
// the batch's items are counted and the server keeps serving.
#include <cmath>
#include <map>
#include <set>

#include "e2e/e2e_support.h"

namespace lanercnn::testing {
namespace {

class PredictBatchE2E : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto dir = MakeTempDir("predict_batch_e2e");
    server::ServerConfig config = TestConfig(dir);
    config.limits.max_batch_items = 8;
    config.limits.max_batch_actors = 30;
    server_ = StartTestServer(config, dir).release();
    ASSERT_NE(server_, nullptr);
    IngestDemoMap(*server_->client);
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  client::Client& client() { return *server_->client; }

  static TestServer* server_;
};
TestServer* PredictBatchE2E::server_ = nullptr;

TEST_F(PredictBatchE2E, EveryItemHasItsOwnStatusInRequestOrder) {
  std::vector<v1::PredictRequest> requests;
  v1::PredictRequest good = DemoRequest();
  good.set_request_id("batch/good");
  requests.push_back(good);
  v1::PredictRequest bad = DemoRequest();
  bad.set_request_id("batch/bad");
  bad.mutable_actors(0)->mutable_states(3)->set_x(NAN);
  bad.set_num_modes(9);
  requests.push_back(bad);
  v1::PredictRequest unknown_map = DemoRequest();
  unknown_map.set_request_id("batch/nomap");
  unknown_map.set_map_id("no_such_map");
  requests.push_back(unknown_map);
  v1::PredictRequest unknown_model = DemoRequest();
  unknown_model.set_model_version(42);
  requests.push_back(unknown_model);
  v1::PredictRequest small = DemoRequest();
  small.set_num_modes(1);
  small.add_target_actor_ids("car-east");
  requests.push_back(small);

  auto r = client().PredictBatch(requests);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  ASSERT_EQ(r.value.items_size(), 5);

  const v1::PredictBatchItem& ok = r.value.items(0);
  EXPECT_EQ(ok.request_id(), "batch/good");
  EXPECT_EQ(ok.status().code(), 0);
  ASSERT_TRUE(ok.has_response());
  EXPECT_EQ(ok.response().request_id(), "batch/good");
  EXPECT_EQ(ok.response().forecasts_size(), 5);
  EXPECT_EQ(ok.response().model().version(), 1);
  EXPECT_GT(ok.response().timings().network_us(), 0);

  const v1::PredictBatchItem& invalid = r.value.items(1);
  EXPECT_EQ(invalid.request_id(), "batch/bad");
  EXPECT_EQ(invalid.status().code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
  EXPECT_FALSE(invalid.has_response());
  const client::RpcError e = client::RpcError::FromRpcStatus(invalid.status());
  EXPECT_EQ(e.reason(), "ERROR_REASON_INVALID_FIELD");
  std::set<std::string> fields;
  for (const auto& v : e.field_violations()) fields.insert(v.field());
  EXPECT_TRUE(fields.contains("actors[0].states[3].x")) << e.ToString();
  EXPECT_TRUE(fields.contains("num_modes")) << e.ToString();

  const v1::PredictBatchItem& nomap = r.value.items(2);
  EXPECT_EQ(nomap.request_id(), "batch/nomap");
  EXPECT_EQ(nomap.status().code(), static_cast<int>(grpc::StatusCode::NOT_FOUND));
  EXPECT_EQ(client::RpcError::FromRpcStatus(nomap.status()).reason(),
            "ERROR_REASON_MAP_NOT_FOUND");
  EXPECT_FALSE(nomap.has_response());

  const v1::PredictBatchItem& nomodel = r.value.items(3);
  EXPECT_FALSE(nomodel.request_id().empty());  // Generated.
  EXPECT_EQ(nomodel.status().code(), static_cast<int>(grpc::StatusCode::FAILED_PRECONDITION));
  EXPECT_EQ(client::RpcError::FromRpcStatus(nomodel.status()).reason(),
            "ERROR_REASON_MODEL_VERSION_UNAVAILABLE");

  const v1::PredictBatchItem& last = r.value.items(4);
  EXPECT_EQ(last.status().code(), 0);
  ASSERT_EQ(last.response().forecasts_size(), 1);
  EXPECT_EQ(last.response().forecasts(0).actor_id(), "car-east");
  EXPECT_EQ(last.response().forecasts(0).modes_size(), 1);

  // Same answer as a single Predict of the same scene (deterministic engine).
  auto single = client().Predict(small);
  ASSERT_TRUE(single.ok());
  EXPECT_EQ(single.value.forecasts(0).modes(0).waypoints(29).x(),
            last.response().forecasts(0).modes(0).waypoints(29).x());
}

TEST_F(PredictBatchE2E, LimitsRefuseTheWholeCallNamingTheLimit) {
  // 9 requests > max_batch_items = 8.
  std::vector<v1::PredictRequest> many(9, v1::PredictRequest());
  for (auto& q : many) q.set_map_id("demo_intersection");
  auto r = client().PredictBatch(many);
  EXPECT_EQ(r.error.code, grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(r.error.reason(), "ERROR_REASON_LIMIT_EXCEEDED");
  ASSERT_TRUE(r.error.quota_failure().has_value());
  EXPECT_EQ(r.error.quota_failure()->violations(0).subject(), "max_batch_items");
  ASSERT_EQ(r.error.field_violations().size(), 1u);
  EXPECT_EQ(r.error.field_violations()[0].field(), "requests");

  // 7 demo scenes of 5 actors = 35 actors > max_batch_actors = 30.
  std::vector<v1::PredictRequest> heavy(7, DemoRequest());
  r = client().PredictBatch(heavy);
  EXPECT_EQ(r.error.code, grpc::StatusCode::RESOURCE_EXHAUSTED);
  ASSERT_TRUE(r.error.quota_failure().has_value());
  EXPECT_EQ(r.error.quota_failure()->violations(0).subject(), "max_batch_actors");

  // 6 x 5 = 30: at the limit is fine, and every item is answered.
  std::vector<v1::PredictRequest> fits(6, DemoRequest());
  r = client().PredictBatch(fits);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  ASSERT_EQ(r.value.items_size(), 6);
  for (const auto& item : r.value.items()) EXPECT_EQ(item.status().code(), 0);
}

TEST_F(PredictBatchE2E, AnEmptyBatchIsAnEmptyAnswerAndItemsAreCounted) {
  auto r = client().PredictBatch({});
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  EXPECT_EQ(r.value.items_size(), 0);
  // ctest runs each test in its own process: count an item of this test's own.
  auto one = client().PredictBatch({DemoRequest()});
  ASSERT_TRUE(one.ok()) << one.error.ToString();
  ASSERT_EQ(one.value.items_size(), 1);
  auto status = client().GetServerStatus();
  ASSERT_TRUE(status.ok());
  std::map<std::string, int64_t> calls;
  for (const auto& m : status.value.method_stats()) calls[m.method()] = m.calls();
  EXPECT_GE(calls["PredictBatch"], 1);
  EXPECT_GE(calls["PredictBatchItem"], 1);
  EXPECT_EQ(calls.count("Other"), 0u);
  EXPECT_EQ(status.value.requests_in_flight(), 0);
  EXPECT_EQ(status.value.limits().max_batch_items(), 8);
}

}  // namespace
}  // namespace lanercnn::testing
