// SceneTensors: a SceneInput (or several stacked) as the libtorch tensors the
// twin network consumes.
//
// Promises: the tensors hold exactly the SceneInput's numbers (features,
// relation edges, LanePool pairs and poses, shortcut validity), converted once,
// so the libtorch forward pass does the same arithmetic as the Eigen engine on
// the same input. Several SceneInputs stack block-diagonally, the same rule
// EncodeScene uses for the RoIs of one scene: nodes, actors and global nodes of
// scene k follow those of scenes 0..k-1, every index is shifted accordingly,
// and no edge or pair crosses two scenes. A forward pass over a stack is
// therefore the forward pass over each scene (a batch of windows).
//
// Relations are fused for one index_add_ per LaneConv: edge (u <- v) of
// relation r writes row u * R + r of an (N * R) x C aggregate, which viewed as
// N x (R * C) is [A_1 F, ..., A_R F] (the engine's column order).
#ifndef LANERCNN_TRAIN_SCENE_TENSORS_H_
#define LANERCNN_TRAIN_SCENE_TENSORS_H_

#include <cstdint>
#include <span>
#include <vector>

#include <torch/types.h>

#include "absl/status/statusor.h"

#include "lanercnn/model/layers.h"
#include "lanercnn/model/scene_input.h"

namespace lanercnn::train {

struct RelationTensors {
  int64_t num_nodes = 0;
  int64_t num_relations = 0;
  torch::Tensor slot;    // int64 [E]: u * num_relations + r.
  torch::Tensor source;  // int64 [E]: v.
};

struct PoolTensors {
  int64_t num_targets = 0;
  torch::Tensor target;  // int64 [P].
  torch::Tensor source;  // int64 [P].
  torch::Tensor pose;    // float [P, kPoseDim].
};

struct SceneTensors {
  int64_t num_nodes = 0;
  int64_t num_actors = 0;
  int64_t past_vectors = 0;
  torch::Tensor node_features;   // float [N, D].
  torch::Tensor node_actor;      // int64 [N]: the (stacked) actor of each node.
  RelationTensors roi_graph;
  PoolTensors shortcut;          // Targets a * past_vectors + t.
  torch::Tensor shortcut_valid;  // float [A * past_vectors, 1]: 1 valid, 0 not.
  int64_t num_global = 0;
  RelationTensors global_graph;
  PoolTensors gather;            // Global node <- stacked node.
  PoolTensors scatter;           // Stacked node <- global node.
};

// Offsets of each scene of a stack: scene k's node i is stacked node
// node_offset[k] + i, its actor a is stacked actor actor_offset[k] + a.
struct StackOffsets {
  std::vector<int64_t> node_offset;
  std::vector<int64_t> actor_offset;
  std::vector<int64_t> global_offset;
};

// Every scene must share num_relations, past_vectors and the feature width
// (one ModelConfig); InvalidArgument otherwise.
absl::StatusOr<SceneTensors> StackScenes(std::span<const model::SceneInput* const> scenes,
                                         StackOffsets* offsets = nullptr);

// One PoolPairs (e.g. refinement pairs) as tensors.
PoolTensors ToPoolTensors(const model::PoolPairs& pairs);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SCENE_TENSORS_H_
