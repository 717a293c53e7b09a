// The LaneRCNN network (paper 3.3-3.4, supp C) on a SceneInput.
//
//   input     fc1 -> LN -> ReLU -> fc2 -> LN -> ReLU           (features -> C)
//   encoder   encoder_blocks x [convs_per_block x LaneConv, shortcut]
//   interactor  gather: LanePool of every global node from the stacked RoI
//             nodes within 2 m; interactor_convs x LaneConv on the global
//             graph; scatter: LanePool of every RoI node from the global
//             nodes within 2 m, added to the encoder output (skip)
//   decoder   decoder_blocks x [convs_per_block x LaneConv, shortcut]
//   heads     cls: Mlp2 C -> C -> 1 (goal logit per node)
//             reg: Mlp2 C -> C -> 4 (goal residual per node: along, across
//                  in the node's frame, sin and cos of the goal heading
//                  relative to the node)
//   refine    shortcut over a proposal's waypoint steps, Mlp2 C -> C -> 2T
//             (Frenet residuals ds_1, dd_1, ds_2, ... per waypoint)
// A shortcut adds its actor's embedding to every node of that actor's RoI.
// With the defaults (2 + 2 encoder blocks of 2 convs, 4 interactor convs)
// this is supp C's arrangement: 2 LaneConv + shortcut, 2 LaneConv +
// shortcut, interactor, 4 LaneConv + 2 shortcuts, heads.
//
// NetworkWeights owns every tensor; Parameters() lists them with their
// PyTorch names (the safetensors names) in a fixed order.
#ifndef LANERCNN_MODEL_NETWORK_H_
#define LANERCNN_MODEL_NETWORK_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/model/lane_conv.h"
#include "lanercnn/model/layers.h"
#include "lanercnn/model/model_config.h"
#include "lanercnn/model/safetensors.h"

namespace lanercnn::model {

struct SceneInput;

struct NetworkBlock {
  std::vector<LaneConvWeights> convs;
  ShortcutWeights shortcut;  // Unused (and not listed) without use_shortcut.
};

struct NetworkWeights {
  ModelConfig config;
  Linear input_fc1;
  LayerNormWeights input_norm1;
  Linear input_fc2;
  LayerNormWeights input_norm2;
  std::vector<NetworkBlock> encoder;
  LanePoolWeights gather;
  std::vector<LaneConvWeights> interactor;
  LanePoolWeights scatter;
  std::vector<NetworkBlock> decoder;
  Mlp2 cls_head;
  Mlp2 reg_head;
  ShortcutWeights refine_shortcut;
  Mlp2 refine_head;

  // Zero-filled tensors of the right shapes (LayerNorm gains 1).
  static NetworkWeights Allocate(const ModelConfig& config);
  // Seeded random weights: tests and benchmarks only.
  static NetworkWeights Random(const ModelConfig& config, uint32_t seed);
  // The config from the file's metadata, then every tensor, checked by
  // CheckTensors against ExpectedTensors(config) first.
  static absl::StatusOr<NetworkWeights> FromSafetensors(const SafetensorsFile& file);
  static absl::StatusOr<NetworkWeights> Load(const std::string& path);

  // Every tensor with its name, in ExpectedTensors order. The refs point into
  // this object: do not move it while holding them.
  std::vector<ParamRef> Parameters();
  int64_t NumParameters();
  // Adds every tensor (F32, PyTorch layout) and the config to `writer`.
  absl::Status AddTo(SafetensorsWriter& writer);
};

// Torch layout <-> engine layout for one parameter.
void ReadTorchLayout(const ParamRef& p, const std::vector<float>& torch_values);
std::vector<float> WriteTorchLayout(const ParamRef& p);

struct NetworkOutput {
  RowMatrix node_features;    // Final RoI embeddings, nodes x C.
  Eigen::VectorXf goal_logits;  // Per stacked node.
  RowMatrix goal_residuals;   // nodes x 4 (along, across, sin, cos).
};

// The forward pass up to the heads. InvalidArgument when `input` does not fit
// the weights (feature width, relation count).
absl::StatusOr<NetworkOutput> NetworkForward(const NetworkWeights& w, const SceneInput& input);

// The refinement head for `items` proposals: `pairs` pools each proposal's
// future_steps waypoint vectors (target item * T + k) from `node_features`.
// Returns items x 2T residuals.
RowMatrix RefineForward(const NetworkWeights& w, const RowMatrix& node_features,
                        const PoolPairs& pairs, int items);

// Floating-point operations of NetworkForward on `input` (a multiply-add is
// 2; the matrix products, the relation and pooling sums; LayerNorm, ReLU and
// the heads' last layers are included at one operation per element touched).
// The benchmark divides it by the measured time.
int64_t NetworkFlops(const ModelConfig& config, const SceneInput& input);
// The same for RefineForward on `pairs` over `items` proposals, pooling from
// `num_nodes` stacked nodes.
int64_t RefineFlops(const ModelConfig& config, int64_t num_nodes, const PoolPairs& pairs,
                    int items);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_NETWORK_H_
