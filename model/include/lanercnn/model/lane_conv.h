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
// Node features are row-major N x C float matrices (a node's channels are
// contiguous, which the gathers and the LayerNorm want).
#ifndef LANERCNN_MODEL_LANE_CONV_H_
#define LANERCNN_MODEL_LANE_CONV_H_

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/mapdb/region_graph.h"

namespace lanercnn::model {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The relation edge sets of a graph, in the model's fixed order: pre hops 1..32,
// suc hops 1..32, left, right (14 for LaneGCN's scales).
struct GraphRelations {
  int32_t num_nodes = 0;
  std::vector<mapdb::NodeEdges> relations;
};

struct LayerNormWeights {
  Eigen::VectorXf gamma;
  Eigen::VectorXf beta;
  float epsilon = 1e-5f;
};

struct LaneConvWeights {
  RowMatrix stacked;  // (R + 1) C x C: W_self, then W_r for each relation in order.
  LayerNormWeights norm1;
  RowMatrix out;      // C x C
  LayerNormWeights norm2;

  int channels() const { return static_cast<int>(out.rows()); }
  int relations() const { return static_cast<int>(stacked.rows() / out.rows()) - 1; }
  // Seeded random weights (tests and benchmarks only; the product loads trained ones).
  static LaneConvWeights Random(int channels, int relations, uint32_t seed);
};

// In place: LayerNorm over each row's channels, then the affine map.
void LayerNormRows(RowMatrix& x, const LayerNormWeights& w);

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

// One LaneConv block. InvalidArgument when shapes or relation counts disagree
// or an edge index is out of range. The work is cut into chunks of rows; for
// each chunk the aggregate [F, A_1 F, ...] rows are gathered into a
// cache-sized buffer and pushed through both GEMMs, the LayerNorms and the
// residual at once, chunks in parallel over the cores.
absl::Status LaneConvForward(const LaneConvWeights& w, const GraphRelations& graph,
                             RowMatrix& features);
// The same with the graph compiled once for several layers.
absl::Status LaneConvForward(const LaneConvWeights& w, const IncomingEdges& graph,
                             RowMatrix& features);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_LANE_CONV_H_
