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
//
// Training: NetworkForward with a NetworkTape records what NetworkBackward
// needs (the serving bits either way: it is the same code, the tape only
// copies activations out), and NetworkBackward turns the gradients of the
// three outputs into every weight's gradient, added into a holder shaped like
// the weights (ZerosLike). The refinement head has its own pair,
// RefineForward / RefineBackward, whose node-feature gradient is the third
// input of NetworkBackward. Like the layers, the weights, the passes and the
// tapes are templates over the scalar type: NetworkWeights (float) is the
// product's, double is for the gradient checks; the SceneInput stays float
// in both (input data, exact in double). Gradients are the same bits run to
// run and at any thread count.
#ifndef LANERCNN_MODEL_NETWORK_H_
#define LANERCNN_MODEL_NETWORK_H_

#include <concepts>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/model/lane_conv.h"
#include "lanercnn/model/layers.h"
#include "lanercnn/model/model_config.h"
#include "lanercnn/model/safetensors.h"

namespace lanercnn::model {

struct SceneInput;

template <typename T>
struct NetworkBlockT {
  std::vector<LaneConvWeightsT<T>> convs;
  ShortcutWeightsT<T> shortcut;  // Unused (and not listed) without use_shortcut.
};
using NetworkBlock = NetworkBlockT<float>;

template <typename T>
struct NetworkWeightsT {
  ModelConfig config;
  LinearT<T> input_fc1;
  LayerNormWeightsT<T> input_norm1;
  LinearT<T> input_fc2;
  LayerNormWeightsT<T> input_norm2;
  std::vector<NetworkBlockT<T>> encoder;
  LanePoolWeightsT<T> gather;
  std::vector<LaneConvWeightsT<T>> interactor;
  LanePoolWeightsT<T> scatter;
  std::vector<NetworkBlockT<T>> decoder;
  Mlp2T<T> cls_head;
  Mlp2T<T> reg_head;
  ShortcutWeightsT<T> refine_shortcut;
  Mlp2T<T> refine_head;

  // Zero-filled tensors of the right shapes (LayerNorm gains 1).
  static NetworkWeightsT Allocate(const ModelConfig& config);
  // Seeded random weights: tests and benchmarks only. The values are drawn
  // in float, so the double weights of a seed are the float ones widened.
  static NetworkWeightsT Random(const ModelConfig& config, uint32_t seed);
  // The config from the file's metadata, then every tensor, checked by
  // CheckTensors against ExpectedTensors(config) first. The files hold F32.
  // Float weights only (specialised below).
  static absl::StatusOr<NetworkWeightsT> FromSafetensors(const SafetensorsFile& file);
  static absl::StatusOr<NetworkWeightsT> Load(const std::string& path);

  // Every tensor with its name, in ExpectedTensors order. The refs point into
  // this object: do not move it while holding them.
  std::vector<ParamRefT<T>> Parameters();
  int64_t NumParameters();
  // Adds every tensor (F32, PyTorch layout) and the config to `writer`.
  // Float weights only (specialised below).
  absl::Status AddTo(SafetensorsWriter& writer);
};
using NetworkWeights = NetworkWeightsT<float>;

// Checkpoints hold F32, so only float weights load and save; the members have
// no generic definition and a double instantiation does not get them.
template <>
absl::StatusOr<NetworkWeights> NetworkWeights::FromSafetensors(const SafetensorsFile& file);
template <>
absl::StatusOr<NetworkWeights> NetworkWeights::Load(const std::string& path);
template <>
absl::Status NetworkWeights::AddTo(SafetensorsWriter& writer);

// Gradient holder for training: the shapes of `like`, every tensor zero
// (LayerNorm gains too); its Parameters() list the gradients in the order and
// with the names of the weights', which is how an optimiser pairs them.
template <typename T>
NetworkWeightsT<T> ZerosLike(const NetworkWeightsT<T>& like);

// Torch layout <-> engine layout for one parameter.
void ReadTorchLayout(const ParamRef& p, const std::vector<float>& torch_values);
std::vector<float> WriteTorchLayout(const ParamRef& p);

template <typename T>
struct NetworkOutputT {
  RowMatrixT<T> node_features;   // Final RoI embeddings, nodes x C.
  VectorT<T> goal_logits;        // Per stacked node.
  RowMatrixT<T> goal_residuals;  // nodes x 4 (along, across, sin, cos).
};
using NetworkOutput = NetworkOutputT<float>;

// What NetworkBackward needs of one encoder / decoder block.
template <typename T>
struct NetworkBlockTape {
  std::vector<LaneConvTape<T>> convs;
  ShortcutTape<T> shortcut;  // Empty without use_shortcut.
};

// What NetworkBackward needs, in the order of the forward. The layers' tapes
// keep their own inputs; the network adds only the input MLP's activations
// and the compiled graphs (so the backward does not compile them again).
template <typename T>
struct NetworkTape {
  int32_t num_nodes = 0;
  IncomingEdges roi_graph;
  IncomingEdges global_graph;  // Empty when the interactor did not run.
  LayerNormTape<T> input_norm1;
  RowMatrixT<T> input_hidden;  // ReLU(LN_1(fc1(x))): fc2's input, and its ReLU's mask.
  LayerNormTape<T> input_norm2;
  RowMatrixT<T> input_output;  // ReLU(LN_2(fc2(.))): the second ReLU's mask.
  std::vector<NetworkBlockTape<T>> encoder;
  bool ran_interactor = false;  // use_interactor and the scene has nodes.
  LanePoolTape<T> gather;
  std::vector<LaneConvTape<T>> interactor;
  LanePoolTape<T> scatter;
  std::vector<NetworkBlockTape<T>> decoder;
  Mlp2Tape<T> cls_head;
  Mlp2Tape<T> reg_head;
};

// The forward pass up to the heads; with a tape, also records it (resizing
// it) and gives the same bits. InvalidArgument when `input` does not fit the
// weights (feature width, relation count).
template <typename T>
absl::StatusOr<NetworkOutputT<T>> NetworkForward(const NetworkWeightsT<T>& w,
                                                 const SceneInput& input,
                                                 NetworkTape<T>* tape = nullptr);

// NetworkForward's backward on the same `input`: the gradients of the loss
// with respect to the three outputs in, every weight's gradient added into
// `grad` (e.g. ZerosLike(w)). An empty gradient stands for zero (a loss that
// does not use that output; T comes from the weights, so `{}` converts);
// d_node_features is what RefineBackward returns.
// The input features get no gradient (data). InvalidArgument when the tape is
// not of this input, a gradient has the wrong shape, or `grad` is not shaped
// like `w`.
template <typename T>
absl::Status NetworkBackward(const NetworkWeightsT<T>& w, const SceneInput& input,
                             const NetworkTape<T>& tape,
                             const std::type_identity_t<VectorT<T>>& d_goal_logits,
                             const std::type_identity_t<RowMatrixT<T>>& d_goal_residuals,
                             const std::type_identity_t<RowMatrixT<T>>& d_node_features,
                             NetworkWeightsT<T>& grad);

// What RefineBackward needs.
template <typename T>
struct RefineTape {
  ShortcutTape<T> shortcut;
  Mlp2Tape<T> head;
};

// The refinement head for `items` proposals: `pairs` pools each proposal's
// future_steps waypoint vectors (target item * T + k) from `node_features`.
// Returns items x 2T residuals; with a tape, also records it (same bits).
template <typename T>
RowMatrixT<T> RefineForward(const NetworkWeightsT<T>& w, const RowMatrixT<T>& node_features,
                            const PoolPairs& pairs, int items, RefineTape<T>* tape = nullptr);

// RefineForward's backward: returns dL/d(node_features) (nodes x C, for
// NetworkBackward) and adds the refinement weights' gradients into `grad`.
// FailedPrecondition without use_refinement; InvalidArgument when the tape,
// `pairs` or `d_refined` do not fit.
template <typename T>
absl::StatusOr<RowMatrixT<T>> RefineBackward(const NetworkWeightsT<T>& w,
                                             const RowMatrixT<T>& node_features,
                                             const PoolPairs& pairs, int items,
                                             const RefineTape<T>& tape,
                                             const std::type_identity_t<RowMatrixT<T>>& d_refined,
                                             NetworkWeightsT<T>& grad);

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
