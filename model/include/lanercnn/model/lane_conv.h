// LaneConv: the lane-graph convolution of LaneGCN / LaneRCNN (paper eq. 1),
// as one residual block in LaneGCN's arrangement.
//
//   Y   = F W_self + sum_r A_r F W_r        (r over the relation edge sets)
//   Y   = ReLU(LayerNorm_1(Y))
//   Y   = LayerNorm_2(Y W_out)
//   out = ReLU(Y + F)
//
// A_r is the 0/1 adjacency of relation r (u receives from v; scatter-add, not
// mean). All linear maps are bias-free; the LayerNorms carry the affine terms.
// The per-relation products are fused: the aggregates [F, A_1 F, ..., A_R F]
// are concatenated into one N x (R+1)C matrix and multiplied once by the
// stacked (R+1)C x C weight, so the work is one large GEMM instead of R+1
// small ones.
//
// Training: every forward here takes an optional tape that keeps what its
// backward needs; without one it is the serving forward, and with one its
// outputs are the same bits. Each backward sits beside its forward, turns
// dL/d(output) into dL/d(input) and adds the weight gradients into a struct
// shaped like the weights (ZerosLike). The arithmetic is written once over
// the scalar type: float serves and trains, double checks the gradients
// against finite differences. Gradients are the same bits run to run and for
// any thread count (fixed chunks, sums in a fixed order, no atomics).
//
// Node features are row-major N x C matrices (a node's channels are
// contiguous, which the gathers and the LayerNorm want).
#ifndef LANERCNN_MODEL_LANE_CONV_H_
#define LANERCNN_MODEL_LANE_CONV_H_

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/mapdb/region_graph.h"

namespace lanercnn::model {

template <typename T>
using RowMatrixT = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename T>
using VectorT = Eigen::Matrix<T, Eigen::Dynamic, 1>;
using RowMatrix = RowMatrixT<float>;

// A weight matrix's bf16 copies for the trainer's bf16 products
// (bf16_products.h); defined in src/bf16_gemm.h, only the kernels look inside.
struct Bf16Weights;

// The relation edge sets of a graph, in the model's fixed order: pre hops 1..32,
// suc hops 1..32, left, right (14 for LaneGCN's scales).
struct GraphRelations {
  int32_t num_nodes = 0;
  std::vector<mapdb::NodeEdges> relations;
};

template <typename T>
struct LayerNormWeightsT {
  VectorT<T> gamma;
  VectorT<T> beta;
  float epsilon = 1e-5f;  // float in every instantiation: the double check runs the product's model.
};
using LayerNormWeights = LayerNormWeightsT<float>;

// What LayerNorm's backward needs: the rows after normalisation, before the
// affine map, and each row's 1 / sqrt(var + epsilon).
template <typename T>
struct LayerNormTape {
  RowMatrixT<T> normalized;
  VectorT<T> inv_std;
  void Resize(Eigen::Index rows, Eigen::Index cols) {
    normalized.resize(rows, cols);
    inv_std.resize(rows);
  }
};

template <typename T>
struct LaneConvWeightsT {
  RowMatrixT<T> stacked;  // (R + 1) C x C: W_self, then W_r for each relation in order.
  LayerNormWeightsT<T> norm1;
  RowMatrixT<T> out;      // C x C
  LayerNormWeightsT<T> norm2;
  // bf16 copies of `stacked` and `out`, made only by PackBf16Products (float).
  std::shared_ptr<const Bf16Weights> stacked_bf16 = nullptr;
  std::shared_ptr<const Bf16Weights> out_bf16 = nullptr;

  int channels() const { return static_cast<int>(out.rows()); }
  int relations() const { return static_cast<int>(stacked.rows() / out.rows()) - 1; }
  // Seeded random weights (tests and benchmarks only; the product loads trained ones).
  static LaneConvWeightsT Random(int channels, int relations, uint32_t seed);
};
using LaneConvWeights = LaneConvWeightsT<float>;

// Gradient holders: the shapes of `like`, every value zero (gains included).
template <typename T>
LayerNormWeightsT<T> ZerosLike(const LayerNormWeightsT<T>& like) {
  return {VectorT<T>::Zero(like.gamma.size()), VectorT<T>::Zero(like.beta.size()), like.epsilon};
}
template <typename T>
LaneConvWeightsT<T> ZerosLike(const LaneConvWeightsT<T>& like) {
  return {RowMatrixT<T>::Zero(like.stacked.rows(), like.stacked.cols()), ZerosLike(like.norm1),
          RowMatrixT<T>::Zero(like.out.rows(), like.out.cols()), ZerosLike(like.norm2)};
}

// In place: LayerNorm over each row's channels, then the affine map. With a
// tape, also records the normalised rows and inverse std (resizing it).
template <typename T>
void LayerNormRows(RowMatrixT<T>& x, const LayerNormWeightsT<T>& w,
                   LayerNormTape<T>* tape = nullptr);
// LayerNormRows' backward: `grad` holds dL/dy on entry and dL/dx on return;
// adds dL/dgamma and dL/dbeta into `grad_w`.
template <typename T>
void LayerNormBackward(const LayerNormWeightsT<T>& w, const LayerNormTape<T>& tape,
                       RowMatrixT<T>& grad, LayerNormWeightsT<T>& grad_w);

// The concatenated aggregates [F, A_1 F, ..., A_R F] (N x (R+1)C).
void AggregateRelations(const RowMatrix& features, const GraphRelations& graph, RowMatrix& out);

// The edges grouped by receiving node (CSR): node u's incoming edges are
// entries offsets[u] .. offsets[u+1] - 1, each a (relation, source) pair, in
// relation order then edge order (so sums are formed in a fixed order).
struct IncomingEdges {
  int32_t num_nodes = 0;
  int32_t num_relations = 0;
  std::vector<int32_t> offsets;
  std::vector<int32_t> relation;
  std::vector<int32_t> source;
};
// InvalidArgument when an edge index is out of range.
absl::StatusOr<IncomingEdges> CompileIncoming(const GraphRelations& graph);
// The same edges with every arrow reversed: node v's entries are the nodes
// that receive from v, ordered by receiver. The adjoint of the gather over
// `graph` is the gather over this one, which LaneConvBackward runs in
// parallel row chunks with no two threads writing one row.
IncomingEdges ReverseEdges(const IncomingEdges& graph);

// What LaneConvBackward needs. The aggregate (R+1 times the features) is not
// kept: the backward gathers it again from `input`, a chunk at a time.
template <typename T>
struct LaneConvTape {
  RowMatrixT<T> input;      // F.
  LayerNormTape<T> norm1;
  RowMatrixT<T> hidden;     // ReLU(LayerNorm_1(Y)): W_out's input, and its ReLU's mask.
  LayerNormTape<T> norm2;
  RowMatrixT<T> output;     // The block's output, and the final ReLU's mask.
};

// One LaneConv block. InvalidArgument when shapes or relation counts disagree
// or an edge index is out of range. The work is cut into chunks of rows; for
// each chunk the aggregate [F, A_1 F, ...] rows are gathered into a
// cache-sized buffer and pushed through both GEMMs, the LayerNorms and the
// residual at once, chunks in parallel over the cores.
template <typename T>
absl::Status LaneConvForward(const LaneConvWeightsT<T>& w, const GraphRelations& graph,
                             RowMatrixT<T>& features, LaneConvTape<T>* tape = nullptr);
// The same with the graph compiled once for several layers.
template <typename T>
absl::Status LaneConvForward(const LaneConvWeightsT<T>& w, const IncomingEdges& graph,
                             RowMatrixT<T>& features, LaneConvTape<T>* tape = nullptr);

// LaneConvForward's backward. `grad_features` holds dL/d(output) on entry
// and dL/d(input) on return; the weight gradients are added into `grad`
// (shaped like `w`, e.g. ZerosLike(w)). `reversed` is ReverseEdges(graph).
// The stacked weight's gradient is one GEMM per row chunk, aggregate^T dY,
// on the re-gathered fused aggregate; the input gradient of the gather is the
// same fused gather-and-GEMM over the reversed edges. InvalidArgument when
// the tape, the graphs or the gradients do not fit the weights.
template <typename T>
absl::Status LaneConvBackward(const LaneConvWeightsT<T>& w, const IncomingEdges& graph,
                              const IncomingEdges& reversed, const LaneConvTape<T>& tape,
                              RowMatrixT<T>& grad_features, LaneConvWeightsT<T>& grad);
// The same compiling both edge lists from `graph`.
template <typename T>
absl::Status LaneConvBackward(const LaneConvWeightsT<T>& w, const GraphRelations& graph,
                              const LaneConvTape<T>& tape, RowMatrixT<T>& grad_features,
                              LaneConvWeightsT<T>& grad);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_LANE_CONV_H_
