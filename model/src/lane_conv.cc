#include "lanercnn/model/lane_conv.h"

#include <cmath>
#include <random>

#include "absl/strings/str_format.h"
#include "parallel.h"

namespace lanercnn::model {

LaneConvWeights LaneConvWeights::Random(int channels, int relations, uint32_t seed) {
  std::mt19937 rng(seed);
  // Kaiming-uniform-like scale keeps activations O(1) through the block.
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  const float scale = std::sqrt(3.f / static_cast<float>(channels));
  LaneConvWeights w;
  w.stacked.resize((relations + 1) * channels, channels);
  w.out.resize(channels, channels);
  for (int i = 0; i < w.stacked.size(); ++i) w.stacked.data()[i] = scale * u(rng);
  for (int i = 0; i < w.out.size(); ++i) w.out.data()[i] = scale * u(rng);
  for (LayerNormWeights* n : {&w.norm1, &w.norm2}) {
    n->gamma.resize(channels);
    n->beta.resize(channels);
    for (int c = 0; c < channels; ++c) {
      n->gamma[c] = 1.f + 0.1f * u(rng);
      n->beta[c] = 0.1f * u(rng);
    }
  }
  return w;
}

void LayerNormRows(RowMatrix& x, const LayerNormWeights& w) {
  const auto cols = static_cast<float>(x.cols());
  ForEachRowChunk(x.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    for (Eigen::Index r = begin; r < end; ++r) {
      auto row = x.row(r);
      const float mean = row.sum() / cols;
      row.array() -= mean;
      const float var = row.squaredNorm() / cols;
      const float inv = 1.f / std::sqrt(var + w.epsilon);
      row = (row.array() * inv * w.gamma.transpose().array() + w.beta.transpose().array()).matrix();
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

absl::Status LaneConvForward(const LaneConvWeights& w, const GraphRelations& graph,
                             RowMatrix& features) {
  auto incoming = CompileIncoming(graph);
  if (!incoming.ok()) return incoming.status();
  return LaneConvForward(w, *incoming, features);
}

absl::Status LaneConvForward(const LaneConvWeights& w, const IncomingEdges& graph,
                             RowMatrix& features) {
  const int c = w.channels();
  if (features.cols() != c || features.rows() != graph.num_nodes) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "LaneConv: features are %d x %d, expected %d x %d", features.rows(), features.cols(),
        graph.num_nodes, c));
  }
  if (graph.num_relations != w.relations()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "LaneConv: graph has %d relations, weights %d", graph.num_relations, w.relations()));
  }
  RowMatrix out(features.rows(), c);
  const Eigen::Index width = static_cast<Eigen::Index>(graph.num_relations + 1) * c;
  ForEachRowChunk(features.rows(), kRowChunk, [&](int64_t begin, int64_t end) {
    const Eigen::Index rows = end - begin;
    thread_local RowMatrix aggregate, y, z;
    aggregate.setZero(rows, width);
    aggregate.leftCols(c) = features.middleRows(begin, rows);
    for (int64_t u = begin; u < end; ++u) {
      float* row = aggregate.data() + (u - begin) * width;
      for (int32_t e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
        Eigen::Map<Eigen::VectorXf>(row + static_cast<Eigen::Index>(graph.relation[e] + 1) * c, c) +=
            features.row(graph.source[e]).transpose();
      }
    }
    y.noalias() = aggregate * w.stacked;
    LayerNormRows(y, w.norm1);
    y = y.cwiseMax(0.f);
    z.noalias() = y * w.out;
    LayerNormRows(z, w.norm2);
    out.middleRows(begin, rows) = (z + features.middleRows(begin, rows)).cwiseMax(0.f);
  });
  features = std::move(out);
  return absl::OkStatus();
}

}  // namespace lanercnn::model
