#include "lanercnn/model/lane_conv.h"

#include <cmath>
#include <random>

#include "absl/strings/str_format.h"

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
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    auto row = x.row(r);
    const float mean = row.sum() / cols;
    row.array() -= mean;
    const float var = row.squaredNorm() / cols;
    const float inv = 1.f / std::sqrt(var + w.epsilon);
    row = (row.array() * inv * w.gamma.transpose().array() + w.beta.transpose().array()).matrix();
  }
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

absl::Status LaneConvForward(const LaneConvWeights& w, const GraphRelations& graph,
                             RowMatrix& features) {
  const int c = w.channels();
  if (features.cols() != c || features.rows() != graph.num_nodes) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "LaneConv: features are %d x %d, expected %d x %d", features.rows(), features.cols(),
        graph.num_nodes, c));
  }
  if (static_cast<int>(graph.relations.size()) != w.relations()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "LaneConv: graph has %d relations, weights %d", graph.relations.size(), w.relations()));
  }
  for (const mapdb::NodeEdges& e : graph.relations) {
    for (size_t i = 0; i < e.size(); ++i) {
      if (e.u[i] < 0 || e.u[i] >= graph.num_nodes || e.v[i] < 0 || e.v[i] >= graph.num_nodes) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "LaneConv: edge %d -> %d outside %d nodes", e.v[i], e.u[i], graph.num_nodes));
      }
    }
  }
  RowMatrix aggregates;
  AggregateRelations(features, graph, aggregates);
  RowMatrix y = aggregates * w.stacked;
  LayerNormRows(y, w.norm1);
  y = y.cwiseMax(0.f);
  RowMatrix z = y * w.out;
  LayerNormRows(z, w.norm2);
  features = (z + features).cwiseMax(0.f);
  return absl::OkStatus();
}

}  // namespace lanercnn::model
