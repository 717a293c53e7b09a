// Predictor: the pipeline without gRPC — a forecast of the right shape,
// region reuse, the kinematic forecasts of pedestrians, and each early exit (deadline, cancellation, unknown map,
// pinned version, far off the map, off the lanes).
#include "predictor.h"

#include <atomic>
#include <cmath>
#include <numbers>
#include <thread>
#include <vector>

#include "absl/strings/str_format.h"
#include "server/server_test_support.h"

namespace lanercnn::server {
namespace {

using testing::EastboundCar;

class PredictorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto dir = testing::MakeTempDir("predictor_test");
    auto store = mapdb::MapStore::Open((dir / "maps.db").string());
    ASSERT_TRUE(store.ok());
    store_ = *std::move(store);
    version_ = testing::IngestDemo(*store_);
    config_.weights = (dir / "w.safetensors").string();
    testing::WriteWeights(config_.weights);
    catalog_ = std::make_unique<MapCatalog>(*store_, 0.0);
    regions_ = std::make_unique<RegionCache>(*store_, 64 << 20, 50.0);
    ModelRegistry::Options model_options;
    model_options.weights = config_.weights;
    models_ = std::make_unique<ModelRegistry>(model_options);
    ASSERT_TRUE(models_->LoadInitial().ok());
    predictor_ = std::make_unique<Predictor>(config_, *catalog_, *regions_, *models_);
  }

  PredictContext Context() const {
    PredictContext ctx;
    ctx.received = ctx.enqueued = std::chrono::steady_clock::now();
    ctx.request_id = "test";
    return ctx;
  }

  RpcError Run(const v1::PredictRequest& r, v1::PredictResponse& out, PredictTrace& trace,
               PredictContext ctx) {
    EXPECT_TRUE(predictor_->Validate(r).ok());
    return predictor_->Run(r, ctx, out, trace);
  }

  ServerConfig config_;
  std::unique_ptr<mapdb::MapStore> store_;
  int64_t version_ = 0;
  std::unique_ptr<MapCatalog> catalog_;
  std::unique_ptr<RegionCache> regions_;
  std::unique_ptr<ModelRegistry> models_;
  std::unique_ptr<Predictor> predictor_;
};

TEST_F(PredictorTest, ForecastsHaveKModesOf30WaypointsSummingToOne) {
  v1::PredictRequest r = EastboundCar();
  r.set_num_modes(3);
  v1::PredictResponse out;
  PredictTrace trace;
  ASSERT_TRUE(Run(r, out, trace, Context()).ok());
  EXPECT_EQ(out.request_id(), "test");
  EXPECT_EQ(out.map_version(), version_);
  EXPECT_EQ(out.reference_time_us(), 1900000);
  ASSERT_EQ(out.forecasts_size(), 1);
  ASSERT_EQ(out.forecasts(0).modes_size(), 3);
  double sum = 0;
  for (const v1::ForecastMode& m : out.forecasts(0).modes()) {
    sum += m.probability();
    ASSERT_EQ(m.waypoints_size(), 30);
    EXPECT_NEAR(m.waypoints(29).t(), 3.0, 1e-9);
  }
  EXPECT_NEAR(sum, 1.0, 1e-9);
  EXPECT_FALSE(trace.region_cache_hit);
  EXPECT_EQ(trace.forecasts, 1);
  EXPECT_GT(trace.roi_nodes, 0);

  // The same scene again: the region comes from memory.
  v1::PredictResponse again;
  PredictTrace trace2;
  ASSERT_TRUE(Run(r, again, trace2, Context()).ok());
  EXPECT_TRUE(trace2.region_cache_hit);
  EXPECT_DOUBLE_EQ(again.forecasts(0).modes(0).waypoints(29).x(),
                   out.forecasts(0).modes(0).waypoints(29).x());
}

TEST_F(PredictorTest, PedestriansGetKKinematicModesTheLikeliestConstantVelocity) {
  v1::PredictRequest r = EastboundCar();
  v1::Actor* ped = r.add_actors();
  ped->set_id("ped");
  ped->set_type(v1::ACTOR_TYPE_PEDESTRIAN);
  for (int i = 0; i < 20; ++i) {  // Walking north at 1.2 m/s beside the road.
    v1::ActorState* s = ped->add_states();
    s->set_timestamp_us(100000 * i);
    s->set_x(-13.0);
    s->set_y(-10.0 + 0.12 * (i - 19));
    s->set_vx(0.0);
    s->set_vy(1.2);
  }
  r.set_num_modes(4);
  auto ped_forecast = [&](const ServerConfig& config) {
    Predictor predictor(config, *catalog_, *regions_, *models_);
    v1::PredictResponse out;
    PredictTrace trace;
    EXPECT_TRUE(predictor.Validate(r).ok());
    EXPECT_TRUE(predictor.Run(r, Context(), out, trace).ok());
    for (const v1::ActorForecast& f : out.forecasts()) {
      if (f.actor_id() == "ped") return f;
    }
    ADD_FAILURE() << "no pedestrian forecast";
    return v1::ActorForecast{};
  };
  const v1::ActorForecast f = ped_forecast(config_);  // The default policy.
  EXPECT_EQ(f.method(), v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL);
  ASSERT_EQ(f.modes_size(), 4);
  double sum = 0;
  for (int m = 0; m < 4; ++m) {
    sum += f.modes(m).probability();
    ASSERT_EQ(f.modes(m).waypoints_size(), 30);
    if (m > 0) {
      EXPECT_LE(f.modes(m).probability(), f.modes(m - 1).probability());
      EXPECT_NE(f.modes(m).waypoints(29).x(), f.modes(m - 1).waypoints(29).x()) << m;
    }
  }
  EXPECT_NEAR(sum, 1.0, 1e-9);
  EXPECT_NEAR(f.modes(0).waypoints(29).x(), -13.0, 1e-9);
  EXPECT_NEAR(f.modes(0).waypoints(29).y(), -10.0 + 3.6, 1e-9);
  EXPECT_NEAR(f.modes(0).waypoints(29).heading(), std::numbers::pi / 2, 1e-9);

  // Named in the config, constant velocity gives that one mode alone.
  ServerConfig cv = config_;
  for (KinematicForecast& k : cv.forecast_policy.kinematic_forecasts) {
    if (k.type == v1::ACTOR_TYPE_PEDESTRIAN) k.method = v1::FORECAST_METHOD_CONSTANT_VELOCITY;
  }
  const v1::ActorForecast one = ped_forecast(cv);
  EXPECT_EQ(one.method(), v1::FORECAST_METHOD_CONSTANT_VELOCITY);
  ASSERT_EQ(one.modes_size(), 1);
  EXPECT_EQ(one.modes(0).probability(), 1.0);
  EXPECT_EQ(one.modes(0).waypoints(29).y(), f.modes(0).waypoints(29).y());
}

TEST_F(PredictorTest, ALaneRoiSmallerThanThePolicyMinimumIsSkippedWithItsSize) {
  v1::PredictResponse out;
  PredictTrace trace;
  ASSERT_TRUE(Run(EastboundCar(), out, trace, Context()).ok());
  ASSERT_EQ(out.forecasts_size(), 1);
  const int nodes = trace.roi_nodes;  // One actor: its LaneRoI is every stacked node.

  config_.forecast_policy.min_lane_roi_segments = nodes + 1;  // Predictor reads config_ live.
  v1::PredictResponse skipped;
  ASSERT_TRUE(Run(EastboundCar(), skipped, trace, Context()).ok());
  EXPECT_EQ(skipped.forecasts_size(), 0);
  ASSERT_EQ(skipped.skipped_actors_size(), 1);
  EXPECT_EQ(skipped.skipped_actors(0).reason(), v1::FORECAST_SKIP_REASON_NO_LANE_ROI);
  EXPECT_NE(skipped.skipped_actors(0).message().find(absl::StrFormat("%d segments", nodes)),
            std::string::npos)
      << skipped.skipped_actors(0).message();

  config_.forecast_policy.min_lane_roi_segments = nodes;  // Exactly the minimum is enough.
  v1::PredictResponse kept;
  ASSERT_TRUE(Run(EastboundCar(), kept, trace, Context()).ok());
  EXPECT_EQ(kept.forecasts_size(), 1);
}

TEST_F(PredictorTest, WorkPastTheDeadlineOrCancelledIsNotDone) {
  v1::PredictResponse out;
  PredictTrace trace;
  PredictContext late = Context();
  late.deadline = std::chrono::steady_clock::now() - std::chrono::milliseconds(1);
  RpcError e = Run(EastboundCar(), out, trace, late);
  EXPECT_EQ(e.code, absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_DEADLINE);
  EXPECT_EQ(trace.stage, "queue");
  EXPECT_EQ(regions_->misses(), 0);  // Nothing was loaded.

  PredictContext cancelled = Context();
  cancelled.cancelled = [] { return true; };
  EXPECT_EQ(Run(EastboundCar(), out, trace, cancelled).code, absl::StatusCode::kCancelled);

  // timeout_ms counts from receipt.
  v1::PredictRequest r = EastboundCar();
  r.set_timeout_ms(5);
  const auto received = std::chrono::steady_clock::now() - std::chrono::seconds(1);
  EXPECT_LT(Predictor::Deadline(r, received, SteadyTime::max()), std::chrono::steady_clock::now());
  EXPECT_EQ(Predictor::Deadline(EastboundCar(), received, SteadyTime::max()), SteadyTime::max());
}

TEST_F(PredictorTest, MapErrors) {
  v1::PredictResponse out;
  PredictTrace trace;
  RpcError e = Run(EastboundCar("nope"), out, trace, Context());
  EXPECT_EQ(e.code, absl::StatusCode::kNotFound);
  EXPECT_EQ(e.resource_name, "nope");

  v1::PredictRequest pinned = EastboundCar();
  pinned.set_map_version(version_ + 1);
  e = Run(pinned, out, trace, Context());
  EXPECT_EQ(e.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(e.metadata.at("available_version"), std::to_string(version_));
  pinned.set_map_version(version_);
  EXPECT_TRUE(Run(pinned, out, trace, Context()).ok());

  v1::PredictRequest far = EastboundCar();
  far.mutable_actors(0)->mutable_states(0)->set_y(5000);
  EXPECT_EQ(Run(far, out, trace, Context()).code, absl::StatusCode::kInvalidArgument);
}

TEST_F(PredictorTest, AnActorAwayFromTheLanesIsSkippedOffMap) {
  v1::PredictRequest r = EastboundCar();
  for (auto& s : *r.mutable_actors(0)->mutable_states()) s.set_y(s.y() - 30.0);
  v1::PredictResponse out;
  PredictTrace trace;
  ASSERT_TRUE(Run(r, out, trace, Context()).ok());
  EXPECT_EQ(out.forecasts_size(), 0);
  ASSERT_EQ(out.skipped_actors_size(), 1);
  EXPECT_EQ(out.skipped_actors(0).reason(), v1::FORECAST_SKIP_REASON_OFF_MAP);
}

// The demo map moved `dy` metres north, ingested as the next version.
int64_t IngestShiftedDemo(mapdb::MapStore& store, double dy, int keep_versions = 0) {
  auto bytes = mapdb::ReadFile(testing::SourcePath("data/demo_intersection.osm").string());
  EXPECT_TRUE(bytes.ok());
  auto graph =
      mapdb::ImportMap(*bytes, "demo_intersection.osm", mapdb::MapFormat::kUnspecified, {});
  EXPECT_TRUE(graph.ok()) << graph.status();
  for (mapdb::Lane& lane : graph->lanes) {
    for (mapdb::Polyline* line : {&lane.centerline, &lane.left_boundary, &lane.right_boundary}) {
      for (mapdb::Point2& p : *line) p.y += dy;
    }
  }
  mapdb::IngestRequest req;
  req.map_id = "demo";
  req.source_name = "demo_shifted.osm";
  req.keep_versions = keep_versions;
  auto info = store.Ingest(req, *graph);
  EXPECT_TRUE(info.ok()) << info.status();
  return info.ok() ? info->version : 0;
}

// A request pinned to any held version is answered on that version's map,
// whatever was ingested since; once pruned it is FAILED_PRECONDITION naming
// the versions held.
TEST_F(PredictorTest, PinnedVersionsAreAnsweredOnTheirOwnMapUntilPruned) {
  const int64_t v1 = version_;
  const int64_t v2 = IngestShiftedDemo(*store_, 30.0);  // The car's lane is 30 m away in v2.
  v1::PredictRequest r = EastboundCar();
  v1::PredictResponse out;
  PredictTrace trace;
  r.set_map_version(v1);
  ASSERT_TRUE(Run(r, out, trace, Context()).ok());
  EXPECT_EQ(out.map_version(), v1);
  EXPECT_EQ(out.forecasts_size(), 1);
  r.set_map_version(v2);
  v1::PredictResponse on_v2;
  ASSERT_TRUE(Run(r, on_v2, trace, Context()).ok());
  EXPECT_EQ(on_v2.map_version(), v2);
  EXPECT_EQ(on_v2.forecasts_size(), 0);
  ASSERT_EQ(on_v2.skipped_actors_size(), 1);
  EXPECT_EQ(on_v2.skipped_actors(0).reason(), v1::FORECAST_SKIP_REASON_OFF_MAP);
  v1::PredictResponse latest;
  ASSERT_TRUE(Run(EastboundCar(), latest, trace, Context()).ok());
  EXPECT_EQ(latest.map_version(), v2);

  // Two more versions: the store keeps three, so v1 is pruned.
  const int64_t v3 = IngestShiftedDemo(*store_, 30.0);
  const int64_t v4 = IngestShiftedDemo(*store_, 30.0);
  r.set_map_version(v1);
  RpcError e = Run(r, out, trace, Context());
  EXPECT_EQ(e.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_MAP_VERSION_UNAVAILABLE);
  EXPECT_EQ(e.metadata.at("held_versions"), absl::StrFormat("%d,%d,%d", v4, v3, v2));
  r.set_map_version(v2);
  EXPECT_TRUE(Run(r, out, trace, Context()).ok());
}

// A version resolved (a catalog that remembers answers, as a replica's does)
// and pruned before its region is read: the request is not answered from
// another version, it fails as not held.
TEST_F(PredictorTest, AVersionPrunedAfterItWasResolvedIsNotHeldNeverAMix) {
  MapCatalog remembering(*store_, 3600.0);
  RegionCache regions(*store_, 64 << 20, 50.0);
  Predictor predictor(config_, remembering, regions, *models_);
  ASSERT_TRUE(remembering.Get("demo", version_).ok());
  const int64_t v2 = IngestShiftedDemo(*store_, 30.0, /*keep_versions=*/1);  // Prunes version_.
  v1::PredictRequest r = EastboundCar();
  r.set_map_version(version_);
  v1::PredictResponse out;
  PredictTrace trace;
  ASSERT_TRUE(predictor.Validate(r).ok());
  RpcError e = predictor.Run(r, Context(), out, trace);
  EXPECT_EQ(e.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(e.metadata.at("held_versions"), std::to_string(v2));
}

TEST_F(PredictorTest, ANewVersionIsUsedAndReported) {
  v1::PredictResponse out;
  PredictTrace trace;
  ASSERT_TRUE(Run(EastboundCar(), out, trace, Context()).ok());
  const int64_t v2 = testing::IngestDemo(*store_);
  ASSERT_EQ(v2, version_ + 1);
  v1::PredictResponse after;
  ASSERT_TRUE(Run(EastboundCar(), after, trace, Context()).ok());
  EXPECT_EQ(after.map_version(), v2);
  EXPECT_FALSE(trace.region_cache_hit);  // A new version is a new key.
}

// The registry `config` names, loaded; null (and a failure) if the config or
// the load fails.
std::unique_ptr<ModelRegistry> LoadedRegistry(const ServerConfig& config) {
  if (absl::Status s = ValidateConfig(config); !s.ok()) {
    ADD_FAILURE() << s;
    return nullptr;
  }
  ModelRegistry::Options options;
  options.repository = config.model_repository;
  options.policy = config.model_version_policy;
  options.labels = config.model_labels;
  auto models = std::make_unique<ModelRegistry>(options);
  if (absl::Status s = models->LoadInitial(); !s.ok()) {
    ADD_FAILURE() << s;
    return nullptr;
  }
  return models;
}

// Two versions of one repository, the map rules choose between them; a
// request's own pin overrides the rule.
TEST_F(PredictorTest, TheMapRuleChoosesTheModelUnlessTheRequestPinsOne) {
  const auto dir = testing::MakeRepository("predictor_map_models", 2);
  ServerConfig config = config_;
  config.model_repository = dir.string();
  config.model_version_policy.latest = 2;
  config.model_labels = {{"intersections", 1}, {"highways", 2}};
  config.map_models = {{"high*", "highways"}, {"dem?", "intersections"}};
  const std::unique_ptr<ModelRegistry> models = LoadedRegistry(config);
  ASSERT_NE(models, nullptr);
  testing::IngestDemo(*store_, "highway_demo");
  const Predictor predictor(config, *catalog_, *regions_, *models);

  auto answer = [&](const v1::PredictRequest& r) {
    v1::PredictResponse out;
    PredictTrace trace;
    EXPECT_TRUE(predictor.Validate(r).ok());
    EXPECT_TRUE(predictor.Run(r, Context(), out, trace).ok()) << r.map_id();
    return out;
  };
  const v1::PredictResponse on_demo = answer(EastboundCar("demo"));
  EXPECT_EQ(on_demo.model().version(), 1);
  EXPECT_EQ(on_demo.model_label(), "intersections");
  const v1::PredictResponse on_highway = answer(EastboundCar("highway_demo"));
  EXPECT_EQ(on_highway.model().version(), 2);
  EXPECT_EQ(on_highway.model_label(), "highways");
  // The same scene on the same lanes, two different weights: different paths.
  ASSERT_FALSE(on_demo.forecasts().empty());
  ASSERT_FALSE(on_highway.forecasts().empty());
  EXPECT_NE(on_demo.forecasts(0).modes(0).waypoints(29).x(),
            on_highway.forecasts(0).modes(0).waypoints(29).x());

  v1::PredictRequest pinned = EastboundCar("highway_demo");
  pinned.set_model_version(1);
  const v1::PredictResponse by_version = answer(pinned);
  EXPECT_EQ(by_version.model().version(), 1);
  EXPECT_EQ(by_version.model_label(), "");
  pinned.set_model_version(0);
  pinned.set_model_label("intersections");
  EXPECT_EQ(answer(pinned).model().version(), 1);

  // No rule matches: the default (the highest version, no "stable" label).
  config.map_models = {{"DR_*", "intersections"}};
  const Predictor unmatched(config, *catalog_, *regions_, *models);
  v1::PredictResponse out;
  PredictTrace trace;
  ASSERT_TRUE(unmatched.Run(EastboundCar("demo"), Context(), out, trace).ok());
  EXPECT_EQ(out.model().version(), 2);
  EXPECT_EQ(out.model_label(), "");
}

// The K a request may ask for is that of the model that answers it, not the
// default model's.
TEST_F(PredictorTest, ValidationChecksTheKOfTheModelThatAnswers) {
  const auto dir = testing::MakeTempDir("predictor_map_model_k");
  model::ModelConfig eight;
  eight.num_modes = 8;
  std::filesystem::create_directories(dir / "1");
  std::filesystem::create_directories(dir / "2");
  testing::WriteWeights((dir / "1" / "model.safetensors").string(), 1, "", eight);
  testing::WriteWeights((dir / "2" / "model.safetensors").string(), 2);
  ServerConfig config = config_;
  config.model_repository = dir.string();
  config.model_version_policy.latest = 2;
  config.model_labels = {{"wide", 1}};
  config.map_models = {{"dem?", "wide"}};
  const std::unique_ptr<ModelRegistry> models = LoadedRegistry(config);
  ASSERT_NE(models, nullptr);
  testing::IngestDemo(*store_, "highway_demo");
  const Predictor predictor(config, *catalog_, *regions_, *models);

  // The demo map's rule picks the 8-mode model, which answers 8 modes.
  v1::PredictRequest on_demo = EastboundCar("demo");
  on_demo.set_num_modes(8);
  ASSERT_TRUE(predictor.Validate(on_demo).ok());
  v1::PredictResponse out;
  PredictTrace trace;
  ASSERT_TRUE(predictor.Run(on_demo, Context(), out, trace).ok());
  EXPECT_EQ(out.model().version(), 1);
  ASSERT_FALSE(out.forecasts().empty());
  EXPECT_EQ(out.forecasts(0).modes_size(), 8);
  // No rule for this map: the default 6-mode model, so 8 is refused and the
  // message names the bound.
  v1::PredictRequest elsewhere = EastboundCar("highway_demo");
  elsewhere.set_num_modes(8);
  const RpcError refused = predictor.Validate(elsewhere);
  EXPECT_EQ(refused.code, absl::StatusCode::kInvalidArgument);
  ASSERT_EQ(refused.violations.size(), 1u);
  EXPECT_EQ(refused.violations[0].field, "num_modes");
  EXPECT_EQ(refused.violations[0].description, "must be 0 (server default) or 1 to 6, got 8");
  // A pin to the 6-mode version overrides the rule, and its K applies.
  on_demo.set_model_version(2);
  EXPECT_EQ(predictor.Validate(on_demo).code, absl::StatusCode::kInvalidArgument);
  // A pin to a version not served: validated against the default, and Run
  // says the version is not served.
  on_demo.set_model_version(9);
  on_demo.set_num_modes(6);
  EXPECT_TRUE(predictor.Validate(on_demo).ok());
  EXPECT_EQ(predictor.Run(on_demo, Context(), out, trace).reason,
            v1::ERROR_REASON_MODEL_VERSION_UNAVAILABLE);
}

// The hot path shared by every worker: the catalog, the region cache, the
// model registry and the engine, called from several threads while the map
// is re-ingested and the model reloaded (ThreadSanitizer runs this too).
TEST_F(PredictorTest, ConcurrentCallsWhileTheMapAndModelChangeAgree) {
  constexpr int kThreads = 4;
  constexpr int kCalls = 12;
  constexpr int kReingests = 3;
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      int64_t last_version = 0;
      for (int i = 0; i < kCalls; ++i) {
        v1::PredictRequest r = EastboundCar();
        r.set_num_modes(1 + (t + i) % 6);
        v1::PredictResponse out;
        PredictTrace trace;
        if (!predictor_->Run(r, Context(), out, trace).ok() || out.forecasts_size() != 1 ||
            out.forecasts(0).modes_size() != r.num_modes() || out.map_version() < last_version ||
            out.map_version() > version_ + kReingests) {
          ++failures;
        }
        last_version = out.map_version();
      }
    });
  }
  std::thread writer([&] {
    for (int i = 0; i < kReingests; ++i) {
      testing::IngestDemo(*store_);
      if (!models_->Reload(std::nullopt).error.ok()) ++failures;
    }
  });
  for (auto& t : threads) t.join();
  writer.join();
  EXPECT_EQ(failures.load(), 0);
  v1::PredictResponse last;
  PredictTrace trace;
  ASSERT_TRUE(Run(EastboundCar(), last, trace, Context()).ok());
  EXPECT_EQ(last.map_version(), version_ + kReingests);
}

}  // namespace
}  // namespace lanercnn::server
