#include "lanercnn/model/scene_input.h"

#include <cmath>
#include <set>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/model/geometry.h"
#include "model/model_test_scene.h"

namespace lanercnn::model {
namespace {

using lanercnn::testing::RigidMotion;

struct Encoded {
  std::unique_ptr<mapdb::MapStore> store;
  std::unique_ptr<mapdb::RegionGraph> region;
  input::Window window;
  SceneInput input;
};

Encoded EncodeMoved(const RigidMotion& m, const char* name, const ModelConfig& config = {}) {
  Encoded e;
  e.store = lanercnn::testing::StoreWithMovedMap(m, name);
  e.window = lanercnn::testing::MovedScene(m);
  std::vector<int32_t> tracks = {0, 1, 2, 3, 4};
  auto region = e.store->LoadRegion("m", SceneRegion(e.window, tracks, config));
  EXPECT_TRUE(region.ok()) << region.status();
  e.region = std::make_unique<mapdb::RegionGraph>(std::move(*region));
  auto input = EncodeScene(*e.region, e.window, tracks, config);
  EXPECT_TRUE(input.ok()) << input.status();
  e.input = std::move(*input);
  return e;
}

float MaxAbsDiff(const RowMatrix& a, const RowMatrix& b) {
  EXPECT_EQ(a.rows(), b.rows());
  EXPECT_EQ(a.cols(), b.cols());
  if (a.size() == 0 || a.rows() != b.rows() || a.cols() != b.cols()) return 0.f;
  return (a - b).cwiseAbs().maxCoeff();
}

TEST(SceneInputTest, StacksRoisBlockDiagonally) {
  const Encoded e = EncodeMoved({}, "scene_input_stack");
  const SceneInput& in = e.input;
  ASSERT_EQ(in.actors.size(), 4u);
  ASSERT_EQ(in.skipped.size(), 1u);
  EXPECT_EQ(in.skipped[0].track_index, 3);
  EXPECT_EQ(in.skipped[0].reason.code(), absl::StatusCode::kNotFound);
  int32_t next = 0;
  std::vector<int> owner(in.num_nodes(), -1);
  for (size_t a = 0; a < in.actors.size(); ++a) {
    EXPECT_EQ(in.actors[a].first_node, next);
    for (int32_t k = 0; k < in.actors[a].num_nodes; ++k) owner[next + k] = static_cast<int>(a);
    next += in.actors[a].num_nodes;
  }
  EXPECT_EQ(next, in.num_nodes());
  EXPECT_EQ(in.node_features.rows(), in.num_nodes());
  EXPECT_EQ(in.node_features.cols(), ModelConfig{}.node_feature_dim());
  ASSERT_EQ(static_cast<int>(in.roi_graph.relations.size()), ModelConfig{}.num_relations());
  size_t edges = 0;
  for (const mapdb::NodeEdges& r : in.roi_graph.relations) {
    for (size_t i = 0; i < r.size(); ++i) {
      EXPECT_EQ(owner[r.u[i]], owner[r.v[i]]) << "an edge crosses two LaneRoIs";
    }
    edges += r.size();
  }
  EXPECT_GT(edges, 0u);
  // Shortcut pairs stay inside their actor and within the radius.
  const int pv = ModelConfig{}.past_vectors();
  for (size_t p = 0; p < in.shortcut_pairs.size(); ++p) {
    EXPECT_EQ(owner[in.shortcut_pairs.source[p]], in.shortcut_pairs.target[p] / pv);
    EXPECT_LT(std::hypot(in.shortcut_pairs.pose(p, 0), in.shortcut_pairs.pose(p, 1)), 3.0);
  }
  // "left" is observed from step 5 on: its first 5 displacements are invalid.
  for (int d = 0; d < pv; ++d) EXPECT_EQ(in.shortcut_valid[1 * pv + d], d >= 5 ? 1 : 0) << d;
  // The global graph holds every RoI node once.
  std::set<int32_t> region_nodes(in.node_region_index.begin(), in.node_region_index.end());
  EXPECT_EQ(in.global_nodes.size(), region_nodes.size());
  EXPECT_LT(in.global_nodes.size(), static_cast<size_t>(in.num_nodes())) << "the RoIs overlap";
}

TEST(SceneInputTest, AShorterPastEncodesAsItsOldestStepsUnobserved) {
  const Encoded full = EncodeMoved({}, "scene_input_short_past");
  const input::Window short_window = input::WithPastSteps(full.window, 8);
  const std::vector<int32_t> tracks = {0, 1, 2, 3, 4};
  const ModelConfig config;
  auto from_short = EncodeScene(*full.region, short_window, tracks, config);
  ASSERT_TRUE(from_short.ok()) << from_short.status();
  auto from_padded =
      EncodeScene(*full.region, input::WithPastSteps(short_window, config.past_steps), tracks, config);
  ASSERT_TRUE(from_padded.ok()) << from_padded.status();
  ASSERT_EQ(from_short->actors.size(), from_padded->actors.size());
  EXPECT_EQ(MaxAbsDiff(from_short->node_features, from_padded->node_features), 0.f);
  EXPECT_EQ(from_short->shortcut_valid, from_padded->shortcut_valid);
  // 8 past steps give 7 displacements: the model's oldest pv - 7 are unobserved.
  const int pv = config.past_vectors();
  for (int d = 0; d < pv; ++d) EXPECT_EQ(from_short->shortcut_valid[d], d >= pv - 7 ? 1 : 0) << d;
}

TEST(SceneInputTest, PoolPairsMatchABruteForceSearch) {
  std::vector<PoolVector> targets, sources;
  for (int i = 0; i < 40; ++i) targets.push_back({0.37 * i - 5.0, std::sin(i) * 3.0, 0.1 * i, 1.0});
  for (int i = 0; i < 90; ++i) sources.push_back({0.21 * i - 9.0, std::cos(0.7 * i) * 4.0, -0.05 * i, 1.0});
  const PoolPairs pairs = BuildPoolPairs(targets, sources, 2.0);
  std::vector<std::pair<int32_t, int32_t>> expected;
  for (int32_t t = 0; t < 40; ++t) {
    for (int32_t s = 0; s < 90; ++s) {
      if (std::hypot(sources[s].x - targets[t].x, sources[s].y - targets[t].y) < 2.0) {
        expected.emplace_back(t, s);
      }
    }
  }
  ASSERT_EQ(pairs.size(), expected.size());
  for (size_t p = 0; p < pairs.size(); ++p) {
    EXPECT_EQ(pairs.target[p], expected[p].first);
    EXPECT_EQ(pairs.source[p], expected[p].second);
    // The pose: source centre in the target's frame, heading difference, target length.
    const PoolVector& t = targets[pairs.target[p]];
    const PoolVector& s = sources[pairs.source[p]];
    const double c = std::cos(t.heading), sn = std::sin(t.heading);
    EXPECT_NEAR(pairs.pose(p, 0), c * (s.x - t.x) + sn * (s.y - t.y), 1e-5);
    EXPECT_NEAR(pairs.pose(p, 1), -sn * (s.x - t.x) + c * (s.y - t.y), 1e-5);
    EXPECT_NEAR(pairs.pose(p, 2), std::cos(s.heading - t.heading), 1e-6);
    EXPECT_NEAR(pairs.pose(p, 3), std::sin(s.heading - t.heading), 1e-6);
    EXPECT_EQ(pairs.pose(p, 4), 1.f);
  }
}

TEST(SceneInputTest, InvariantToARigidMotionOfTheScene) {
  const Encoded a = EncodeMoved({}, "scene_input_rigid_a");
  const Encoded b = EncodeMoved({2.1, 4300.0, -1700.0}, "scene_input_rigid_b");
  for (size_t i = 0; i < a.input.actors.size(); ++i) {
    EXPECT_EQ(a.input.actors[i].roi.nodes, b.input.actors[i].roi.nodes) << "actor " << i;
    // "once" has no heading of its own and takes its lane's, which turns too.
    EXPECT_NEAR(WrapAngle(b.input.actors[i].frame.heading - a.input.actors[i].frame.heading - 2.1),
                0.0, 1e-9)
        << "actor " << i;
  }
  ASSERT_EQ(a.input.num_nodes(), b.input.num_nodes());
  EXPECT_LT(MaxAbsDiff(a.input.node_features, b.input.node_features), 1e-4f);
  ASSERT_EQ(a.input.shortcut_pairs.source, b.input.shortcut_pairs.source);
  EXPECT_LT(MaxAbsDiff(a.input.shortcut_pairs.pose, b.input.shortcut_pairs.pose), 1e-4f);
  ASSERT_EQ(a.input.gather_pairs.size(), b.input.gather_pairs.size());
  EXPECT_LT(MaxAbsDiff(a.input.gather_pairs.pose, b.input.gather_pairs.pose), 1e-4f);
  EXPECT_LT(MaxAbsDiff(a.input.scatter_pairs.pose, b.input.scatter_pairs.pose), 1e-4f);
  for (size_t r = 0; r < a.input.roi_graph.relations.size(); ++r) {
    EXPECT_EQ(a.input.roi_graph.relations[r].u, b.input.roi_graph.relations[r].u);
    EXPECT_EQ(a.input.roi_graph.relations[r].v, b.input.roi_graph.relations[r].v);
  }
  for (size_t i = 0; i < a.input.actors.size(); ++i) {
    EXPECT_NEAR(a.input.actors[i].speed_mps, b.input.actors[i].speed_mps, 1e-6);
  }
}

TEST(SceneInputTest, SpeedFromVelocityOrPositions) {
  input::Window w = lanercnn::testing::MovedScene({});
  EXPECT_NEAR(EstimatePresentSpeed(w, w.tracks[0]), 5.0, 1e-9);
  EXPECT_NEAR(EstimatePresentSpeed(w, w.tracks[2]), 4.0, 1e-9);
  EXPECT_EQ(EstimatePresentSpeed(w, w.tracks[4]), 0.0) << "seen once";
  w.tracks[0].steps[19].vx = 3.0;
  w.tracks[0].steps[19].vy = 4.0;
  EXPECT_NEAR(EstimatePresentSpeed(w, w.tracks[0]), 5.0, 1e-12);
  w.tracks[0].steps[19].vx = 0.0;
  EXPECT_NEAR(EstimatePresentSpeed(w, w.tracks[0]), 4.0, 1e-12) << "recorded velocity wins";
}

}  // namespace
}  // namespace lanercnn::model
