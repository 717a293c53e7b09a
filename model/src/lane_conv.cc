#include "lanercnn/model/lane_conv.h"

#include <cmath>
#include <random>

#include "absl/strings/str_format.h"
#include "kernels.h"
#include "lanercnn/model/layers.h"
#include "parallel.h"

namespace lanercnn::model {
namespace {

// Rows [begin, end) of the fused aggregate [F, A_1 F, ..., A_R F] into
// `aggregate`, each relation's sum in the CSR's fixed edge order.
template <typename T>
void GatherAggregate(const RowMatrixT<T>& features, const IncomingEdges& graph, int64_t begin,
                     int64_t end, RowMatrixT<T>& aggregate) {
  const Eigen::Index c = features.cols();
  const Eigen::Index rows = end - begin;
  const Eigen::Index width = static_cast<Eigen::Index>(graph.num_relations + 1) * c;
  aggregate.setZero(rows, width);
  aggregate.leftCols(c) = features.middleRows(begin, rows);
  for (int64_t u = begin; u < end; ++u) {
    T* row = aggregate.data() + (u - begin) * width;
    for (int32_t e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
      Eigen::Map<VectorT<T>>(row + static_cast<Eigen::Index>(graph.relation[e] + 1) * c, c) +=
          features.row(graph.source[e]).transpose();
    }
  }
}

template <typename T>
absl::Status CheckLaneConvShapes(const LaneConvWeightsT<T>& w, const IncomingEdges& graph,
                                 const RowMatrixT<T>& features, const char* what) {
  const int c = w.channels();
  if (features.cols() != c || features.rows() != graph.num_nodes) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "LaneConv: %s are %d x %d, expected %d x %d", what, features.rows(), features.cols(),
        graph.num_nodes, c));
  }
  if (graph.num_relations != w.relations()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "LaneConv: graph has %d relations, weights %d", graph.num_relations, w.relations()));
  }
  return absl::OkStatus();
}

}  // namespace

template <typename T>
LaneConvWeightsT<T> LaneConvWeightsT<T>::Random(int channels, int relations, uint32_t seed) {
  std::mt19937 rng(seed);
  // Kaiming-uniform-like scale keeps activations O(1) through the block.
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  const float scale = std::sqrt(3.f / static_cast<float>(channels));
  LaneConvWeightsT w;
  w.stacked.resize((relations + 1) * channels, channels);
  w.out.resize(channels, channels);
  for (int i = 0; i < w.stacked.size(); ++i) w.stacked.data()[i] = scale * u(rng);
  for (int i = 0; i < w.out.size(); ++i) w.out.data()[i] = scale * u(rng);
  for (LayerNormWeightsT<T>* n : {&w.norm1, &w.norm2}) {
    n->gamma.resize(channels);
    n->beta.resize(channels);
    for (int c = 0; c < channels; ++c) {
      n->gamma[c] = 1.f + 0.1f * u(rng);
      n->beta[c] = 0.1f * u(rng);
    }
  }
  return w;
}

template <typename T>
void LayerNormRows(RowMatrixT<T>& x, const LayerNormWeightsT<T>& w, LayerNormTape<T>* tape) {
  if (tape != nullptr) tape->Resize(x.rows(), x.cols());
  LayerNormRowsAt(x, w, tape, 0);
}

template <typename T>
void LayerNormBackward(const LayerNormWeightsT<T>& w, const LayerNormTape<T>& tape,
                       RowMatrixT<T>& grad, LayerNormWeightsT<T>& grad_w) {
  // Column sums over every row in one sequential pass: a fixed order, and
  // cheap beside the GEMMs around every LayerNorm.
  AddColumnSums(grad.array() * tape.normalized.array(), grad_w.gamma);
  AddColumnSums(grad, grad_w.beta);
  const auto cols = static_cast<T>(grad.cols());
  ForEachRowChunk(grad.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    for (Eigen::Index r = begin; r < end; ++r) {
      auto g = grad.row(r);
      const auto normalized = tape.normalized.row(r);
      // g = dL/d(normalized); dx = inv_std (g - mean(g) - normalized mean(g normalized)).
      g.array() *= w.gamma.transpose().array();
      const T mean_g = g.sum() / cols;
      const T mean_gn = g.dot(normalized) / cols;
      g = ((g.array() - mean_g - normalized.array() * mean_gn) * tape.inv_std[r]).matrix();
    }
  });
}

void AggregateRelations(const RowMatrix& features, const GraphRelations& graph, RowMatrix& out) {
  const Eigen::Index n = features.rows();
  const Eigen::Index c = features.cols();
  const auto r = static_cast<Eigen::Index>(graph.relations.size());
  out.setZero(n, (r + 1) * c);
  out.leftCols(c) = features;
  for (Eigen::Index k = 0; k < r; ++k) {
    const mapdb::NodeEdges& e = graph.relations[k];
    const Eigen::Index col = (k + 1) * c;
    for (size_t i = 0; i < e.size(); ++i) {
      out.block(e.u[i], col, 1, c) += features.row(e.v[i]);
    }
  }
}

absl::StatusOr<IncomingEdges> CompileIncoming(const GraphRelations& graph) {
  IncomingEdges in;
  in.num_nodes = graph.num_nodes;
  in.num_relations = static_cast<int32_t>(graph.relations.size());
  in.offsets.assign(static_cast<size_t>(graph.num_nodes) + 1, 0);
  for (const mapdb::NodeEdges& e : graph.relations) {
    for (size_t i = 0; i < e.size(); ++i) {
      if (e.u[i] < 0 || e.u[i] >= graph.num_nodes || e.v[i] < 0 || e.v[i] >= graph.num_nodes) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "LaneConv: edge %d -> %d outside %d nodes", e.v[i], e.u[i], graph.num_nodes));
      }
      ++in.offsets[e.u[i] + 1];
    }
  }
  for (int32_t u = 0; u < graph.num_nodes; ++u) in.offsets[u + 1] += in.offsets[u];
  in.relation.resize(in.offsets.back());
  in.source.resize(in.offsets.back());
  std::vector<int32_t> fill(in.offsets.begin(), in.offsets.end() - 1);
  for (int32_t r = 0; r < in.num_relations; ++r) {
    const mapdb::NodeEdges& e = graph.relations[r];
    for (size_t i = 0; i < e.size(); ++i) {
      const int32_t slot = fill[e.u[i]]++;
      in.relation[slot] = r;
      in.source[slot] = e.v[i];
    }
  }
  return in;
}

IncomingEdges ReverseEdges(const IncomingEdges& graph) {
  IncomingEdges out;
  out.num_nodes = graph.num_nodes;
  out.num_relations = graph.num_relations;
  out.offsets.assign(static_cast<size_t>(graph.num_nodes) + 1, 0);
  for (int32_t v : graph.source) ++out.offsets[v + 1];
  for (int32_t v = 0; v < graph.num_nodes; ++v) out.offsets[v + 1] += out.offsets[v];
  out.relation.resize(graph.source.size());
  out.source.resize(graph.source.size());
  std::vector<int32_t> fill(out.offsets.begin(), out.offsets.end() - 1);
  for (int32_t u = 0; u < graph.num_nodes; ++u) {
    for (int32_t e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
      const int32_t slot = fill[graph.source[e]]++;
      out.relation[slot] = graph.relation[e];
      out.source[slot] = u;
    }
  }
  return out;
}

template <typename T>
absl::Status LaneConvForward(const LaneConvWeightsT<T>& w, const GraphRelations& graph,
                             RowMatrixT<T>& features, LaneConvTape<T>* tape) {
  auto incoming = CompileIncoming(graph);
  if (!incoming.ok()) return incoming.status();
  return LaneConvForward(w, *incoming, features, tape);
}

template <typename T>
absl::Status LaneConvForward(const LaneConvWeightsT<T>& w, const IncomingEdges& graph,
                             RowMatrixT<T>& features, LaneConvTape<T>* tape) {
  if (absl::Status s = CheckLaneConvShapes(w, graph, features, "features"); !s.ok()) return s;
  const int c = w.channels();
  if (tape != nullptr) {
    tape->input = features;
    tape->norm1.Resize(features.rows(), c);
    tape->hidden.resize(features.rows(), c);
    tape->norm2.Resize(features.rows(), c);
  }
  RowMatrixT<T> out(features.rows(), c);
  const Bf16Matrix* stacked_bf16 = ForwardBf16<T>(w.stacked_bf16, w.stacked);
  const Bf16Matrix* out_bf16 = ForwardBf16<T>(w.out_bf16, w.out);
  ForEachRowChunk(features.rows(), kRowChunk, [&](int64_t begin, int64_t end) {
    const Eigen::Index rows = end - begin;
    thread_local RowMatrixT<T> aggregate, y, z;
    GatherAggregate(features, graph, begin, end, aggregate);
    y.resize(rows, c);
    MultiplyRows(aggregate, w.stacked, stacked_bf16, y);
    LayerNormRowsAt(y, w.norm1, tape ? &tape->norm1 : nullptr, begin);
    y = y.cwiseMax(T(0));
    if (tape != nullptr) tape->hidden.middleRows(begin, rows) = y;
    z.resize(rows, c);
    MultiplyRows(y, w.out, out_bf16, z);
    LayerNormRowsAt(z, w.norm2, tape ? &tape->norm2 : nullptr, begin);
    out.middleRows(begin, rows) = (z + features.middleRows(begin, rows)).cwiseMax(T(0));
  });
  features = std::move(out);
  if (tape != nullptr) tape->output = features;
  return absl::OkStatus();
}

template <typename T>
absl::Status LaneConvBackward(const LaneConvWeightsT<T>& w, const IncomingEdges& graph,
                              const IncomingEdges& reversed, const LaneConvTape<T>& tape,
                              RowMatrixT<T>& grad_features, LaneConvWeightsT<T>& grad) {
  if (absl::Status s = CheckLaneConvShapes(w, graph, grad_features, "gradients"); !s.ok()) {
    return s;
  }
  if (reversed.num_nodes != graph.num_nodes || reversed.num_relations != graph.num_relations ||
      reversed.source.size() != graph.source.size()) {
    return absl::InvalidArgumentError("LaneConv backward: `reversed` is not the graph reversed");
  }
  const int c = w.channels();
  const Eigen::Index n = graph.num_nodes;
  if (tape.input.rows() != n || tape.input.cols() != c || tape.output.rows() != n ||
      tape.hidden.rows() != n || tape.norm1.normalized.rows() != n ||
      tape.norm2.normalized.rows() != n) {
    return absl::InvalidArgumentError("LaneConv backward: the tape is not of this graph");
  }
  if (grad.stacked.rows() != w.stacked.rows() || grad.stacked.cols() != c ||
      grad.out.rows() != c || grad.out.cols() != c || grad.norm1.gamma.size() != c ||
      grad.norm2.gamma.size() != c) {
    return absl::InvalidArgumentError("LaneConv backward: gradients not shaped like the weights");
  }
  // out = ReLU(LN_2(hidden W_out) + F): the residual takes the masked gradient as it is.
  ReluBackwardInPlace(tape.output, grad_features);
  RowMatrixT<T> grad_z = grad_features;
  LayerNormBackward(w.norm2, tape.norm2, grad_z, grad.norm2);
  AddTransposedProduct<T>(tape.hidden, grad_z, grad.out, Usable<T>(w.out_bf16, w.out) != nullptr);
  RowMatrixT<T> grad_y = TimesTransposed(grad_z, w.out, TransposedBf16<T>(w.out_bf16, w.out));
  ReluBackwardInPlace(tape.hidden, grad_y);
  LayerNormBackward(w.norm1, tape.norm1, grad_y, grad.norm1);

  // dW_stacked = aggregate^T dY, the aggregate gathered again a chunk at a time.
  const bool stacked_bf16 = Usable<T>(w.stacked_bf16, w.stacked) != nullptr;
  SumOverRowChunks(n, kRowChunk, grad.stacked,
                   [&](int64_t begin, int64_t end, RowMatrixT<T>& partial) {
                     thread_local RowMatrixT<T> aggregate;
                     GatherAggregate(tape.input, graph, begin, end, aggregate);
                     AddTransposedChunk(aggregate, grad_y.middleRows(begin, end - begin),
                                        stacked_bf16, partial);
                   });
  // dF_v = dY_v W_self^T + sum_r (sum over u receiving from v by r of dY_u) W_r^T:
  // the forward's gather over the reversed edges, times the blocks transposed.
  const RowMatrixT<T> blocks_transposed = BlocksTransposed(w.stacked, c);
  const Bf16Matrix* blocks_bf16 = TransposedBf16<T>(w.stacked_bf16, w.stacked);
  ForEachRowChunk(n, kRowChunk, [&](int64_t begin, int64_t end) {
    thread_local RowMatrixT<T> aggregate;
    GatherAggregate(grad_y, reversed, begin, end, aggregate);
    MultiplyRows</*kAccumulate=*/true>(aggregate, blocks_transposed, blocks_bf16,
                                       grad_features.middleRows(begin, end - begin));
  });
  return absl::OkStatus();
}

template <typename T>
absl::Status LaneConvBackward(const LaneConvWeightsT<T>& w, const GraphRelations& graph,
                              const LaneConvTape<T>& tape, RowMatrixT<T>& grad_features,
                              LaneConvWeightsT<T>& grad) {
  auto incoming = CompileIncoming(graph);
  if (!incoming.ok()) return incoming.status();
  return LaneConvBackward(w, *incoming, ReverseEdges(*incoming), tape, grad_features, grad);
}

#define LANERCNN_INSTANTIATE_LANE_CONV(T)                                                      \
  template struct LaneConvWeightsT<T>;                                                         \
  template void LayerNormRows(RowMatrixT<T>&, const LayerNormWeightsT<T>&, LayerNormTape<T>*); \
  template void LayerNormBackward(const LayerNormWeightsT<T>&, const LayerNormTape<T>&,        \
                                  RowMatrixT<T>&, LayerNormWeightsT<T>&);                      \
  template absl::Status LaneConvForward(const LaneConvWeightsT<T>&, const GraphRelations&,     \
                                        RowMatrixT<T>&, LaneConvTape<T>*);                     \
  template absl::Status LaneConvForward(const LaneConvWeightsT<T>&, const IncomingEdges&,      \
                                        RowMatrixT<T>&, LaneConvTape<T>*);                     \
  template absl::Status LaneConvBackward(const LaneConvWeightsT<T>&, const IncomingEdges&,     \
                                         const IncomingEdges&, const LaneConvTape<T>&,         \
                                         RowMatrixT<T>&, LaneConvWeightsT<T>&);                \
  template absl::Status LaneConvBackward(const LaneConvWeightsT<T>&, const GraphRelations&,    \
                                         const LaneConvTape<T>&, RowMatrixT<T>&,               \
                                         LaneConvWeightsT<T>&);
LANERCNN_INSTANTIATE_LANE_CONV(float)
LANERCNN_INSTANTIATE_LANE_CONV(double)
#undef LANERCNN_INSTANTIATE_LANE_CONV

}  // namespace lanercnn::model
