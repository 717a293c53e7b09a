// The server and lanercnn-eval's LaneRCNN predictor give the same modes for
// the same recorded window. The window cut by scenes::MakeWindows and the
// PredictRequest made from the same recorded states reach the model through
// the one resampler (input/resample.h) as the same input, so the same
// weights on the same region decode the same trajectories, bit for bit —
// also when the actors have a shorter history than the model's. The
// evaluator reads the server's regions here: a region clipped to another box
// (StoreRegionSource reads the exact scene box, the server's cache a
// tile-snapped one) orders and clips lanes differently, which moves the
// modes by about 1e-5 m.
#include <chrono>
#include <cmath>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "lanercnn/eval/lanercnn_predictor.h"
#include "lanercnn/mapdb/region_source.h"
#include "lanercnn/scenes/windows.h"
#include "predictor.h"
#include "server/server_test_support.h"

namespace lanercnn::testing {
namespace {

// Three vehicles recorded at 10 Hz for 5 s on the demo map: two eastbound on
// the west approach, one westbound whose recorded heading flickers either
// side of pi, as recorded headings do.
scenes::Scene RecordedScene() {
  scenes::Scene scene;
  scene.source = "recorded";
  scene.recording_id = "demo_recording";
  scene.map_id = "demo";
  auto add = [&](const std::string& id, double x0, double y, double vx, double heading,
                 double flicker) {
    scenes::Actor a;
    a.id = id;
    a.type = input::ActorType::kVehicle;
    a.length = 4.6;
    a.width = 1.9;
    for (int k = 0; k < 50; ++k) {
      const double t = k / 10.0;
      a.states.push_back({t, x0 + vx * t, y, heading + (k % 2 == 0 ? flicker : -flicker),
                          std::nullopt, std::nullopt});
    }
    scene.actors.push_back(std::move(a));
  };
  add("lead", -58.0, -1.45, 7.0, 0.0, 0.0);
  add("follower", -72.0, -1.4, 6.5, 0.01, 0.005);
  add("oncoming", -18.0, 1.45, -6.0, std::numbers::pi - 0.01, 0.02);
  return scene;
}

// The request a client recording the same actors sends at the window's
// present: the last `history_steps` states of every window track, targets
// asked for by id.
v1::PredictRequest RequestAt(const scenes::Scene& scene, const input::Window& window,
                             int history_steps) {
  v1::PredictRequest r;
  r.set_map_id(scene.map_id);
  r.set_num_modes(6);
  const auto micros = [](double t) { return static_cast<int64_t>(std::llround(t * 1e6)); };
  r.set_reference_time_us(micros(window.present_time));
  for (const input::WindowTrack& track : window.tracks) {
    const scenes::Actor* actor = nullptr;
    for (const scenes::Actor& a : scene.actors) {
      if (a.id == track.id) actor = &a;
    }
    v1::Actor* out = r.add_actors();
    out->set_id(actor->id);
    out->set_type(v1::ACTOR_TYPE_VEHICLE);
    out->set_length(*actor->length);
    out->set_width(*actor->width);
    const double oldest = window.present_time - (history_steps - 0.5) * window.dt;
    for (const scenes::ActorState& s : actor->states) {
      if (s.t < oldest || s.t > window.present_time + 1e-9) continue;
      v1::ActorState* state = out->add_states();
      state->set_timestamp_us(micros(s.t));
      state->set_x(s.x);
      state->set_y(s.y);
      state->set_heading(*s.heading);
    }
  }
  for (int t : window.target_indices) r.add_target_actor_ids(window.tracks[t].id);
  return r;
}

// The server's regions as a RegionSource: the evaluator then reads the very
// regions the server forecasts on (tile-snapped boxes of the region cache).
class ServedRegions final : public mapdb::RegionSource {
 public:
  ServedRegions(server::RegionCache& cache, int64_t version) : cache_(cache), version_(version) {}
  absl::StatusOr<mapdb::SharedRegion> LoadRegion(const std::string& map_id, const mapdb::Box2& box,
                                                 const mapdb::RegionOptions&) override {
    auto lookup = cache_.Get(map_id, version_, box);
    if (!lookup.ok()) return lookup.status();
    return lookup->region;
  }

 private:
  server::RegionCache& cache_;
  int64_t version_;
};

class RecordedWindowParityE2E : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto dir = MakeTempDir("recorded_window_parity");
    auto store = mapdb::MapStore::Open((dir / "maps.db").string());
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
    version_ = IngestDemo(*store_);
    config_.weights = (dir / "w.safetensors").string();
    WriteWeights(config_.weights);
    catalog_ = std::make_unique<server::MapCatalog>(*store_, 0.0);
    regions_ = std::make_unique<server::RegionCache>(*store_, 64 << 20, 50.0);
    server::ModelRegistry::Options model_options;
    model_options.weights = config_.weights;
    models_ = std::make_unique<server::ModelRegistry>(model_options);
    ASSERT_TRUE(models_->LoadInitial().ok());
    server_ = std::make_unique<server::Predictor>(config_, *catalog_, *regions_, *models_);
    auto eval = eval::MakeLaneRcnnPredictor(config_.weights);
    ASSERT_TRUE(eval.ok()) << eval.status();
    eval_ = *std::move(eval);
  }

  // Server and evaluator on `window` (the evaluator sees its past only) and
  // the request of its last `history_steps` states.
  void ExpectSameModes(const scenes::Scene& scene, const input::Window& window,
                       int history_steps) {
    const v1::PredictRequest request = RequestAt(scene, window, history_steps);
    ASSERT_TRUE(server_->Validate(request).ok());
    server::PredictContext ctx;
    ctx.received = ctx.enqueued = std::chrono::steady_clock::now();
    ctx.request_id = "parity";
    v1::PredictResponse served;
    server::PredictTrace trace;
    const server::RpcError e = server_->Run(request, ctx, served, trace);
    ASSERT_TRUE(e.ok()) << e.message;

    ServedRegions regions(*regions_, version_);
    eval::PredictionContext context;
    context.regions = &regions;
    context.num_modes = 6;
    auto evaluated = eval_->Predict(eval::PastOnly(window), context);
    ASSERT_TRUE(evaluated.ok()) << evaluated.status();

    ASSERT_EQ(served.forecasts_size(), static_cast<int>(window.target_indices.size()))
        << served.DebugString();
    for (int i = 0; i < served.forecasts_size(); ++i) {
      const v1::ActorForecast& f = served.forecasts(i);
      const eval::MultiModalPrediction& p = (*evaluated)[i];
      EXPECT_EQ(f.actor_id(), window.tracks[window.target_indices[i]].id);
      ASSERT_EQ(f.modes_size(), static_cast<int>(p.modes.size())) << f.actor_id();
      for (int m = 0; m < f.modes_size(); ++m) {
        EXPECT_DOUBLE_EQ(f.modes(m).probability(), p.probabilities[m]) << f.actor_id() << " " << m;
        ASSERT_EQ(f.modes(m).waypoints_size(), static_cast<int>(p.modes[m].size()));
        for (int k = 0; k < f.modes(m).waypoints_size(); ++k) {
          EXPECT_EQ(f.modes(m).waypoints(k).x(), p.modes[m][k].x) << f.actor_id() << " " << m << " " << k;
          EXPECT_EQ(f.modes(m).waypoints(k).y(), p.modes[m][k].y) << f.actor_id() << " " << m << " " << k;
        }
      }
    }
  }

  server::ServerConfig config_;
  std::unique_ptr<mapdb::MapStore> store_;
  int64_t version_ = 0;
  std::unique_ptr<server::MapCatalog> catalog_;
  std::unique_ptr<server::RegionCache> regions_;
  std::unique_ptr<server::ModelRegistry> models_;
  std::unique_ptr<server::Predictor> server_;
  std::unique_ptr<eval::LaneRcnnPredictor> eval_;
};

TEST_F(RecordedWindowParityE2E, TheServerAndTheEvaluatorGiveTheSameModes) {
  const scenes::Scene scene = RecordedScene();
  const std::vector<input::Window> windows = scenes::MakeWindows(scene, {});
  ASSERT_FALSE(windows.empty());
  ASSERT_EQ(windows.front().target_indices.size(), 3u);
  ExpectSameModes(scene, windows.front(), 20);
}

TEST_F(RecordedWindowParityE2E, AlsoWhenTheActorsHaveAShorterHistoryThanTheModel) {
  // 5 of the model's 20 past steps: the server masks the steps before the
  // first state, the evaluator's window has 5 past steps the engine pads.
  const scenes::Scene scene = RecordedScene();
  const std::vector<input::Window> windows = scenes::MakeWindows(scene, {});
  ASSERT_FALSE(windows.empty());
  ExpectSameModes(scene, input::WithPastSteps(windows.front(), 5), 5);
}

}  // namespace
}  // namespace lanercnn::testing
