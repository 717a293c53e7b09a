#include "lanercnn/model/engine.h"

#include <cmath>
#include <thread>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/model_test_scene.h"

namespace lanercnn::model {
namespace {

using ::testing::HasSubstr;
using lanercnn::testing::RigidMotion;

std::vector<int32_t> AllTargets(const input::Window& w) {
  return std::vector<int32_t>(w.target_indices.begin(), w.target_indices.end());
}

ScenePrediction PredictMoved(const Engine& engine, const RigidMotion& m, const char* name) {
  auto store = lanercnn::testing::StoreWithMovedMap(m, name);
  const input::Window w = lanercnn::testing::MovedScene(m);
  mapdb::StoreRegionSource regions(*store);
  auto out = engine.Predict(w, regions, AllTargets(w));
  EXPECT_TRUE(out.ok()) << out.status();
  return *out;
}

class EngineTest : public ::testing::Test {
 protected:
  Engine engine_{NetworkWeights::Random(ModelConfig{}, 7)};
};

TEST_F(EngineTest, ForecastsEveryTargetWithScoredModes) {
  const ScenePrediction p = PredictMoved(engine_, {}, "engine_basic");
  ASSERT_EQ(p.actors.size(), 5u);
  EXPECT_EQ(p.context_actors, 4);  // "far" has no LaneRoI.
  EXPECT_GT(p.roi_nodes, 0);
  EXPECT_GT(p.global_nodes, 0);
  EXPECT_LE(p.global_nodes, p.roi_nodes);
  int32_t per_actor_nodes = 0;
  for (const ActorForecast& a : p.actors) {
    EXPECT_EQ(a.status.ok(), a.roi_nodes > 0) << a.track_index;  // 0 for the fallback.
    per_actor_nodes += a.roi_nodes;
  }
  EXPECT_LE(per_actor_nodes, p.roi_nodes);  // Context actors' RoIs are stacked too.
  for (const ActorForecast& a : p.actors) {
    ASSERT_FALSE(a.modes.empty()) << a.track_index;
    double sum = 0;
    for (const ModeForecast& m : a.modes) {
      ASSERT_EQ(m.positions.size(), 30u);
      for (const Vec2& q : m.positions) EXPECT_TRUE(std::isfinite(q.x()) && std::isfinite(q.y()));
      EXPECT_GE(m.probability, 0.0);
      sum += m.probability;
    }
    EXPECT_NEAR(sum, 1.0, 1e-9);
    for (size_t i = 1; i < a.modes.size(); ++i) {
      EXPECT_GE(a.modes[i - 1].probability, a.modes[i].probability);
    }
  }
  // Map-based actors get K modes whose goals are at least goal_dedup_m apart
  // when the RoI allows it.
  const ActorForecast& east = p.actors[0];
  EXPECT_TRUE(east.status.ok()) << east.status;
  EXPECT_EQ(east.modes.size(), 6u);
  EXPECT_TRUE(p.actors[4].status.ok()) << "seen once, on the map: " << p.actors[4].status;
  // Off the map: a kinematic forecast with the reason.
  const ActorForecast& far = p.actors[3];
  EXPECT_EQ(far.status.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(far.status.message(), HasSubstr("off map"));
  ASSERT_EQ(far.modes.size(), 1u);
  EXPECT_NEAR(far.modes[0].positions.back().x(), 106.0, 1e-6);  // 2 m/s east for 3 s.
  EXPECT_NEAR(far.modes[0].positions.back().y(), 103.0, 1e-6);
  EXPECT_GE(p.timings.network_ms, 0.0);
  EXPECT_GT(p.timings.total_ms(), 0.0);
}

TEST_F(EngineTest, InvariantToARigidMotionOfTheScene) {
  const RigidMotion moved{2.1, 4300.0, -1700.0};
  const ScenePrediction a = PredictMoved(engine_, {}, "engine_rigid_a");
  const ScenePrediction b = PredictMoved(engine_, moved, "engine_rigid_b");
  ASSERT_EQ(a.actors.size(), b.actors.size());
  for (size_t i = 0; i < a.actors.size(); ++i) {
    ASSERT_EQ(a.actors[i].modes.size(), b.actors[i].modes.size()) << i;
    for (size_t m = 0; m < a.actors[i].modes.size(); ++m) {
      const ModeForecast& ma = a.actors[i].modes[m];
      const ModeForecast& mb = b.actors[i].modes[m];
      EXPECT_NEAR(ma.probability, mb.probability, 1e-4);
      for (size_t k = 0; k < ma.positions.size(); ++k) {
        const mapdb::Point2 back = moved.Invert(mb.positions[k].x(), mb.positions[k].y());
        EXPECT_NEAR(back.x, ma.positions[k].x(), 2e-3) << "actor " << i << " mode " << m << " step " << k;
        EXPECT_NEAR(back.y, ma.positions[k].y(), 2e-3) << "actor " << i << " mode " << m << " step " << k;
      }
    }
  }
}

TEST_F(EngineTest, DeterministicAndThreadSafe) {
  auto store = lanercnn::testing::StoreWithMovedMap({}, "engine_determinism");
  const input::Window w = lanercnn::testing::MovedScene({});
  const std::vector<int32_t> targets = AllTargets(w);
  auto region = store->LoadRegion("m", SceneRegion(w, targets, engine_.config()));
  ASSERT_TRUE(region.ok()) << region.status();
  auto first = engine_.Predict(w, *region, targets);
  ASSERT_TRUE(first.ok()) << first.status();
  std::vector<absl::StatusOr<ScenePrediction>> concurrent(4, absl::UnknownError("not run"));
  std::vector<std::thread> threads;
  for (auto& slot : concurrent) {
    threads.emplace_back([&, s = &slot] { *s = engine_.Predict(w, *region, targets); });
  }
  for (auto& t : threads) t.join();
  for (const auto& c : concurrent) {
    ASSERT_TRUE(c.ok()) << c.status();
    for (size_t i = 0; i < first->actors.size(); ++i) {
      for (size_t m = 0; m < first->actors[i].modes.size(); ++m) {
        EXPECT_EQ(first->actors[i].modes[m].positions, c->actors[i].modes[m].positions);
        EXPECT_EQ(first->actors[i].modes[m].probability, c->actors[i].modes[m].probability);
      }
    }
  }
}

TEST_F(EngineTest, WeightsRoundTripThroughSafetensors) {
  const auto dir = lanercnn::testing::MakeTempDir("engine_roundtrip");
  const std::string path = (dir / "w.safetensors").string();
  NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 7);
  SafetensorsWriter writer;
  ASSERT_TRUE(w.AddTo(writer).ok());
  ASSERT_TRUE(writer.Write(path).ok());
  auto loaded = Engine::Load(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  const ScenePrediction a = PredictMoved(engine_, {}, "engine_roundtrip_a");
  const ScenePrediction b = PredictMoved(*loaded, {}, "engine_roundtrip_b");
  for (size_t i = 0; i < a.actors.size(); ++i) {
    for (size_t m = 0; m < a.actors[i].modes.size(); ++m) {
      EXPECT_EQ(a.actors[i].modes[m].positions, b.actors[i].modes[m].positions);
    }
  }
}

TEST_F(EngineTest, RefusesWeightsThatDoNotMatchTheirConfig) {
  const auto dir = lanercnn::testing::MakeTempDir("engine_mismatch");
  const std::string path = (dir / "w.safetensors").string();
  NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 7);
  SafetensorsWriter writer;
  ASSERT_TRUE(w.AddTo(writer).ok());
  ModelConfig other;
  other.channels = 32;  // The config now disagrees with every tensor.
  writer.SetConfigJson(other.ToJson());
  ASSERT_TRUE(writer.Write(path).ok());
  auto loaded = Engine::Load(path);
  ASSERT_FALSE(loaded.ok());
  EXPECT_EQ(loaded.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(loaded.status().message(), HasSubstr("input.fc1.weight"));

  SafetensorsWriter no_config;
  ASSERT_TRUE(no_config.AddVector("x", Eigen::VectorXf::Zero(3)).ok());
  ASSERT_TRUE(no_config.Write(path).ok());
  EXPECT_FALSE(Engine::Load(path).ok());
}

TEST(ModelConfigTest, JsonRoundTripAndStrictParsing) {
  ModelConfig c;
  c.channels = 32;
  c.use_interactor = false;
  c.goal_dedup_m = 1.5;
  auto back = ModelConfig::FromJson(c.ToJson());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->ToJson(), c.ToJson());
  EXPECT_THAT(ModelConfig::FromJson(R"({"chanels": 64})").status().message(),
              HasSubstr("unknown key \"chanels\""));
  EXPECT_THAT(ModelConfig::FromJson(R"({"channels": "64"})").status().message(),
              HasSubstr("\"channels\" must be an integer"));
  EXPECT_THAT(ModelConfig::FromJson(R"({"num_scales": 9})").status().message(),
              HasSubstr("outside"));
  EXPECT_FALSE(ModelConfig::FromJson("[1]").ok());
  // A weights file written before the goal-NMS and stay keys decodes with
  // today's defaults for them (they are not learned).
  auto old = ModelConfig::FromJson(R"({"goal_dedup_m": 2.0, "num_modes": 6})");
  ASSERT_TRUE(old.ok()) << old.status();
  EXPECT_EQ(old->goal_nms_across_m, ModelConfig{}.goal_nms_across_m);
  EXPECT_EQ(old->goal_nms_along_m, ModelConfig{}.goal_nms_along_m);
  EXPECT_EQ(old->goal_nms_along_fast_m, ModelConfig{}.goal_nms_along_fast_m);
  EXPECT_EQ(old->stay_speed_mps, ModelConfig{}.stay_speed_mps);
  EXPECT_EQ(old->stay_radius_m, ModelConfig{}.stay_radius_m);
  EXPECT_EQ(CnnLengths(19), (std::vector<int>{19, 10, 5, 3}));
  EXPECT_EQ(CnnLengths(30), (std::vector<int>{30, 15, 8, 4}));
}

TEST(ModelConfigTest, AblationsDropTheirTensors) {
  ModelConfig full;
  ModelConfig bare;
  bare.use_shortcut = false;
  bare.use_interactor = false;
  bare.use_refinement = false;
  auto names = [](const ModelConfig& c) {
    std::vector<std::string> n;
    for (const TensorSpec& s : ExpectedTensors(c)) n.push_back(s.name);
    return n;
  };
  const auto all = names(full);
  const auto few = names(bare);
  EXPECT_THAT(all, ::testing::Contains("encoder.block0.shortcut.pool.a.fc1.weight"));
  EXPECT_THAT(all, ::testing::Contains("interactor.conv3.fuse.weight"));
  EXPECT_THAT(all, ::testing::Contains("refine.head.fc2.bias"));
  for (const std::string& n : few) {
    EXPECT_THAT(n, ::testing::Not(HasSubstr("shortcut")));
    EXPECT_THAT(n, ::testing::Not(HasSubstr("interactor")));
    EXPECT_THAT(n, ::testing::Not(HasSubstr("refine")));
  }
  // The refinement-free engine still forecasts.
  Engine engine(NetworkWeights::Random(bare, 3));
  const ScenePrediction p = PredictMoved(engine, {}, "engine_ablation");
  EXPECT_EQ(p.actors[0].modes.size(), 6u);
}

}  // namespace
}  // namespace lanercnn::model
