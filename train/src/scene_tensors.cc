#include "lanercnn/train/scene_tensors.h"

#include <cstring>
#include <vector>

#include "absl/strings/str_format.h"

namespace lanercnn::train {
namespace {

torch::Tensor Int64Tensor(const std::vector<int64_t>& v) {
  return torch::from_blob(const_cast<int64_t*>(v.data()), {static_cast<int64_t>(v.size())},
                          torch::kInt64)
      .clone();
}

// Accumulates the fused relation indices of several graphs.
struct RelationBuilder {
  int64_t num_nodes = 0;
  int64_t num_relations = 0;
  std::vector<int64_t> slot, source;

  void Add(const model::GraphRelations& g, int64_t offset) {
    const auto r = static_cast<int64_t>(g.relations.size());
    for (int64_t k = 0; k < r; ++k) {
      const mapdb::NodeEdges& e = g.relations[k];
      for (size_t i = 0; i < e.size(); ++i) {
        slot.push_back((offset + e.u[i]) * r + k);
        source.push_back(offset + e.v[i]);
      }
    }
  }
  RelationTensors Finish() const {
    return {num_nodes, num_relations, Int64Tensor(slot), Int64Tensor(source)};
  }
};

struct PoolBuilder {
  int64_t num_targets = 0;
  std::vector<int64_t> target, source;
  std::vector<float> pose;

  void Add(const model::PoolPairs& p, int64_t target_offset, int64_t source_offset) {
    for (size_t i = 0; i < p.size(); ++i) {
      target.push_back(target_offset + p.target[i]);
      source.push_back(source_offset + p.source[i]);
    }
    const float* data = p.pose.data();
    pose.insert(pose.end(), data, data + p.size() * model::kPoseDim);
  }
  PoolTensors Finish() const {
    const auto n = static_cast<int64_t>(target.size());
    torch::Tensor pose_tensor =
        torch::from_blob(const_cast<float*>(pose.data()), {n, model::kPoseDim}, torch::kFloat32)
            .clone();
    return {num_targets, Int64Tensor(target), Int64Tensor(source), pose_tensor};
  }
};

}  // namespace

PoolTensors ToPoolTensors(const model::PoolPairs& pairs) {
  PoolBuilder b;
  b.num_targets = pairs.num_targets;
  b.Add(pairs, 0, 0);
  return b.Finish();
}

absl::StatusOr<SceneTensors> StackScenes(std::span<const model::SceneInput* const> scenes,
                                         StackOffsets* offsets) {
  if (scenes.empty()) return absl::InvalidArgumentError("StackScenes: no scenes");
  const model::ModelConfig& c = scenes.front()->config;
  const int64_t dim = c.node_feature_dim();
  const int64_t pv = c.past_vectors();
  const int64_t r = c.num_relations();
  StackOffsets local;
  StackOffsets& off = offsets != nullptr ? *offsets : local;
  off = {};
  int64_t nodes = 0, actors = 0, global = 0;
  for (const model::SceneInput* s : scenes) {
    if (s->node_features.cols() != dim || s->config.past_vectors() != pv ||
        static_cast<int64_t>(s->roi_graph.relations.size()) != r ||
        static_cast<int64_t>(s->global_graph.relations.size()) != r) {
      return absl::InvalidArgumentError(
          "StackScenes: scenes were encoded with different model configs");
    }
    off.node_offset.push_back(nodes);
    off.actor_offset.push_back(actors);
    off.global_offset.push_back(global);
    nodes += s->num_nodes();
    actors += static_cast<int64_t>(s->actors.size());
    global += static_cast<int64_t>(s->global_nodes.size());
  }

  SceneTensors t;
  t.num_nodes = nodes;
  t.num_actors = actors;
  t.past_vectors = pv;
  t.num_global = global;
  t.node_features = torch::empty({nodes, dim}, torch::kFloat32);
  std::vector<int64_t> node_actor(static_cast<size_t>(nodes));
  std::vector<float> valid(static_cast<size_t>(actors * pv));
  RelationBuilder roi{nodes, r, {}, {}}, glob{global, r, {}, {}};
  PoolBuilder shortcut, gather, scatter;
  shortcut.num_targets = actors * pv;
  gather.num_targets = global;
  scatter.num_targets = nodes;
  for (size_t k = 0; k < scenes.size(); ++k) {
    const model::SceneInput& s = *scenes[k];
    const int64_t n0 = off.node_offset[k], a0 = off.actor_offset[k], g0 = off.global_offset[k];
    if (s.num_nodes() > 0) {
      std::memcpy(t.node_features.data_ptr<float>() + n0 * dim, s.node_features.data(),
                  sizeof(float) * static_cast<size_t>(s.num_nodes() * dim));
    }
    for (size_t a = 0; a < s.actors.size(); ++a) {
      const model::EncodedActor& ea = s.actors[a];
      for (int32_t i = 0; i < ea.num_nodes; ++i) node_actor[n0 + ea.first_node + i] = a0 + a;
    }
    for (size_t i = 0; i < s.shortcut_valid.size(); ++i) {
      valid[a0 * pv + i] = s.shortcut_valid[i] ? 1.f : 0.f;
    }
    roi.Add(s.roi_graph, n0);
    glob.Add(s.global_graph, g0);
    shortcut.Add(s.shortcut_pairs, a0 * pv, n0);
    gather.Add(s.gather_pairs, g0, n0);
    scatter.Add(s.scatter_pairs, n0, g0);
  }
  t.node_actor = Int64Tensor(node_actor);
  t.shortcut_valid =
      torch::from_blob(valid.data(), {actors * pv, 1}, torch::kFloat32).clone();
  t.roi_graph = roi.Finish();
  t.global_graph = glob.Finish();
  t.shortcut = shortcut.Finish();
  t.gather = gather.Finish();
  t.scatter = scatter.Finish();
  return t;
}

}  // namespace lanercnn::train
