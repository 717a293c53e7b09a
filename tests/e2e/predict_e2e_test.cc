// End to end: a real server on a loopback port, driven by the client
// library. Ingest the demo map -> predict the demo scene -> check shapes,
// probabilities and that trajectories start at their actor; then every kind
// of bad input gets its status code (and the server keeps serving after
// each); then PredictStream and a map re-ingested while serving.
#include <cmath>
#include <functional>

#include "e2e/e2e_support.h"
#include "google/rpc/error_details.pb.h"

namespace lanercnn::testing {
namespace {

class PredictE2E : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto dir = MakeTempDir("predict_e2e");
    server_ = StartTestServer(TestConfig(dir), dir).release();
    ASSERT_NE(server_, nullptr);
    version_ = IngestDemoMap(*server_->client);
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  client::Client& client() { return *server_->client; }

  // The demo scene must still be answered after a bad request.
  void ExpectStillServing() {
    v1::PredictRequest request = DemoRequest();
    request.set_num_modes(1);
    request.add_target_actor_ids("car-east");
    auto r = client().Predict(request);
    EXPECT_TRUE(r.ok()) << r.error.ToString();
    EXPECT_EQ(r.value.forecasts_size(), 1);
  }

  static TestServer* server_;
  static int64_t version_;
};
TestServer* PredictE2E::server_ = nullptr;
int64_t PredictE2E::version_ = 0;

TEST_F(PredictE2E, DemoSceneHasForecastsOfTheRightShape) {
  const v1::PredictRequest request = DemoRequest();
  auto r = client().Predict(request);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  const v1::PredictResponse& p = r.value;
  EXPECT_EQ(p.map_id(), "demo_intersection");
  EXPECT_EQ(p.map_version(), version_);
  EXPECT_EQ(p.reference_time_us(), 1900000);
  EXPECT_FALSE(p.request_id().empty());
  EXPECT_EQ(p.model().name(), "lanercnn");
  EXPECT_EQ(p.model().max_modes(), 6);
  EXPECT_EQ(p.model().output_rate_hz(), 10);
  EXPECT_EQ(p.model().weights_sha256().size(), 64u);
  // Every actor exactly once, in request order.
  ASSERT_EQ(p.forecasts_size() + p.skipped_actors_size(), request.actors_size());
  // The four motor vehicles by the network, the pedestrian kinematically.
  EXPECT_EQ(p.forecasts_size(), 5);
  EXPECT_EQ(p.skipped_actors_size(), 0);

  for (const v1::ActorForecast& f : p.forecasts()) {
    SCOPED_TRACE(f.actor_id());
    const v1::Actor* actor = nullptr;
    for (const v1::Actor& a : request.actors()) {
      if (a.id() == f.actor_id()) actor = &a;
    }
    ASSERT_NE(actor, nullptr);
    EXPECT_EQ(f.actor_type(), actor->type());
    if (f.actor_type() == v1::ACTOR_TYPE_PEDESTRIAN) {
      // K straight lines, the likeliest constant velocity: walking north at
      // its last velocity.
      EXPECT_EQ(f.method(), v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL);
      ASSERT_EQ(f.modes_size(), 6);
      const v1::ActorState& now = actor->states(actor->states_size() - 1);
      EXPECT_NEAR(f.modes(0).waypoints(29).x(), now.x() + 3.0 * now.vx(), 1e-6);
      EXPECT_NEAR(f.modes(0).waypoints(29).y(), now.y() + 3.0 * now.vy(), 1e-6);
      EXPECT_GT(f.modes(0).probability(), f.modes(5).probability());
    } else {
      EXPECT_EQ(f.method(), v1::FORECAST_METHOD_LANERCNN);
      ASSERT_EQ(f.modes_size(), 6);
    }
    double sum = 0;
    for (int m = 0; m < f.modes_size(); ++m) {
      const v1::ForecastMode& mode = f.modes(m);
      sum += mode.probability();
      EXPECT_GE(mode.probability(), 0.0);
      if (m > 0) {
        EXPECT_LE(mode.probability(), f.modes(m - 1).probability());
      }
      ASSERT_EQ(mode.waypoints_size(), 30);
      for (int k = 0; k < 30; ++k) {
        EXPECT_NEAR(mode.waypoints(k).t(), 0.1 * (k + 1), 1e-9);
        EXPECT_TRUE(std::isfinite(mode.waypoints(k).x()));
        EXPECT_GT(mode.waypoints(k).heading(), -M_PI - 1e-12);
        EXPECT_LE(mode.waypoints(k).heading(), M_PI + 1e-12);
      }
      // The trajectory starts at the actor: the first waypoint (0.1 s) is
      // within a step at the actor's speed plus a few metres of refinement.
      const v1::ActorState& now = actor->states(actor->states_size() - 1);
      const double d = std::hypot(mode.waypoints(0).x() - now.x(), mode.waypoints(0).y() - now.y());
      EXPECT_LT(d, 5.0) << "mode " << m;
    }
    EXPECT_NEAR(sum, 1.0, 1e-6);
  }
  const v1::StageTimings& t = p.timings();
  EXPECT_GT(t.total_us(), 0);
  EXPECT_GT(t.network_us(), 0);
  EXPECT_GE(t.total_us(), t.network_us());
}

TEST_F(PredictE2E, NumModesAndTargetsAreRespected) {
  v1::PredictRequest request = DemoRequest();
  request.set_num_modes(2);
  request.add_target_actor_ids("car-east");
  request.set_request_id("test/targets");
  auto r = client().Predict(request);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  EXPECT_EQ(r.value.request_id(), "test/targets");
  ASSERT_EQ(r.value.forecasts_size(), 1);
  EXPECT_EQ(r.value.forecasts(0).actor_id(), "car-east");
  EXPECT_EQ(r.value.forecasts(0).modes_size(), 2);
  int not_requested = 0;
  for (const auto& s : r.value.skipped_actors()) {
    if (s.reason() == v1::FORECAST_SKIP_REASON_NOT_REQUESTED) ++not_requested;
  }
  EXPECT_EQ(not_requested, 4);
}

TEST_F(PredictE2E, ARequestNarrowsTheForecastTypesButCannotWidenThem) {
  v1::PredictRequest request = DemoRequest();
  request.add_forecast_actor_types(v1::ACTOR_TYPE_PEDESTRIAN);
  auto r = client().Predict(request);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  ASSERT_EQ(r.value.forecasts_size(), 1);
  EXPECT_EQ(r.value.forecasts(0).actor_id(), "ped-1");
  EXPECT_EQ(r.value.skipped_actors_size(), 4);
  for (const auto& s : r.value.skipped_actors()) {
    EXPECT_EQ(s.reason(), v1::FORECAST_SKIP_REASON_ACTOR_TYPE_NOT_FORECAST) << s.actor_id();
  }
  request.add_forecast_actor_types(v1::ACTOR_TYPE_UNKNOWN);
  auto wider = client().Predict(request);
  EXPECT_EQ(wider.error.code, grpc::StatusCode::INVALID_ARGUMENT);
  ASSERT_EQ(wider.error.field_violations().size(), 1u);
  EXPECT_EQ(wider.error.field_violations()[0].field(), "forecast_actor_types[1]");
  ExpectStillServing();
}

TEST_F(PredictE2E, ActorNearButOffTheRoadIsSkipped) {
  v1::PredictRequest request = DemoRequest();
  for (auto& s : *request.mutable_actors(0)->mutable_states())
    s.set_y(s.y() - 40.0);  // In a field.
  auto r = client().Predict(request);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  bool found = false;
  for (const auto& s : r.value.skipped_actors()) {
    if (s.actor_id() == "car-east") {
      EXPECT_EQ(s.reason(), v1::FORECAST_SKIP_REASON_OFF_MAP);
      found = true;
    }
  }
  EXPECT_TRUE(found);
}

struct BadCase {
  const char* name;
  std::function<void(v1::PredictRequest&)> mutate;
  grpc::StatusCode code;
  const char* field;        // Expected field violation (substring), or "".
  const char* description;  // Expected substring of its description, or "".
};

std::string FieldsOf(const client::RpcError& e) {
  std::string out;
  for (const auto& v : e.field_violations()) out += v.field() + " (" + v.description() + "); ";
  return out;
}

TEST_F(PredictE2E, EveryBadInputGetsItsCodeAndTheServerKeepsServing) {
  const std::vector<BadCase> cases = {
      {"NaN", [](v1::PredictRequest& r) { r.mutable_actors(0)->mutable_states(3)->set_x(NAN); },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[0].states[3].x", "actor 'car-east': x is NaN"},
      {"inf",
       [](v1::PredictRequest& r) { r.mutable_actors(1)->mutable_states(0)->set_y(INFINITY); },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[1].states[0].y", "actor 'car-north'"},
      {"inf heading",
       [](v1::PredictRequest& r) {
         r.mutable_actors(0)->mutable_states(2)->set_heading(-INFINITY);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[0].states[2].heading", "-inf"},
      {"duplicate id", [](v1::PredictRequest& r) { r.mutable_actors(1)->set_id("car-east"); },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[1].id", "duplicate"},
      {"unsorted",
       [](v1::PredictRequest& r) {
         auto* s = r.mutable_actors(2)->mutable_states();
         std::swap(*s->Mutable(4), *s->Mutable(5));
       },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[2].states[5].timestamp_us", "actor 'car-west'"},
      {"repeated timestamp",
       [](v1::PredictRequest& r) {
         r.mutable_actors(0)->mutable_states(6)->set_timestamp_us(
             r.actors(0).states(5).timestamp_us());
       },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[0].states[6].timestamp_us", "repeats"},
      {"empty history", [](v1::PredictRequest& r) { r.mutable_actors(3)->clear_states(); },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[3].states", "actor 'bus-south': has no states"},
      {"future state",
       [](v1::PredictRequest& r) { r.set_reference_time_us(r.reference_time_us() - 200000); },
       grpc::StatusCode::INVALID_ARGUMENT, "timestamp_us", "after reference_time_us"},
      {"far off the map",
       [](v1::PredictRequest& r) {
         for (auto& s : *r.mutable_actors(0)->mutable_states()) s.set_x(s.x() + 5.0e5);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[0].states[0].x", "outside the map"},
      {"K too large", [](v1::PredictRequest& r) { r.set_num_modes(7); },
       grpc::StatusCode::INVALID_ARGUMENT, "num_modes", "got 7"},
      {"K negative", [](v1::PredictRequest& r) { r.set_num_modes(-1); },
       grpc::StatusCode::INVALID_ARGUMENT, "num_modes", ""},
      {"unspecified type",
       [](v1::PredictRequest& r) { r.mutable_actors(0)->set_type(v1::ACTOR_TYPE_UNSPECIFIED); },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[0].type", ""},
      {"vx without vy",
       [](v1::PredictRequest& r) { r.mutable_actors(0)->mutable_states(0)->clear_vy(); },
       grpc::StatusCode::INVALID_ARGUMENT, "actors[0].states[0].vy", "together"},
      {"unknown target", [](v1::PredictRequest& r) { r.add_target_actor_ids("nobody"); },
       grpc::StatusCode::INVALID_ARGUMENT, "target_actor_ids[0]", "'nobody'"},
      {"bad map id", [](v1::PredictRequest& r) { r.set_map_id("../etc/passwd"); },
       grpc::StatusCode::INVALID_ARGUMENT, "map_id", ""},
      {"unknown map", [](v1::PredictRequest& r) { r.set_map_id("no_such_map"); },
       grpc::StatusCode::NOT_FOUND, "", ""},
      {"pinned version not held", [](v1::PredictRequest& r) { r.set_map_version(999); },
       grpc::StatusCode::FAILED_PRECONDITION, "", ""},
      {"too many actors",
       [](v1::PredictRequest& r) {
         for (int i = 0; i < 520; ++i) {
           v1::Actor* a = r.add_actors();
           *a = r.actors(0);
           a->set_id("extra-" + std::to_string(i));
         }
       },
       grpc::StatusCode::RESOURCE_EXHAUSTED, "actors", "at most 512"},
      {"too many states",
       [](v1::PredictRequest& r) {
         v1::Actor* a = r.mutable_actors(0);
         a->clear_states();
         for (int i = 0; i < 101; ++i) {
           v1::ActorState* s = a->add_states();
           s->set_timestamp_us(1900000 - 1000 * (100 - i));
           s->set_x(-40.0 + 0.01 * i);
           s->set_y(-1.45);
         }
       },
       grpc::StatusCode::RESOURCE_EXHAUSTED, "actors[0].states", "at most 100"},
  };
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.name);
    v1::PredictRequest request = DemoRequest();
    c.mutate(request);
    auto r = client().Predict(request);
    ASSERT_EQ(r.error.code, c.code) << r.error.ToString();
    EXPECT_FALSE(r.error.reason().empty()) << "every application error carries an ErrorInfo";
    if (*c.field != '\0') {
      bool found = false;
      for (const auto& v : r.error.field_violations()) {
        if (v.field().find(c.field) != std::string::npos &&
            v.description().find(c.description) != std::string::npos) {
          found = true;
        }
      }
      EXPECT_TRUE(found) << "violations: " << FieldsOf(r.error);
    }
    if (c.code == grpc::StatusCode::RESOURCE_EXHAUSTED) {
      ASSERT_TRUE(r.error.quota_failure().has_value());
      EXPECT_EQ(r.error.reason(), "ERROR_REASON_LIMIT_EXCEEDED");
    }
    if (c.code == grpc::StatusCode::NOT_FOUND) {
      EXPECT_EQ(r.error.reason(), "ERROR_REASON_MAP_NOT_FOUND");
    }
    if (c.code == grpc::StatusCode::FAILED_PRECONDITION) {
      EXPECT_EQ(r.error.reason(), "ERROR_REASON_MAP_VERSION_UNAVAILABLE");
    }
    ExpectStillServing();
  }
}

TEST_F(PredictE2E, EveryViolationIsListed) {
  v1::PredictRequest request = DemoRequest();
  request.mutable_actors(0)->mutable_states(0)->set_x(NAN);
  request.mutable_actors(1)->mutable_states(1)->set_y(NAN);
  request.set_num_modes(9);
  auto r = client().Predict(request);
  ASSERT_EQ(r.error.code, grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(r.error.field_violations().size(), 3u) << FieldsOf(r.error);
}

TEST_F(PredictE2E, AnExpiredDeadlineIsNotComputed) {
  client::ClientOptions o = server_->ClientOptionsFor();
  o.timeout_seconds = 1e-6;
  client::Client hurried(server_->client->channel(), o);
  auto r = hurried.Predict(DemoRequest());
  EXPECT_EQ(r.error.code, grpc::StatusCode::DEADLINE_EXCEEDED) << r.error.ToString();
  ExpectStillServing();
}

TEST_F(PredictE2E, StreamAnswersEveryTickInOrderAndSurvivesABadTick) {
  std::vector<v1::PredictRequest> ticks;
  for (int i = 0; i < 6; ++i) {
    v1::PredictRequest r = DemoRequest();
    r.set_request_id("tick-" + std::to_string(i));
    r.set_num_modes(1);
    if (i == 2) r.mutable_actors(0)->mutable_states(0)->set_x(NAN);
    if (i == 4) r.set_map_id("no_such_map");
    ticks.push_back(r);
  }
  auto r = client().PredictStream(ticks);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  ASSERT_EQ(r.value.size(), ticks.size());
  for (size_t i = 0; i < ticks.size(); ++i) {
    SCOPED_TRACE(i);
    const v1::PredictStreamResponse& s = r.value[i];
    EXPECT_EQ(s.sequence(), static_cast<int64_t>(i));
    EXPECT_EQ(s.request_id(), "tick-" + std::to_string(i));
    if (i == 2) {
      EXPECT_EQ(s.status().code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
      EXPECT_FALSE(s.has_response());
      const client::RpcError e = client::RpcError::FromRpcStatus(s.status());
      ASSERT_FALSE(e.field_violations().empty());
      EXPECT_EQ(e.field_violations()[0].field(), "actors[0].states[0].x");
    } else if (i == 4) {
      EXPECT_EQ(s.status().code(), static_cast<int>(grpc::StatusCode::NOT_FOUND));
    } else {
      EXPECT_EQ(s.status().code(), 0);
      ASSERT_TRUE(s.has_response());
      EXPECT_EQ(s.response().forecasts_size(), 5);  // Four vehicles and the pedestrian.
      EXPECT_EQ(s.response().forecasts(0).modes_size(), 1);
    }
  }
}

TEST_F(PredictE2E, AMapReingestedWhileServingIsPickedUp) {
  auto before = client().Predict(DemoRequest());
  ASSERT_TRUE(before.ok()) << before.error.ToString();
  const int64_t old_version = before.value.map_version();
  const int64_t new_version = IngestDemoMap(client());
  EXPECT_EQ(new_version, old_version + 1);
  auto after = client().Predict(DemoRequest());
  ASSERT_TRUE(after.ok()) << after.error.ToString();
  EXPECT_EQ(after.value.map_version(), new_version);
  // The old version is still held: a request pinned to it is answered on it.
  v1::PredictRequest pinned = DemoRequest();
  pinned.set_map_version(old_version);
  auto on_old = client().Predict(pinned);
  ASSERT_TRUE(on_old.ok()) << on_old.error.ToString();
  EXPECT_EQ(on_old.value.map_version(), old_version);
  // A version not ingested yet is not held.
  pinned.set_map_version(new_version + 1);
  EXPECT_EQ(client().Predict(pinned).error.code, grpc::StatusCode::FAILED_PRECONDITION);
  // Same map bytes, same weights: the same forecast.
  ASSERT_EQ(after.value.forecasts_size(), before.value.forecasts_size());
  EXPECT_NEAR(after.value.forecasts(0).modes(0).waypoints(29).x(),
              before.value.forecasts(0).modes(0).waypoints(29).x(), 1e-9);
  version_ = new_version;
}

}  // namespace
}  // namespace lanercnn::testing
