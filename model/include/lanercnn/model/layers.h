// The learned building blocks of the network besides LaneConv: linear maps,
// two-layer MLPs, LanePool (paper eq. 2), the stride-2 1-D CNN and the graph
// shortcut (paper 3.3) built from them.
//
// Every block owns its weights in the layout its arithmetic wants (a linear
// map as the in x out matrix that right-multiplies row-major inputs, a 1-D
// convolution as the (kernel * in) x out matrix of its im2col product) and
// lists them as ParamRefs with their PyTorch names and shapes, so loading,
// saving, random initialisation and the tensor spec are one traversal.
//
// Training follows lane_conv.h: each forward takes an optional tape (the
// serving bits either way), each backward beside it returns dL/d(input) and
// adds the weight gradients into a struct shaped like the weights
// (ZerosLike), whose Collect lists the gradients in the weights' order. The
// blocks are templates over the scalar type; the float names (Linear, Mlp2,
// ...) are what the product uses, double is for the gradient checks.
//
// Inputs and outputs are row-major: one row per node / vector / time step.
#ifndef LANERCNN_MODEL_LAYERS_H_
#define LANERCNN_MODEL_LAYERS_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "lanercnn/model/lane_conv.h"

namespace lanercnn::model {

// How an engine tensor relates to its PyTorch tensor.
enum class ParamLayout {
  kVector,  // [n] both sides.
  kLinear,  // Engine in x out  <->  torch [out, in] (transposed).
  kConv1d,  // Engine (k * in) x out, row j * in + i  <->  torch [out, in, k] at [o, i, j].
};

template <typename T>
struct ParamRefT {
  std::string name;
  ParamLayout layout = ParamLayout::kVector;
  std::vector<int64_t> torch_shape;
  VectorT<T>* vector = nullptr;     // kVector.
  RowMatrixT<T>* matrix = nullptr;  // kLinear, kConv1d.
};
using ParamRef = ParamRefT<float>;

template <typename T>
struct LinearT {
  RowMatrixT<T> weight;  // in x out.
  VectorT<T> bias;       // out, or empty for a bias-free map.
  // bf16 copies of `weight` (of its feature rows in LanePool's first layer),
  // made only by PackBf16Products (float, lane_conv.h).
  std::shared_ptr<const Bf16Weights> bf16 = nullptr;
  static LinearT Allocate(int in, int out, bool with_bias);
  int in() const { return static_cast<int>(weight.rows()); }
  int out() const { return static_cast<int>(weight.cols()); }
  void Collect(const std::string& name, std::vector<ParamRefT<T>>& out);
  // x * W + b.
  RowMatrixT<T> Apply(const RowMatrixT<T>& x) const;
};
using Linear = LinearT<float>;

// Linear::Apply's backward (the forward's input is all it needs): adds
// x^T dY to grad.weight and the column sums of dY to grad.bias (when the map
// has one); returns dL/dx = dY W^T.
template <typename T>
RowMatrixT<T> LinearBackward(const LinearT<T>& l, const RowMatrixT<T>& x,
                             const RowMatrixT<T>& grad_y, LinearT<T>& grad);

template <typename T>
void CollectLayerNorm(const std::string& name, LayerNormWeightsT<T>& norm,
                      std::vector<ParamRefT<T>>& out);
template <typename T = float>
LayerNormWeightsT<T> AllocateLayerNorm(int channels);

// What Mlp2Backward needs.
template <typename T>
struct Mlp2Tape {
  RowMatrixT<T> input;   // fc1's input.
  LayerNormTape<T> norm;
  RowMatrixT<T> hidden;  // ReLU(LN(fc1(x))): fc2's input, and the ReLU's mask.
};

// fc2(ReLU(LN(fc1(x)))).
template <typename T>
struct Mlp2T {
  LinearT<T> fc1;
  LayerNormWeightsT<T> norm;
  LinearT<T> fc2;
  static Mlp2T Allocate(int in, int hidden, int out);
  void Collect(const std::string& name, std::vector<ParamRefT<T>>& out);
  RowMatrixT<T> Apply(const RowMatrixT<T>& x, Mlp2Tape<T>* tape = nullptr) const;
};
using Mlp2 = Mlp2T<float>;

// Mlp2::Apply's backward: returns dL/dx, adds the weight gradients into `grad`.
template <typename T>
RowMatrixT<T> Mlp2Backward(const Mlp2T<T>& m, const Mlp2Tape<T>& tape,
                           const RowMatrixT<T>& grad_y, Mlp2T<T>& grad);

// The relative pose of a LanePool pair, in the target vector's frame:
// source centre (dx, dy), source direction (cos, sin) of the heading
// difference, and the target vector's length.
inline constexpr int kPoseDim = 5;

// LanePool's neighbourhoods: target t receives from source s. Input data, so
// float in every instantiation of the layers (exact in double).
struct PoolPairs {
  int32_t num_targets = 0;
  std::vector<int32_t> target;
  std::vector<int32_t> source;
  RowMatrix pose;  // pairs x kPoseDim.
  size_t size() const { return target.size(); }
};

// Eq. 2: f_v = M_b( sum_{k in N(v)} M_a([f_k, pose_vk]) ), M = Mlp2.
// The first layer of M_a is split so the feature part is one GEMM over the
// sources: [f_k, pose] W = f_k W_f + pose W_p.
template <typename T>
struct LanePoolWeightsT {
  Mlp2T<T> a;  // (C + kPoseDim) -> C -> C.
  Mlp2T<T> b;  // C -> C -> C.
  static LanePoolWeightsT Allocate(int channels);
  void Collect(const std::string& name, std::vector<ParamRefT<T>>& out);
};
using LanePoolWeights = LanePoolWeightsT<float>;

// What LanePoolBackward needs; M_a's rows are one per pair, in pair order.
template <typename T>
struct LanePoolTape {
  RowMatrixT<T> sources;  // The feature projection's input.
  LayerNormTape<T> norm;  // M_a's LayerNorm.
  RowMatrixT<T> hidden;   // M_a's ReLU(LN(.)): its fc2's input, and the ReLU's mask.
  Mlp2Tape<T> b;          // M_b, whose input is the pooled sums.
};

// num_targets x C. A target without neighbours gets M_b(0).
template <typename T>
RowMatrixT<T> LanePoolForward(const LanePoolWeightsT<T>& w, const RowMatrixT<T>& sources,
                              const PoolPairs& pairs, LanePoolTape<T>* tape = nullptr);
// LanePoolForward's backward: returns dL/d(sources), adds the weight
// gradients (M_a's first layer: its feature rows through the per-source
// projection, its pose rows per pair) into `grad`. The sum over pairs turns
// into a gather of each pair's target gradient; the per-source projection's
// input gradient sums each source's pairs, in pair order.
template <typename T>
RowMatrixT<T> LanePoolBackward(const LanePoolWeightsT<T>& w, const PoolPairs& pairs,
                               const LanePoolTape<T>& tape, const RowMatrixT<T>& grad_output,
                               LanePoolWeightsT<T>& grad);

// Conv1d(C, C, kernel, stride 2, padding kernel / 2) + LN + ReLU.
template <typename T>
struct Conv1dLayerT {
  RowMatrixT<T> weight;  // (kernel * C) x C.
  VectorT<T> bias;
  LayerNormWeightsT<T> norm;
  int kernel = 3;
  std::shared_ptr<const Bf16Weights> bf16 = nullptr;  // As LinearT's.
  static Conv1dLayerT Allocate(int channels, int kernel);
  void Collect(const std::string& name, std::vector<ParamRefT<T>>& out);
};
using Conv1dLayer = Conv1dLayerT<float>;

// What Conv1dBackward needs.
template <typename T>
struct Conv1dTape {
  RowMatrixT<T> columns;  // The im2col matrix: the weight gradient's left factor.
  LayerNormTape<T> norm;
  RowMatrixT<T> output;   // The ReLU's output, and its mask.
};

// `x` holds `items` sequences of `length` rows each (item-major). Returns
// items sequences of ceil(length / 2) rows.
template <typename T>
RowMatrixT<T> Conv1dForward(const Conv1dLayerT<T>& layer, const RowMatrixT<T>& x, int items,
                            int length, Conv1dTape<T>* tape = nullptr);
// Conv1dForward's backward: returns dL/dx (items * length rows), adds the
// weight gradients into `grad`. The im2col's adjoint adds each column block
// back onto the input step it was copied from.
template <typename T>
RowMatrixT<T> Conv1dBackward(const Conv1dLayerT<T>& layer, const Conv1dTape<T>& tape,
                             const RowMatrixT<T>& grad_output, int items, int length,
                             Conv1dLayerT<T>& grad);

// Graph shortcut (paper 3.3): LanePool of each input vector (past
// displacements, or a proposal's waypoint steps) from the LaneRoI's nodes,
// rows of invalid vectors zeroed, a stride-2 CNN down the sequence
// (CnnLengths), and the last (most recent) step as the item's embedding.
template <typename T>
struct ShortcutWeightsT {
  LanePoolWeightsT<T> pool;
  std::vector<Conv1dLayerT<T>> cnn;
  static ShortcutWeightsT Allocate(int channels, int kernel, int sequence_length);
  void Collect(const std::string& name, std::vector<ParamRefT<T>>& out);
};
using ShortcutWeights = ShortcutWeightsT<float>;

// What ShortcutBackward needs.
template <typename T>
struct ShortcutTape {
  LanePoolTape<T> pool;
  std::vector<Conv1dTape<T>> cnn;
};

// `pairs` targets are item-major: item i, step t is target i * length + t.
// `valid` (one per target, or empty = all valid). Returns items x C.
template <typename T>
RowMatrixT<T> ShortcutForward(const ShortcutWeightsT<T>& w, const RowMatrixT<T>& node_features,
                              const PoolPairs& pairs, const std::vector<uint8_t>& valid,
                              int items, int length, ShortcutTape<T>* tape = nullptr);
// ShortcutForward's backward: returns dL/d(node_features), adds the weight
// gradients into `grad`. Only each item's last step receives a gradient, and
// invalid rows pass none back to the pool.
template <typename T>
RowMatrixT<T> ShortcutBackward(const ShortcutWeightsT<T>& w, const PoolPairs& pairs,
                               const std::vector<uint8_t>& valid, int items, int length,
                               const ShortcutTape<T>& tape, const RowMatrixT<T>& grad_output,
                               ShortcutWeightsT<T>& grad);

// LaneConv's tensors: fuse [C, (R+1)C] (torch layout of the stacked weight),
// norm1, out [C, C], norm2.
template <typename T>
void CollectLaneConv(const std::string& name, LaneConvWeightsT<T>& w,
                     std::vector<ParamRefT<T>>& out);
template <typename T = float>
LaneConvWeightsT<T> AllocateLaneConv(int channels, int relations);

// In place.
template <typename T>
void ReluInPlace(RowMatrixT<T>& x) {
  x = x.cwiseMax(T(0));
}
// ReluInPlace's backward from its output: zeroes grad where the output is
// not positive (PyTorch's choice at 0).
template <typename T>
void ReluBackwardInPlace(const RowMatrixT<T>& output, RowMatrixT<T>& grad) {
  grad = (output.array() > T(0)).select(grad, T(0));
}

// Gradient holders: the shapes of `like`, every value zero.
template <typename T>
LinearT<T> ZerosLike(const LinearT<T>& like) {
  return {RowMatrixT<T>::Zero(like.weight.rows(), like.weight.cols()),
          VectorT<T>::Zero(like.bias.size())};
}
template <typename T>
Mlp2T<T> ZerosLike(const Mlp2T<T>& like) {
  return {ZerosLike(like.fc1), ZerosLike(like.norm), ZerosLike(like.fc2)};
}
template <typename T>
LanePoolWeightsT<T> ZerosLike(const LanePoolWeightsT<T>& like) {
  return {ZerosLike(like.a), ZerosLike(like.b)};
}
template <typename T>
Conv1dLayerT<T> ZerosLike(const Conv1dLayerT<T>& like) {
  return {RowMatrixT<T>::Zero(like.weight.rows(), like.weight.cols()),
          VectorT<T>::Zero(like.bias.size()), ZerosLike(like.norm), like.kernel};
}
template <typename T>
ShortcutWeightsT<T> ZerosLike(const ShortcutWeightsT<T>& like) {
  ShortcutWeightsT<T> zeros{ZerosLike(like.pool), {}};
  for (const Conv1dLayerT<T>& layer : like.cnn) zeros.cnn.push_back(ZerosLike(layer));
  return zeros;
}

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_LAYERS_H_
