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
// Inputs and outputs are row-major: one row per node / vector / time step.
#ifndef LANERCNN_MODEL_LAYERS_H_
#define LANERCNN_MODEL_LAYERS_H_

#include <cstdint>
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

struct ParamRef {
  std::string name;
  ParamLayout layout = ParamLayout::kVector;
  std::vector<int64_t> torch_shape;
  Eigen::VectorXf* vector = nullptr;  // kVector.
  RowMatrix* matrix = nullptr;        // kLinear, kConv1d.
};

struct Linear {
  RowMatrix weight;      // in x out.
  Eigen::VectorXf bias;  // out, or empty for a bias-free map.
  static Linear Allocate(int in, int out, bool with_bias);
  int in() const { return static_cast<int>(weight.rows()); }
  int out() const { return static_cast<int>(weight.cols()); }
  void Collect(const std::string& name, std::vector<ParamRef>& out);
  // x * W + b.
  RowMatrix Apply(const RowMatrix& x) const;
};

void CollectLayerNorm(const std::string& name, LayerNormWeights& norm, std::vector<ParamRef>& out);
LayerNormWeights AllocateLayerNorm(int channels);

// fc2(ReLU(LN(fc1(x)))).
struct Mlp2 {
  Linear fc1;
  LayerNormWeights norm;
  Linear fc2;
  static Mlp2 Allocate(int in, int hidden, int out);
  void Collect(const std::string& name, std::vector<ParamRef>& out);
  RowMatrix Apply(const RowMatrix& x) const;
};

// The relative pose of a LanePool pair, in the target vector's frame:
// source centre (dx, dy), source direction (cos, sin) of the heading
// difference, and the target vector's length.
inline constexpr int kPoseDim = 5;

// LanePool's neighbourhoods: target t receives from source s.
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
struct LanePoolWeights {
  Mlp2 a;  // (C + kPoseDim) -> C -> C.
  Mlp2 b;  // C -> C -> C.
  static LanePoolWeights Allocate(int channels);
  void Collect(const std::string& name, std::vector<ParamRef>& out);
};

// num_targets x C. A target without neighbours gets M_b(0).
RowMatrix LanePoolForward(const LanePoolWeights& w, const RowMatrix& sources,
                          const PoolPairs& pairs);

// Conv1d(C, C, kernel, stride 2, padding kernel / 2) + LN + ReLU.
struct Conv1dLayer {
  RowMatrix weight;  // (kernel * C) x C.
  Eigen::VectorXf bias;
  LayerNormWeights norm;
  int kernel = 3;
  static Conv1dLayer Allocate(int channels, int kernel);
  void Collect(const std::string& name, std::vector<ParamRef>& out);
};

// `x` holds `items` sequences of `length` rows each (item-major). Returns
// items sequences of ceil(length / 2) rows.
RowMatrix Conv1dForward(const Conv1dLayer& layer, const RowMatrix& x, int items, int length);

// Graph shortcut (paper 3.3): LanePool of each input vector (past
// displacements, or a proposal's waypoint steps) from the LaneRoI's nodes,
// rows of invalid vectors zeroed, a stride-2 CNN down the sequence
// (CnnLengths), and the last (most recent) step as the item's embedding.
struct ShortcutWeights {
  LanePoolWeights pool;
  std::vector<Conv1dLayer> cnn;
  static ShortcutWeights Allocate(int channels, int kernel, int sequence_length);
  void Collect(const std::string& name, std::vector<ParamRef>& out);
};

// `pairs` targets are item-major: item i, step t is target i * length + t.
// `valid` (one per target, or empty = all valid). Returns items x C.
RowMatrix ShortcutForward(const ShortcutWeights& w, const RowMatrix& node_features,
                          const PoolPairs& pairs, const std::vector<uint8_t>& valid, int items,
                          int length);

// LaneConv's tensors: fuse [C, (R+1)C] (torch layout of the stacked weight),
// norm1, out [C, C], norm2.
void CollectLaneConv(const std::string& name, LaneConvWeights& w, std::vector<ParamRef>& out);
LaneConvWeights AllocateLaneConv(int channels, int relations);

// In place.
inline void ReluInPlace(RowMatrix& x) { x = x.cwiseMax(0.f); }

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_LAYERS_H_
