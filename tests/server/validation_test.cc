// ValidatePredictRequest / CheckMapDistance: each rule of forecaster.proto
// gives its field path and an actor-naming description; limits come first
// as RESOURCE_EXHAUSTED with a QuotaFailure.
#include "validation.h"

#include <cmath>

#include "google/rpc/error_details.pb.h"
#include "gtest/gtest.h"

namespace lanercnn::server {
namespace {

v1::PredictRequest Good() {
  v1::PredictRequest r;
  r.set_map_id("m");
  for (int a = 0; a < 2; ++a) {
    v1::Actor* actor = r.add_actors();
    actor->set_id(a == 0 ? "veh-1" : "veh-2");
    actor->set_type(v1::ACTOR_TYPE_VEHICLE);
    for (int k = 0; k < 5; ++k) {
      v1::ActorState* s = actor->add_states();
      s->set_timestamp_us(100000 * k);
      s->set_x(1.0 * k);
      s->set_y(3.5 * a);
    }
  }
  return r;
}

bool HasViolation(const RpcError& e, const std::string& field, const std::string& text = "") {
  for (const FieldViolation& v : e.violations) {
    if (v.field == field && v.description.find(text) != std::string::npos) return true;
  }
  return false;
}

TEST(Validation, AGoodRequestPasses) {
  EXPECT_TRUE(ValidatePredictRequest(Good(), ServerLimits{}, 6).ok());
  v1::PredictRequest empty;
  empty.set_map_id("m");
  EXPECT_TRUE(ValidatePredictRequest(empty, ServerLimits{}, 6).ok());
}

TEST(Validation, NonFiniteValuesNameTheFieldAndTheActor) {
  v1::PredictRequest r = Good();
  r.mutable_actors(1)->mutable_states(2)->set_x(NAN);
  r.mutable_actors(0)->mutable_states(4)->set_y(-INFINITY);
  r.mutable_actors(0)->mutable_states(1)->set_heading(INFINITY);
  r.mutable_actors(0)->set_length(NAN);
  const RpcError e = ValidatePredictRequest(r, ServerLimits{}, 6);
  EXPECT_EQ(e.code, absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_INVALID_FIELD);
  EXPECT_TRUE(HasViolation(e, "actors[1].states[2].x", "actor 'veh-2': x is NaN"));
  EXPECT_TRUE(HasViolation(e, "actors[0].states[4].y", "-inf"));
  EXPECT_TRUE(HasViolation(e, "actors[0].states[1].heading", "+inf"));
  EXPECT_TRUE(HasViolation(e, "actors[0].length"));
  EXPECT_EQ(e.violations.size(), 4u);
}

TEST(Validation, IdsTypesAndVelocities) {
  v1::PredictRequest r = Good();
  r.mutable_actors(1)->set_id("veh-1");
  r.mutable_actors(0)->set_type(v1::ACTOR_TYPE_UNSPECIFIED);
  r.mutable_actors(0)->mutable_states(0)->set_vx(1.0);
  const RpcError e = ValidatePredictRequest(r, ServerLimits{}, 6);
  EXPECT_TRUE(HasViolation(e, "actors[1].id", "duplicate actor id (also actors[0])"));
  EXPECT_TRUE(HasViolation(e, "actors[0].type"));
  EXPECT_TRUE(HasViolation(e, "actors[0].states[0].vy", "together"));
  EXPECT_EQ(e.metadata.at("actor_id"), "veh-1");

  v1::PredictRequest bad_ids = Good();
  bad_ids.mutable_actors(0)->set_id("");
  bad_ids.mutable_actors(1)->set_id(std::string(65, 'x'));
  const RpcError ids = ValidatePredictRequest(bad_ids, ServerLimits{}, 6);
  EXPECT_TRUE(HasViolation(ids, "actors[0].id", "actor #0"));
  EXPECT_TRUE(HasViolation(ids, "actors[1].id"));
  v1::PredictRequest bad_utf8 = Good();
  bad_utf8.mutable_actors(0)->set_id("\xff\xfe");
  EXPECT_TRUE(HasViolation(ValidatePredictRequest(bad_utf8, ServerLimits{}, 6), "actors[0].id"));
}

TEST(Validation, TimestampsMustStrictlyIncreaseAndNotPassTheReference) {
  v1::PredictRequest r = Good();
  r.mutable_actors(0)->mutable_states(2)->set_timestamp_us(100000);  // Repeats states[1].
  r.mutable_actors(1)->mutable_states(3)->set_timestamp_us(50000);   // Before states[2].
  RpcError e = ValidatePredictRequest(r, ServerLimits{}, 6);
  EXPECT_TRUE(HasViolation(e, "actors[0].states[2].timestamp_us", "repeats"));
  EXPECT_TRUE(HasViolation(e, "actors[1].states[3].timestamp_us", "before the previous"));

  v1::PredictRequest future = Good();
  future.set_reference_time_us(300000);
  e = ValidatePredictRequest(future, ServerLimits{}, 6);
  EXPECT_TRUE(HasViolation(e, "actors[0].states[4].timestamp_us", "after reference_time_us"));
  EXPECT_TRUE(HasViolation(e, "actors[1].states[4].timestamp_us"));
}

TEST(Validation, EmptyHistoriesModesTargetsAndRequestFields) {
  v1::PredictRequest r = Good();
  r.mutable_actors(1)->clear_states();
  r.set_num_modes(7);
  r.add_target_actor_ids("ghost");
  r.add_target_actor_ids("veh-1");
  r.add_target_actor_ids("veh-1");
  r.set_request_id("tab\there");
  r.set_map_version(0);
  r.set_timeout_ms(0);
  r.set_map_id(".hidden");
  const RpcError e = ValidatePredictRequest(r, ServerLimits{}, 6);
  EXPECT_TRUE(HasViolation(e, "actors[1].states", "actor 'veh-2': has no states"));
  EXPECT_TRUE(HasViolation(e, "num_modes", "got 7"));
  EXPECT_TRUE(HasViolation(e, "target_actor_ids[0]", "'ghost'"));
  EXPECT_TRUE(HasViolation(e, "target_actor_ids[2]", "listed twice"));
  EXPECT_TRUE(HasViolation(e, "request_id"));
  EXPECT_TRUE(HasViolation(e, "map_version"));
  EXPECT_TRUE(HasViolation(e, "timeout_ms"));
  EXPECT_TRUE(HasViolation(e, "map_id"));
  v1::PredictRequest k = Good();
  k.set_num_modes(-2);
  EXPECT_TRUE(HasViolation(ValidatePredictRequest(k, ServerLimits{}, 6), "num_modes"));
  k.set_num_modes(3);
  EXPECT_TRUE(HasViolation(ValidatePredictRequest(k, ServerLimits{}, 2), "num_modes"));
}

TEST(Validation, LimitsAreResourceExhaustedWithAQuotaFailure) {
  ServerLimits limits;
  limits.max_actors_per_request = 1;
  RpcError e = ValidatePredictRequest(Good(), limits, 6);
  EXPECT_EQ(e.code, absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_LIMIT_EXCEEDED);
  EXPECT_EQ(e.quota_subject, "max_actors_per_request");
  EXPECT_TRUE(HasViolation(e, "actors"));
  limits = ServerLimits{};
  limits.max_states_per_actor = 4;
  e = ValidatePredictRequest(Good(), limits, 6);
  EXPECT_EQ(e.code, absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(e.quota_subject, "max_states_per_actor");
  EXPECT_TRUE(HasViolation(e, "actors[0].states", "actor 'veh-1': 5 states"));
  google::rpc::Status s = e.ToRpcStatus();
  bool quota = false;
  for (const auto& any : s.details()) quota = quota || any.Is<google::rpc::QuotaFailure>();
  EXPECT_TRUE(quota);
}

TEST(Validation, ManyViolationsAreCountedButListedUpToTheCap) {
  v1::PredictRequest r = Good();
  v1::Actor* a = r.mutable_actors(0);
  a->clear_states();
  for (int k = 0; k < 99; ++k) {
    v1::ActorState* s = a->add_states();
    s->set_timestamp_us(k);
    s->set_x(NAN);
    s->set_y(NAN);
  }
  const RpcError e = ValidatePredictRequest(r, ServerLimits{}, 6);
  EXPECT_EQ(e.violations.size(), static_cast<size_t>(kMaxFieldViolations));
  EXPECT_EQ(e.omitted_violations, 198 - kMaxFieldViolations);
  EXPECT_NE(e.message.find("98 more not listed"), std::string::npos) << e.message;
}

TEST(Validation, FarOffTheMapIsInvalidNearItIsNot) {
  v1::PredictRequest r = Good();
  const mapdb::Box2 bounds{-10, -10, 10, 10};
  EXPECT_TRUE(CheckMapDistance(r, bounds, 1000).ok());
  r.mutable_actors(1)->mutable_states(0)->set_x(1500);
  const RpcError e = CheckMapDistance(r, bounds, 1000);
  EXPECT_EQ(e.code, absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(HasViolation(e, "actors[1].states[0].x", "actor 'veh-2'"));
  r.mutable_actors(1)->mutable_states(0)->set_x(900);
  EXPECT_TRUE(CheckMapDistance(r, bounds, 1000).ok());
}

TEST(Validation, SpeedsNoRoadUserReachesNameTheField) {
  v1::PredictRequest r = Good();
  r.mutable_actors(0)->mutable_states(4)->set_vx(1e308);
  r.mutable_actors(0)->mutable_states(4)->set_vy(1e308);
  r.mutable_actors(1)->mutable_states(4)->set_vx(99.0);
  r.mutable_actors(1)->mutable_states(4)->set_vy(0.0);
  const RpcError e = ValidatePredictRequest(r, ServerLimits{}, 6);
  EXPECT_EQ(e.code, absl::StatusCode::kInvalidArgument);
  // %g, not %f: a 309-digit number is no message.
  EXPECT_TRUE(HasViolation(e, "actors[0].states[4].vx", "speed 1.41421e+308 m/s (vx 1e+308, vy 1e+308)"))
      << e.message;
  EXPECT_EQ(e.violations.size(), 1u);  // 99 m/s is a fast car, not an error.
}

TEST(Validation, TargetIdsAreBoundedAndNotEchoed) {
  v1::PredictRequest r = Good();
  r.add_target_actor_ids(std::string(200000, 'z'));
  const RpcError e = ValidatePredictRequest(r, ServerLimits{}, 6);
  EXPECT_TRUE(HasViolation(e, "target_actor_ids[0]", "target id of 200000 bytes"));
  EXPECT_LT(e.violations[0].description.size(), 200u);
}

TEST(Validation, BatchLimitsBoundItemsAndActorsOverAllItems) {
  v1::PredictBatchRequest batch;
  for (int i = 0; i < 3; ++i) *batch.add_requests() = Good();
  const int actors = 3 * Good().actors_size();
  ServerLimits limits;
  EXPECT_TRUE(ValidateBatchLimits(batch, limits).ok());
  EXPECT_TRUE(ValidateBatchLimits(v1::PredictBatchRequest(), limits).ok());

  limits.max_batch_items = 2;
  RpcError e = ValidateBatchLimits(batch, limits);
  EXPECT_EQ(e.code, absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_LIMIT_EXCEEDED);
  EXPECT_EQ(e.quota_subject, "max_batch_items");
  EXPECT_TRUE(HasViolation(e, "requests", "3 requests, at most 2"));

  limits = ServerLimits{};
  limits.max_batch_actors = actors - 1;
  e = ValidateBatchLimits(batch, limits);
  EXPECT_EQ(e.code, absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(e.quota_subject, "max_batch_actors");
  EXPECT_EQ(e.metadata.at("value"), std::to_string(actors));
  limits.max_batch_actors = actors;
  EXPECT_TRUE(ValidateBatchLimits(batch, limits).ok());
}

TEST(Validation, ModelPinsAreChecked) {
  v1::PredictRequest r = Good();
  r.set_model_version(3);
  EXPECT_TRUE(ValidatePredictRequest(r, ServerLimits{}, 6).ok());
  r.set_model_version(-1);
  EXPECT_TRUE(HasViolation(ValidatePredictRequest(r, ServerLimits{}, 6), "model_version"));
  r.set_model_version(0);
  r.set_model_label("canary");
  EXPECT_TRUE(ValidatePredictRequest(r, ServerLimits{}, 6).ok());
  r.set_model_label("Canary!");
  EXPECT_TRUE(HasViolation(ValidatePredictRequest(r, ServerLimits{}, 6), "model_label"));
  r.set_model_label("canary");
  r.set_model_version(2);
  EXPECT_TRUE(HasViolation(ValidatePredictRequest(r, ServerLimits{}, 6), "model_label", "not both"));
}

TEST(Validation, ARequestCanNarrowTheForecastTypesButNotWidenThem) {
  v1::PredictRequest r = Good();
  const ForecastPolicy policy;  // Network: vehicle, bus, truck; kinematic: ped, cyclist, moto.
  EXPECT_TRUE(ValidateRequestedActorTypes(r, policy).ok()) << "empty: the server's policy";
  r.add_forecast_actor_types(v1::ACTOR_TYPE_VEHICLE);
  r.add_forecast_actor_types(v1::ACTOR_TYPE_PEDESTRIAN);
  EXPECT_TRUE(ValidateRequestedActorTypes(r, policy).ok());
  r.add_forecast_actor_types(v1::ACTOR_TYPE_UNKNOWN);
  r.add_forecast_actor_types(v1::ACTOR_TYPE_VEHICLE);
  const RpcError e = ValidateRequestedActorTypes(r, policy);
  EXPECT_EQ(e.code, absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(HasViolation(e, "forecast_actor_types[2]", "only narrow"));
  EXPECT_TRUE(HasViolation(e, "forecast_actor_types[3]", "listed twice"));
  EXPECT_EQ(e.violations.size(), 2u);
  ForecastPolicy network_only;
  network_only.kinematic_forecasts.clear();
  v1::PredictRequest ped = Good();
  ped.add_forecast_actor_types(v1::ACTOR_TYPE_PEDESTRIAN);
  EXPECT_TRUE(HasViolation(ValidateRequestedActorTypes(ped, network_only), "forecast_actor_types[0]"));
}

}  // namespace
}  // namespace lanercnn::server
