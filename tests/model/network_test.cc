#include "lanercnn/model/network.h"

#include <cmath>

#include "gtest/gtest.h"
#include "lanercnn/model/scene_input.h"
#include "model/model_test_scene.h"

namespace lanercnn::model {
namespace {

struct Scene {
  std::unique_ptr<mapdb::MapStore> store;
  std::unique_ptr<mapdb::RegionGraph> region;
  scenes::Window window;
};

Scene MakeScene(const char* name) {
  Scene s;
  s.store = lanercnn::testing::StoreWithMovedMap({}, name);
  s.window = lanercnn::testing::MovedScene({});
  const std::vector<int32_t> all = {0, 1, 2, 3, 4};
  auto region = s.store->LoadRegion("m", SceneRegion(s.window, all, ModelConfig{}));
  EXPECT_TRUE(region.ok()) << region.status();
  s.region = std::make_unique<mapdb::RegionGraph>(std::move(*region));
  return s;
}

// Goal logits of each encoded actor, keyed by track index.
std::map<int32_t, Eigen::VectorXf> LogitsByTrack(const NetworkWeights& w, const Scene& s,
                                                 const std::vector<int32_t>& tracks) {
  auto input = EncodeScene(*s.region, s.window, tracks, w.config);
  EXPECT_TRUE(input.ok()) << input.status();
  auto out = NetworkForward(w, *input);
  EXPECT_TRUE(out.ok()) << out.status();
  std::map<int32_t, Eigen::VectorXf> by_track;
  for (const EncodedActor& a : input->actors) {
    by_track[a.track_index] = out->goal_logits.segment(a.first_node, a.num_nodes);
  }
  return by_track;
}

TEST(NetworkTest, StackedRoisAreIndependentWithoutTheInteractor) {
  ModelConfig config;
  config.use_interactor = false;
  const NetworkWeights w = NetworkWeights::Random(config, 21);
  const Scene s = MakeScene("network_independent");
  const auto together = LogitsByTrack(w, s, {0, 1, 2, 4});
  for (int32_t t : {0, 1, 2, 4}) {
    const auto alone = LogitsByTrack(w, s, {t});
    ASSERT_EQ(alone.at(t).size(), together.at(t).size());
    EXPECT_LT((alone.at(t) - together.at(t)).cwiseAbs().maxCoeff(), 1e-5f) << "track " << t;
  }
}

TEST(NetworkTest, TheInteractorCouplesActorsThatShareLanes) {
  const NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 21);
  const Scene s = MakeScene("network_interactor");
  const auto with_left = LogitsByTrack(w, s, {0, 1});
  const auto without_left = LogitsByTrack(w, s, {0});
  // "left" drives on lane c, the left neighbour of "east"'s lane: its RoI
  // overlaps east's, so the interactor carries it into east's embeddings.
  EXPECT_GT((with_left.at(0) - without_left.at(0)).cwiseAbs().maxCoeff(), 1e-3f);
}

TEST(NetworkTest, OutputsDoNotDependOnTrackOrder) {
  const NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 22);
  const Scene s = MakeScene("network_order");
  const auto forward = LogitsByTrack(w, s, {0, 1, 2, 4});
  const auto backward = LogitsByTrack(w, s, {4, 2, 1, 0});
  for (int32_t t : {0, 1, 2, 4}) {
    EXPECT_LT((forward.at(t) - backward.at(t)).cwiseAbs().maxCoeff(), 1e-5f) << "track " << t;
  }
}

TEST(NetworkTest, RejectsInputOfAnotherConfig) {
  const Scene s = MakeScene("network_mismatch");
  ModelConfig small;
  small.past_steps = 10;
  auto input = EncodeScene(*s.region, s.window, std::vector<int32_t>{0}, small);
  ASSERT_TRUE(input.ok()) << input.status();
  const NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 1);
  auto out = NetworkForward(w, *input);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(NetworkTest, FlopCountGrowsWithTheScene) {
  const Scene s = MakeScene("network_flops");
  const ModelConfig c;
  auto one = EncodeScene(*s.region, s.window, std::vector<int32_t>{0}, c);
  auto four = EncodeScene(*s.region, s.window, std::vector<int32_t>{0, 1, 2, 4}, c);
  ASSERT_TRUE(one.ok() && four.ok());
  const int64_t f1 = NetworkFlops(c, *one), f4 = NetworkFlops(c, *four);
  // The fused LaneConv GEMMs alone: 8 RoI layers of 2 N (15 C) C.
  EXPECT_GT(f1, 8LL * 2 * one->num_nodes() * 15 * 64 * 64);
  EXPECT_GT(f4, f1);
}

}  // namespace
}  // namespace lanercnn::model
