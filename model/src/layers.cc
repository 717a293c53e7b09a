#include "lanercnn/model/layers.h"

#include <algorithm>

#include "lanercnn/model/model_config.h"
#include "parallel.h"

namespace lanercnn::model {

Linear Linear::Allocate(int in, int out, bool with_bias) {
  Linear l;
  l.weight = RowMatrix::Zero(in, out);
  if (with_bias) l.bias = Eigen::VectorXf::Zero(out);
  return l;
}

void Linear::Collect(const std::string& name, std::vector<ParamRef>& out) {
  out.push_back({name + ".weight", ParamLayout::kLinear, {this->out(), in()}, nullptr, &weight});
  if (bias.size() > 0) {
    out.push_back({name + ".bias", ParamLayout::kVector, {bias.size()}, &bias, nullptr});
  }
}

RowMatrix Linear::Apply(const RowMatrix& x) const {
  RowMatrix y(x.rows(), out());
  ForEachRowChunk(x.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    auto rows = y.middleRows(begin, end - begin);
    rows.noalias() = x.middleRows(begin, end - begin) * weight;
    if (bias.size() > 0) rows.rowwise() += bias.transpose();
  });
  return y;
}

LayerNormWeights AllocateLayerNorm(int channels) {
  LayerNormWeights n;
  n.gamma = Eigen::VectorXf::Ones(channels);
  n.beta = Eigen::VectorXf::Zero(channels);
  return n;
}

void CollectLayerNorm(const std::string& name, LayerNormWeights& norm, std::vector<ParamRef>& out) {
  out.push_back({name + ".weight", ParamLayout::kVector, {norm.gamma.size()}, &norm.gamma, nullptr});
  out.push_back({name + ".bias", ParamLayout::kVector, {norm.beta.size()}, &norm.beta, nullptr});
}

Mlp2 Mlp2::Allocate(int in, int hidden, int out) {
  return {Linear::Allocate(in, hidden, true), AllocateLayerNorm(hidden),
          Linear::Allocate(hidden, out, true)};
}

void Mlp2::Collect(const std::string& name, std::vector<ParamRef>& out) {
  fc1.Collect(name + ".fc1", out);
  CollectLayerNorm(name + ".norm", norm, out);
  fc2.Collect(name + ".fc2", out);
}

RowMatrix Mlp2::Apply(const RowMatrix& x) const {
  RowMatrix y(x.rows(), fc2.out());
  ForEachRowChunk(x.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    thread_local RowMatrix h;
    h.noalias() = x.middleRows(begin, end - begin) * fc1.weight;
    h.rowwise() += fc1.bias.transpose();
    LayerNormRows(h, norm);
    ReluInPlace(h);
    auto rows = y.middleRows(begin, end - begin);
    rows.noalias() = h * fc2.weight;
    rows.rowwise() += fc2.bias.transpose();
  });
  return y;
}

LanePoolWeights LanePoolWeights::Allocate(int channels) {
  return {Mlp2::Allocate(channels + kPoseDim, channels, channels),
          Mlp2::Allocate(channels, channels, channels)};
}

void LanePoolWeights::Collect(const std::string& name, std::vector<ParamRef>& out) {
  a.Collect(name + ".a", out);
  b.Collect(name + ".b", out);
}

RowMatrix LanePoolForward(const LanePoolWeights& w, const RowMatrix& sources,
                          const PoolPairs& pairs) {
  const Eigen::Index c = w.a.fc1.out();
  const Eigen::Index feature_rows = w.a.fc1.in() - kPoseDim;
  // [f_k, pose] W1 = f_k W1[:C] + pose W1[C:]: the feature part once per source.
  RowMatrix projected(sources.rows(), c);
  ForEachRowChunk(sources.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    projected.middleRows(begin, end - begin).noalias() =
        sources.middleRows(begin, end - begin) * w.a.fc1.weight.topRows(feature_rows);
  });
  RowMatrix pooled = RowMatrix::Zero(pairs.num_targets, c);
  // Messages of pairs [pb, pe), summed into their targets (in pair order).
  auto run = [&](size_t pb, size_t pe) {
    if (pe <= pb) return;
    const auto n = static_cast<Eigen::Index>(pe - pb);
    thread_local RowMatrix h, messages;
    h.noalias() = pairs.pose.middleRows(static_cast<Eigen::Index>(pb), n) *
                  w.a.fc1.weight.bottomRows(kPoseDim);
    for (Eigen::Index p = 0; p < n; ++p) h.row(p) += projected.row(pairs.source[pb + p]);
    h.rowwise() += w.a.fc1.bias.transpose();
    LayerNormRows(h, w.a.norm);
    ReluInPlace(h);
    messages.noalias() = h * w.a.fc2.weight;
    messages.rowwise() += w.a.fc2.bias.transpose();
    for (Eigen::Index p = 0; p < n; ++p) pooled.row(pairs.target[pb + p]) += messages.row(p);
  };
  if (std::is_sorted(pairs.target.begin(), pairs.target.end())) {
    // Chunks of targets own disjoint pair ranges: no two threads write a row.
    ForEachRowChunk(pairs.num_targets, kRowChunk, [&](int64_t tb, int64_t te) {
      const auto lo = std::lower_bound(pairs.target.begin(), pairs.target.end(), tb);
      const auto hi = std::lower_bound(lo, pairs.target.end(), te);
      run(static_cast<size_t>(lo - pairs.target.begin()), static_cast<size_t>(hi - pairs.target.begin()));
    });
  } else {
    run(0, pairs.size());
  }
  return w.b.Apply(pooled);
}

Conv1dLayer Conv1dLayer::Allocate(int channels, int kernel) {
  Conv1dLayer l;
  l.weight = RowMatrix::Zero(kernel * channels, channels);
  l.bias = Eigen::VectorXf::Zero(channels);
  l.norm = AllocateLayerNorm(channels);
  l.kernel = kernel;
  return l;
}

void Conv1dLayer::Collect(const std::string& name, std::vector<ParamRef>& out) {
  const int64_t c = weight.cols();
  const int64_t in = weight.rows() / kernel;
  out.push_back({name + ".weight", ParamLayout::kConv1d, {c, in, kernel}, nullptr, &weight});
  out.push_back({name + ".bias", ParamLayout::kVector, {c}, &bias, nullptr});
  CollectLayerNorm(name + ".norm", norm, out);
}

RowMatrix Conv1dForward(const Conv1dLayer& layer, const RowMatrix& x, int items, int length) {
  const Eigen::Index c = x.cols();
  const int k = layer.kernel;
  const int pad = k / 2;
  const int out_length = (length + 1) / 2;
  // im2col: output step o of item i reads input steps 2o - pad + j, j < k.
  RowMatrix columns = RowMatrix::Zero(static_cast<Eigen::Index>(items) * out_length, k * c);
  for (int i = 0; i < items; ++i) {
    for (int o = 0; o < out_length; ++o) {
      for (int j = 0; j < k; ++j) {
        const int t = 2 * o - pad + j;
        if (t < 0 || t >= length) continue;
        columns.block(static_cast<Eigen::Index>(i) * out_length + o, j * c, 1, c) =
            x.row(static_cast<Eigen::Index>(i) * length + t);
      }
    }
  }
  RowMatrix y(columns.rows(), layer.weight.cols());
  ForEachRowChunk(columns.rows(), kRowChunk, [&](int64_t begin, int64_t end) {
    auto rows = y.middleRows(begin, end - begin);
    rows.noalias() = columns.middleRows(begin, end - begin) * layer.weight;
    rows.rowwise() += layer.bias.transpose();
  });
  LayerNormRows(y, layer.norm);
  ReluInPlace(y);
  return y;
}

ShortcutWeights ShortcutWeights::Allocate(int channels, int kernel, int sequence_length) {
  ShortcutWeights w;
  w.pool = LanePoolWeights::Allocate(channels);
  const std::vector<int> lengths = CnnLengths(sequence_length);
  for (size_t l = 1; l < lengths.size(); ++l) w.cnn.push_back(Conv1dLayer::Allocate(channels, kernel));
  return w;
}

void ShortcutWeights::Collect(const std::string& name, std::vector<ParamRef>& out) {
  pool.Collect(name + ".pool", out);
  for (size_t l = 0; l < cnn.size(); ++l) cnn[l].Collect(name + ".cnn" + std::to_string(l), out);
}

RowMatrix ShortcutForward(const ShortcutWeights& w, const RowMatrix& node_features,
                          const PoolPairs& pairs, const std::vector<uint8_t>& valid, int items,
                          int length) {
  RowMatrix x = LanePoolForward(w.pool, node_features, pairs);
  if (!valid.empty()) {
    for (Eigen::Index r = 0; r < x.rows(); ++r) {
      if (!valid[r]) x.row(r).setZero();
    }
  }
  for (const Conv1dLayer& layer : w.cnn) {
    x = Conv1dForward(layer, x, items, length);
    length = (length + 1) / 2;
  }
  RowMatrix last(items, x.cols());
  for (int i = 0; i < items; ++i) last.row(i) = x.row(static_cast<Eigen::Index>(i) * length + length - 1);
  return last;
}

LaneConvWeights AllocateLaneConv(int channels, int relations) {
  LaneConvWeights w;
  w.stacked = RowMatrix::Zero((relations + 1) * channels, channels);
  w.norm1 = AllocateLayerNorm(channels);
  w.out = RowMatrix::Zero(channels, channels);
  w.norm2 = AllocateLayerNorm(channels);
  return w;
}

void CollectLaneConv(const std::string& name, LaneConvWeights& w, std::vector<ParamRef>& out) {
  const int64_t c = w.out.cols();
  out.push_back({name + ".fuse.weight", ParamLayout::kLinear, {c, w.stacked.rows()}, nullptr,
                 &w.stacked});
  CollectLayerNorm(name + ".norm1", w.norm1, out);
  out.push_back({name + ".out.weight", ParamLayout::kLinear, {c, c}, nullptr, &w.out});
  CollectLayerNorm(name + ".norm2", w.norm2, out);
}

}  // namespace lanercnn::model
