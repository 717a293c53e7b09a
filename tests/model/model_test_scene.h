// Scenes for the network / engine tests: a small scene on the hand-made test
// map, with the map and the actors moved together by a rigid motion; and
// synthetic SceneInputs of any size for the network's gradient checks.
#ifndef LANERCNN_TESTS_MODEL_MODEL_TEST_SCENE_H_
#define LANERCNN_TESTS_MODEL_MODEL_TEST_SCENE_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "lanercnn/input/window.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/model/model_config.h"
#include "lanercnn/model/scene_input.h"
#include "mapdb/test_maps.h"
#include "test_support.h"

namespace lanercnn::testing {

struct RigidMotion {
  double angle = 0.0;
  double tx = 0.0;
  double ty = 0.0;
  mapdb::Point2 Apply(double x, double y) const {
    const double c = std::cos(angle), s = std::sin(angle);
    return {c * x - s * y + tx, s * x + c * y + ty};
  }
  mapdb::Point2 Invert(double x, double y) const {
    const double c = std::cos(angle), s = std::sin(angle);
    const double dx = x - tx, dy = y - ty;
    return {c * dx + s * dy, -s * dx + c * dy};
  }
};

inline mapdb::LaneGraph MovedSmallGraph(const RigidMotion& m) {
  mapdb::LaneGraph g = MakeSmallGraph();
  for (mapdb::Lane& lane : g.lanes) {
    for (mapdb::Point2& p : lane.centerline) p = m.Apply(p.x, p.y);
  }
  return g;
}

// Four actors: "east" on lane a at 5 m/s, "left" on lane c at 3 m/s, "west"
// on lane d at 4 m/s (no recorded heading), "far" 100 m off the map, and
// "once" seen only at the present step on lane b. Steps: 20 past + 30 future.
inline input::Window MovedScene(const RigidMotion& m) {
  input::Window w;
  w.id = "scene@1.9";
  w.map_id = "m";
  w.past_steps = 20;
  w.future_steps = 30;
  w.dt = 0.1;
  auto add = [&](const char* id, double x0, double y0, double vx, double vy, bool heading,
                 int first_valid) {
    input::WindowTrack t;
    t.id = id;
    t.type = input::ActorType::kVehicle;
    t.steps.resize(50);
    for (int i = first_valid; i < 20; ++i) {
      const double tt = (i - 19) * 0.1;
      const mapdb::Point2 p = m.Apply(x0 + vx * tt, y0 + vy * tt);
      t.steps[i].valid = true;
      t.steps[i].x = p.x;
      t.steps[i].y = p.y;
      if (heading) t.steps[i].heading = std::atan2(vy, vx) + m.angle;
    }
    w.tracks.push_back(t);
  };
  add("east", 6.0, 0.2, 5.0, 0.0, true, 0);
  add("left", 8.0, 3.4, 3.0, 0.0, true, 5);
  add("west", 12.0, 7.1, -4.0, 0.0, false, 0);
  add("far", 100.0, 100.0, 2.0, 1.0, true, 0);
  add("once", 14.0, 0.1, 0.0, 0.0, false, 19);
  w.target_indices = {0, 1, 2, 3, 4};
  return w;
}

inline std::unique_ptr<mapdb::MapStore> StoreWithMovedMap(const RigidMotion& m,
                                                         const std::string& test_name) {
  const auto dir = MakeTempDir(test_name);
  auto store = mapdb::MapStore::Open((dir / "m.db").string());
  EXPECT_TRUE(store.ok()) << store.status();
  mapdb::IngestRequest req;
  req.map_id = "m";
  req.source_name = "m";
  EXPECT_TRUE((*store)->Ingest(req, MovedSmallGraph(m)).ok());
  return std::move(*store);
}

// Pairs for `targets` targets in target order (as BuildPoolPairs orders
// them), 0 to `max_per_target` each, sources drawn by `pick` (which returns
// -1 when a target has none to draw from); random poses.
template <typename Pick>
model::PoolPairs RandomPoolPairs(int32_t targets, int max_per_target, std::mt19937& rng,
                                 Pick&& pick) {
  model::PoolPairs p;
  p.num_targets = targets;
  std::uniform_int_distribution<int> count(0, max_per_target);
  for (int32_t t = 0; t < targets; ++t) {
    for (int k = count(rng); k > 0; --k) {
      const int32_t s = pick(t);
      if (s < 0) break;
      p.target.push_back(t);
      p.source.push_back(s);
    }
  }
  std::normal_distribution<float> normal;
  p.pose.resize(static_cast<Eigen::Index>(p.size()), model::kPoseDim);
  for (Eigen::Index i = 0; i < p.pose.size(); ++i) p.pose.data()[i] = normal(rng);
  return p;
}

// A synthetic SceneInput: one actor per entry of `roi_sizes` (0 = an actor
// without a LaneRoI node), random node features, random edges of every
// relation inside each RoI and on a global graph of about half as many nodes,
// shortcut pairs from each actor's own nodes (some past vectors invalid), and
// gather / scatter pairs. It has the shapes and index invariants EncodeScene
// gives, none of the geometry, and costs nothing to build at any size.
inline model::SceneInput RandomSceneInput(const model::ModelConfig& config,
                                          const std::vector<int>& roi_sizes, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  model::SceneInput in;
  in.config = config;
  int32_t total = 0;
  for (size_t a = 0; a < roi_sizes.size(); ++a) {
    model::EncodedActor actor;
    actor.track_index = static_cast<int32_t>(a);
    actor.first_node = total;
    actor.num_nodes = roi_sizes[a];
    total += roi_sizes[a];
    in.actors.push_back(actor);
  }
  in.node_features.resize(total, config.node_feature_dim());
  for (Eigen::Index i = 0; i < in.node_features.size(); ++i) {
    in.node_features.data()[i] = normal(rng);
  }
  in.node_geometry.resize(static_cast<size_t>(total));
  const int32_t globals = total == 0 ? 0 : std::max(1, total / 2);
  std::uniform_int_distribution<int32_t> pick_global(0, std::max(globals - 1, 0));
  for (int32_t i = 0; i < total; ++i) in.node_region_index.push_back(pick_global(rng));
  in.global_nodes.resize(static_cast<size_t>(globals));
  std::iota(in.global_nodes.begin(), in.global_nodes.end(), 0);

  // About 0.7 edges per node and relation, as the dilated relations of a lane graph give.
  auto add_edges = [&](int32_t first, int32_t n, model::GraphRelations& g) {
    if (n == 0) return;
    std::uniform_int_distribution<int32_t> pick(first, first + n - 1);
    for (mapdb::NodeEdges& e : g.relations) {
      for (int32_t i = 0; i < n; ++i) {
        if (unit(rng) > 0.7) continue;
        e.u.push_back(pick(rng));
        e.v.push_back(pick(rng));
      }
    }
  };
  in.roi_graph.num_nodes = total;
  in.roi_graph.relations.resize(config.num_relations());
  for (const model::EncodedActor& a : in.actors) add_edges(a.first_node, a.num_nodes, in.roi_graph);
  in.global_graph.num_nodes = globals;
  in.global_graph.relations.resize(config.num_relations());
  add_edges(0, globals, in.global_graph);

  const int pv = config.past_vectors();
  in.shortcut_pairs =
      RandomPoolPairs(static_cast<int32_t>(in.actors.size()) * pv, 3, rng, [&](int32_t t) {
        const model::EncodedActor& a = in.actors[t / pv];
        if (a.num_nodes == 0) return int32_t{-1};
        return a.first_node + std::uniform_int_distribution<int32_t>(0, a.num_nodes - 1)(rng);
      });
  for (int32_t t = 0; t < in.shortcut_pairs.num_targets; ++t) {
    in.shortcut_valid.push_back(unit(rng) < 0.85 ? 1 : 0);
  }
  std::uniform_int_distribution<int32_t> pick_stacked(0, std::max(total - 1, 0));
  in.gather_pairs = RandomPoolPairs(globals, 3, rng, [&](int32_t) { return pick_stacked(rng); });
  in.scatter_pairs = RandomPoolPairs(total, 3, rng, [&](int32_t) { return pick_global(rng); });
  return in;
}

// Refinement pairs for `items` proposals on `in`: each of the future_steps
// waypoint vectors of a proposal pools from up to 3 random stacked nodes.
inline model::PoolPairs RandomRefinePairs(const model::SceneInput& in, int items, uint32_t seed) {
  std::mt19937 rng(seed);
  const int32_t nodes = in.num_nodes();
  std::uniform_int_distribution<int32_t> pick(0, std::max(nodes - 1, 0));
  return RandomPoolPairs(items * in.config.future_steps, 3, rng,
                         [&](int32_t) { return nodes == 0 ? int32_t{-1} : pick(rng); });
}

}  // namespace lanercnn::testing

#endif  // LANERCNN_TESTS_MODEL_MODEL_TEST_SCENE_H_
