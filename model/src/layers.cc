#include "lanercnn/model/layers.h"

#include <algorithm>

#include "kernels.h"
#include "lanercnn/model/model_config.h"
#include "parallel.h"

namespace lanercnn::model {
namespace {

// out.row(index[p]) += rows.row(p) for every p: the adjoint of a row gather.
// Each output row sums its inputs in increasing p, so the output rows can be
// cut into parallel chunks with no two threads writing one row.
template <typename T>
RowMatrixT<T> SumRowsByIndex(const RowMatrixT<T>& rows, const std::vector<int32_t>& index,
                             Eigen::Index num_out) {
  std::vector<int32_t> offsets(static_cast<size_t>(num_out) + 1, 0);
  for (int32_t i : index) ++offsets[i + 1];
  for (Eigen::Index o = 0; o < num_out; ++o) offsets[o + 1] += offsets[o];
  std::vector<int32_t> order(index.size());
  std::vector<int32_t> fill(offsets.begin(), offsets.end() - 1);
  for (size_t p = 0; p < index.size(); ++p) order[fill[index[p]]++] = static_cast<int32_t>(p);
  RowMatrixT<T> out = RowMatrixT<T>::Zero(num_out, rows.cols());
  ForEachRowChunk(num_out, kRowChunk, [&](int64_t begin, int64_t end) {
    for (int64_t o = begin; o < end; ++o) {
      for (int32_t k = offsets[o]; k < offsets[o + 1]; ++k) out.row(o) += rows.row(order[k]);
    }
  });
  return out;
}

}  // namespace

template <typename T>
LinearT<T> LinearT<T>::Allocate(int in, int out, bool with_bias) {
  LinearT l;
  l.weight = RowMatrixT<T>::Zero(in, out);
  if (with_bias) l.bias = VectorT<T>::Zero(out);
  return l;
}

template <typename T>
void LinearT<T>::Collect(const std::string& name, std::vector<ParamRefT<T>>& out) {
  out.push_back({name + ".weight", ParamLayout::kLinear, {this->out(), in()}, nullptr, &weight});
  if (bias.size() > 0) {
    out.push_back({name + ".bias", ParamLayout::kVector, {bias.size()}, &bias, nullptr});
  }
}

template <typename T>
RowMatrixT<T> LinearT<T>::Apply(const RowMatrixT<T>& x) const {
  RowMatrixT<T> y(x.rows(), out());
  ForEachRowChunk(x.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    auto rows = y.middleRows(begin, end - begin);
    MultiplyRows(x.middleRows(begin, end - begin), weight, ForwardBf16<T>(bf16, weight), rows);
    if (bias.size() > 0) rows.rowwise() += bias.transpose();
  });
  return y;
}

template <typename T>
RowMatrixT<T> LinearBackward(const LinearT<T>& l, const RowMatrixT<T>& x,
                             const RowMatrixT<T>& grad_y, LinearT<T>& grad) {
  AddTransposedProduct<T>(x, grad_y, grad.weight, Usable<T>(l.bf16, l.weight) != nullptr);
  if (l.bias.size() > 0) AddColumnSums(grad_y, grad.bias);
  return TimesTransposed(grad_y, l.weight, TransposedBf16<T>(l.bf16, l.weight));
}

template <typename T>
LayerNormWeightsT<T> AllocateLayerNorm(int channels) {
  LayerNormWeightsT<T> n;
  n.gamma = VectorT<T>::Ones(channels);
  n.beta = VectorT<T>::Zero(channels);
  return n;
}

template <typename T>
void CollectLayerNorm(const std::string& name, LayerNormWeightsT<T>& norm,
                      std::vector<ParamRefT<T>>& out) {
  out.push_back({name + ".weight", ParamLayout::kVector, {norm.gamma.size()}, &norm.gamma, nullptr});
  out.push_back({name + ".bias", ParamLayout::kVector, {norm.beta.size()}, &norm.beta, nullptr});
}

template <typename T>
Mlp2T<T> Mlp2T<T>::Allocate(int in, int hidden, int out) {
  return {LinearT<T>::Allocate(in, hidden, true), AllocateLayerNorm<T>(hidden),
          LinearT<T>::Allocate(hidden, out, true)};
}

template <typename T>
void Mlp2T<T>::Collect(const std::string& name, std::vector<ParamRefT<T>>& out) {
  fc1.Collect(name + ".fc1", out);
  CollectLayerNorm(name + ".norm", norm, out);
  fc2.Collect(name + ".fc2", out);
}

template <typename T>
RowMatrixT<T> Mlp2T<T>::Apply(const RowMatrixT<T>& x, Mlp2Tape<T>* tape) const {
  if (tape != nullptr) {
    tape->input = x;
    tape->norm.Resize(x.rows(), fc1.out());
    tape->hidden.resize(x.rows(), fc1.out());
  }
  RowMatrixT<T> y(x.rows(), fc2.out());
  ForEachRowChunk(x.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    thread_local RowMatrixT<T> h;
    h.resize(end - begin, fc1.out());
    MultiplyRows(x.middleRows(begin, end - begin), fc1.weight, ForwardBf16<T>(fc1.bf16, fc1.weight),
                 h);
    h.rowwise() += fc1.bias.transpose();
    LayerNormRowsAt(h, norm, tape ? &tape->norm : nullptr, begin);
    ReluInPlace(h);
    if (tape != nullptr) tape->hidden.middleRows(begin, end - begin) = h;
    auto rows = y.middleRows(begin, end - begin);
    MultiplyRows(h, fc2.weight, ForwardBf16<T>(fc2.bf16, fc2.weight), rows);
    rows.rowwise() += fc2.bias.transpose();
  });
  return y;
}

template <typename T>
RowMatrixT<T> Mlp2Backward(const Mlp2T<T>& m, const Mlp2Tape<T>& tape,
                           const RowMatrixT<T>& grad_y, Mlp2T<T>& grad) {
  RowMatrixT<T> grad_h = LinearBackward(m.fc2, tape.hidden, grad_y, grad.fc2);
  ReluBackwardInPlace(tape.hidden, grad_h);
  LayerNormBackward(m.norm, tape.norm, grad_h, grad.norm);
  return LinearBackward(m.fc1, tape.input, grad_h, grad.fc1);
}

template <typename T>
LanePoolWeightsT<T> LanePoolWeightsT<T>::Allocate(int channels) {
  return {Mlp2T<T>::Allocate(channels + kPoseDim, channels, channels),
          Mlp2T<T>::Allocate(channels, channels, channels)};
}

template <typename T>
void LanePoolWeightsT<T>::Collect(const std::string& name, std::vector<ParamRefT<T>>& out) {
  a.Collect(name + ".a", out);
  b.Collect(name + ".b", out);
}

template <typename T>
RowMatrixT<T> LanePoolForward(const LanePoolWeightsT<T>& w, const RowMatrixT<T>& sources,
                              const PoolPairs& pairs, LanePoolTape<T>* tape) {
  const Eigen::Index c = w.a.fc1.out();
  const Eigen::Index feature_rows = w.a.fc1.in() - kPoseDim;
  if (tape != nullptr) {
    tape->sources = sources;
    tape->norm.Resize(static_cast<Eigen::Index>(pairs.size()), c);
    tape->hidden.resize(static_cast<Eigen::Index>(pairs.size()), c);
  }
  // [f_k, pose] W1 = f_k W1[:C] + pose W1[C:]: the feature part once per source.
  RowMatrixT<T> projected(sources.rows(), c);
  const auto feature_weight = w.a.fc1.weight.topRows(feature_rows);
  const Bf16Matrix* feature_bf16 = ForwardBf16<T>(w.a.fc1.bf16, feature_weight);
  const Bf16Matrix* message_bf16 = ForwardBf16<T>(w.a.fc2.bf16, w.a.fc2.weight);
  ForEachRowChunk(sources.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    MultiplyRows(sources.middleRows(begin, end - begin), feature_weight, feature_bf16,
                 projected.middleRows(begin, end - begin));
  });
  RowMatrixT<T> pooled = RowMatrixT<T>::Zero(pairs.num_targets, c);
  // Messages of pairs [pb, pe), summed into their targets (in pair order).
  auto run = [&](size_t pb, size_t pe) {
    if (pe <= pb) return;
    const auto n = static_cast<Eigen::Index>(pe - pb);
    const auto first = static_cast<Eigen::Index>(pb);
    thread_local RowMatrixT<T> h, messages;
    // The poses are float input data; cast<float> is the matrix itself.
    h.noalias() = pairs.pose.middleRows(first, n).template cast<T>() *
                  w.a.fc1.weight.bottomRows(kPoseDim);
    for (Eigen::Index p = 0; p < n; ++p) h.row(p) += projected.row(pairs.source[pb + p]);
    h.rowwise() += w.a.fc1.bias.transpose();
    LayerNormRowsAt(h, w.a.norm, tape ? &tape->norm : nullptr, first);
    ReluInPlace(h);
    if (tape != nullptr) tape->hidden.middleRows(first, n) = h;
    messages.resize(n, w.a.fc2.out());
    MultiplyRows(h, w.a.fc2.weight, message_bf16, messages);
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
  return w.b.Apply(pooled, tape ? &tape->b : nullptr);
}

template <typename T>
RowMatrixT<T> LanePoolBackward(const LanePoolWeightsT<T>& w, const PoolPairs& pairs,
                               const LanePoolTape<T>& tape, const RowMatrixT<T>& grad_output,
                               LanePoolWeightsT<T>& grad) {
  const Eigen::Index c = w.a.fc1.out();
  const Eigen::Index feature_rows = w.a.fc1.in() - kPoseDim;
  const auto num_pairs = static_cast<Eigen::Index>(pairs.size());
  const RowMatrixT<T> grad_pooled = Mlp2Backward(w.b, tape.b, grad_output, grad.b);
  // A message was added to its target's sum: its gradient is the target's.
  RowMatrixT<T> grad_messages(num_pairs, c);
  ForEachRowChunk(num_pairs, 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    for (int64_t p = begin; p < end; ++p) grad_messages.row(p) = grad_pooled.row(pairs.target[p]);
  });
  RowMatrixT<T> grad_h = LinearBackward(w.a.fc2, tape.hidden, grad_messages, grad.a.fc2);
  ReluBackwardInPlace(tape.hidden, grad_h);
  LayerNormBackward(w.a.norm, tape.norm, grad_h, grad.a.norm);
  // h = pose W1[C:] + projected[source] + b1, projected = sources W1[:C].
  AddColumnSums(grad_h, grad.a.fc1.bias);
  const RowMatrixT<T> pose = pairs.pose.template cast<T>();
  RowMatrixT<T> grad_pose_rows = RowMatrixT<T>::Zero(kPoseDim, c);
  AddTransposedProduct<T>(pose, grad_h, grad_pose_rows, /*bf16=*/false);  // Data: kept exact.
  grad.a.fc1.weight.bottomRows(kPoseDim) += grad_pose_rows;
  const RowMatrixT<T> grad_projected = SumRowsByIndex(grad_h, pairs.source, tape.sources.rows());
  RowMatrixT<T> grad_feature_rows = RowMatrixT<T>::Zero(feature_rows, c);
  const auto feature_weight = w.a.fc1.weight.topRows(feature_rows);
  AddTransposedProduct<T>(tape.sources, grad_projected, grad_feature_rows,
                          Usable<T>(w.a.fc1.bf16, feature_weight) != nullptr);
  grad.a.fc1.weight.topRows(feature_rows) += grad_feature_rows;
  return TimesTransposed(grad_projected, feature_weight,
                         TransposedBf16<T>(w.a.fc1.bf16, feature_weight));
}

template <typename T>
Conv1dLayerT<T> Conv1dLayerT<T>::Allocate(int channels, int kernel) {
  Conv1dLayerT l;
  l.weight = RowMatrixT<T>::Zero(kernel * channels, channels);
  l.bias = VectorT<T>::Zero(channels);
  l.norm = AllocateLayerNorm<T>(channels);
  l.kernel = kernel;
  return l;
}

template <typename T>
void Conv1dLayerT<T>::Collect(const std::string& name, std::vector<ParamRefT<T>>& out) {
  const int64_t c = weight.cols();
  const int64_t in = weight.rows() / kernel;
  out.push_back({name + ".weight", ParamLayout::kConv1d, {c, in, kernel}, nullptr, &weight});
  out.push_back({name + ".bias", ParamLayout::kVector, {c}, &bias, nullptr});
  CollectLayerNorm(name + ".norm", norm, out);
}

template <typename T>
RowMatrixT<T> Conv1dForward(const Conv1dLayerT<T>& layer, const RowMatrixT<T>& x, int items,
                            int length, Conv1dTape<T>* tape) {
  const Eigen::Index c = x.cols();
  const int k = layer.kernel;
  const int pad = k / 2;
  const int out_length = (length + 1) / 2;
  // im2col: output step o of item i reads input steps 2o - pad + j, j < k.
  RowMatrixT<T> columns = RowMatrixT<T>::Zero(static_cast<Eigen::Index>(items) * out_length, k * c);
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
  RowMatrixT<T> y(columns.rows(), layer.weight.cols());
  ForEachRowChunk(columns.rows(), kRowChunk, [&](int64_t begin, int64_t end) {
    auto rows = y.middleRows(begin, end - begin);
    MultiplyRows(columns.middleRows(begin, end - begin), layer.weight,
                 ForwardBf16<T>(layer.bf16, layer.weight), rows);
    rows.rowwise() += layer.bias.transpose();
  });
  LayerNormRows(y, layer.norm, tape ? &tape->norm : nullptr);
  ReluInPlace(y);
  if (tape != nullptr) {
    tape->columns = std::move(columns);
    tape->output = y;
  }
  return y;
}

template <typename T>
RowMatrixT<T> Conv1dBackward(const Conv1dLayerT<T>& layer, const Conv1dTape<T>& tape,
                             const RowMatrixT<T>& grad_output, int items, int length,
                             Conv1dLayerT<T>& grad) {
  const int k = layer.kernel;
  const Eigen::Index c = layer.weight.rows() / k;
  const int pad = k / 2;
  const int out_length = (length + 1) / 2;
  RowMatrixT<T> grad_y = grad_output;
  ReluBackwardInPlace(tape.output, grad_y);
  LayerNormBackward(layer.norm, tape.norm, grad_y, grad.norm);
  AddTransposedProduct<T>(tape.columns, grad_y, grad.weight,
                          Usable<T>(layer.bf16, layer.weight) != nullptr);
  AddColumnSums(grad_y, grad.bias);
  const RowMatrixT<T> grad_columns =
      TimesTransposed(grad_y, layer.weight, TransposedBf16<T>(layer.bf16, layer.weight));
  // col2im, the im2col's loops with the copy turned around.
  RowMatrixT<T> grad_x = RowMatrixT<T>::Zero(static_cast<Eigen::Index>(items) * length, c);
  for (int i = 0; i < items; ++i) {
    for (int o = 0; o < out_length; ++o) {
      for (int j = 0; j < k; ++j) {
        const int t = 2 * o - pad + j;
        if (t < 0 || t >= length) continue;
        grad_x.row(static_cast<Eigen::Index>(i) * length + t) +=
            grad_columns.block(static_cast<Eigen::Index>(i) * out_length + o, j * c, 1, c);
      }
    }
  }
  return grad_x;
}

template <typename T>
ShortcutWeightsT<T> ShortcutWeightsT<T>::Allocate(int channels, int kernel, int sequence_length) {
  ShortcutWeightsT w;
  w.pool = LanePoolWeightsT<T>::Allocate(channels);
  const std::vector<int> lengths = CnnLengths(sequence_length);
  for (size_t l = 1; l < lengths.size(); ++l) {
    w.cnn.push_back(Conv1dLayerT<T>::Allocate(channels, kernel));
  }
  return w;
}

template <typename T>
void ShortcutWeightsT<T>::Collect(const std::string& name, std::vector<ParamRefT<T>>& out) {
  pool.Collect(name + ".pool", out);
  for (size_t l = 0; l < cnn.size(); ++l) cnn[l].Collect(name + ".cnn" + std::to_string(l), out);
}

template <typename T>
RowMatrixT<T> ShortcutForward(const ShortcutWeightsT<T>& w, const RowMatrixT<T>& node_features,
                              const PoolPairs& pairs, const std::vector<uint8_t>& valid,
                              int items, int length, ShortcutTape<T>* tape) {
  RowMatrixT<T> x = LanePoolForward(w.pool, node_features, pairs, tape ? &tape->pool : nullptr);
  if (!valid.empty()) {
    for (Eigen::Index r = 0; r < x.rows(); ++r) {
      if (!valid[r]) x.row(r).setZero();
    }
  }
  if (tape != nullptr) tape->cnn.resize(w.cnn.size());
  for (size_t l = 0; l < w.cnn.size(); ++l) {
    x = Conv1dForward(w.cnn[l], x, items, length, tape ? &tape->cnn[l] : nullptr);
    length = (length + 1) / 2;
  }
  RowMatrixT<T> last(items, x.cols());
  for (int i = 0; i < items; ++i) last.row(i) = x.row(static_cast<Eigen::Index>(i) * length + length - 1);
  return last;
}

template <typename T>
RowMatrixT<T> ShortcutBackward(const ShortcutWeightsT<T>& w, const PoolPairs& pairs,
                               const std::vector<uint8_t>& valid, int items, int length,
                               const ShortcutTape<T>& tape, const RowMatrixT<T>& grad_output,
                               ShortcutWeightsT<T>& grad) {
  std::vector<int> lengths = {length};  // Each CNN layer's input length.
  for (size_t l = 0; l < w.cnn.size(); ++l) lengths.push_back((lengths.back() + 1) / 2);
  const int last_length = lengths.back();
  RowMatrixT<T> grad_x =
      RowMatrixT<T>::Zero(static_cast<Eigen::Index>(items) * last_length, grad_output.cols());
  for (int i = 0; i < items; ++i) {
    grad_x.row(static_cast<Eigen::Index>(i) * last_length + last_length - 1) = grad_output.row(i);
  }
  for (size_t l = w.cnn.size(); l-- > 0;) {
    grad_x = Conv1dBackward(w.cnn[l], tape.cnn[l], grad_x, items, lengths[l], grad.cnn[l]);
  }
  if (!valid.empty()) {
    for (Eigen::Index r = 0; r < grad_x.rows(); ++r) {
      if (!valid[r]) grad_x.row(r).setZero();
    }
  }
  return LanePoolBackward(w.pool, pairs, tape.pool, grad_x, grad.pool);
}

template <typename T>
LaneConvWeightsT<T> AllocateLaneConv(int channels, int relations) {
  LaneConvWeightsT<T> w;
  w.stacked = RowMatrixT<T>::Zero((relations + 1) * channels, channels);
  w.norm1 = AllocateLayerNorm<T>(channels);
  w.out = RowMatrixT<T>::Zero(channels, channels);
  w.norm2 = AllocateLayerNorm<T>(channels);
  return w;
}

template <typename T>
void CollectLaneConv(const std::string& name, LaneConvWeightsT<T>& w,
                     std::vector<ParamRefT<T>>& out) {
  const int64_t c = w.out.cols();
  out.push_back({name + ".fuse.weight", ParamLayout::kLinear, {c, w.stacked.rows()}, nullptr,
                 &w.stacked});
  CollectLayerNorm(name + ".norm1", w.norm1, out);
  out.push_back({name + ".out.weight", ParamLayout::kLinear, {c, c}, nullptr, &w.out});
  CollectLayerNorm(name + ".norm2", w.norm2, out);
}

#define LANERCNN_INSTANTIATE_LAYERS(T)                                                           \
  template struct LinearT<T>;                                                                    \
  template struct Mlp2T<T>;                                                                      \
  template struct LanePoolWeightsT<T>;                                                           \
  template struct Conv1dLayerT<T>;                                                               \
  template struct ShortcutWeightsT<T>;                                                           \
  template RowMatrixT<T> LinearBackward(const LinearT<T>&, const RowMatrixT<T>&,                 \
                                        const RowMatrixT<T>&, LinearT<T>&);                      \
  template LayerNormWeightsT<T> AllocateLayerNorm<T>(int);                                       \
  template void CollectLayerNorm(const std::string&, LayerNormWeightsT<T>&,                      \
                                 std::vector<ParamRefT<T>>&);                                    \
  template RowMatrixT<T> Mlp2Backward(const Mlp2T<T>&, const Mlp2Tape<T>&, const RowMatrixT<T>&, \
                                      Mlp2T<T>&);                                                \
  template RowMatrixT<T> LanePoolForward(const LanePoolWeightsT<T>&, const RowMatrixT<T>&,       \
                                         const PoolPairs&, LanePoolTape<T>*);                    \
  template RowMatrixT<T> LanePoolBackward(const LanePoolWeightsT<T>&, const PoolPairs&,          \
                                          const LanePoolTape<T>&, const RowMatrixT<T>&,          \
                                          LanePoolWeightsT<T>&);                                 \
  template RowMatrixT<T> Conv1dForward(const Conv1dLayerT<T>&, const RowMatrixT<T>&, int, int,   \
                                       Conv1dTape<T>*);                                          \
  template RowMatrixT<T> Conv1dBackward(const Conv1dLayerT<T>&, const Conv1dTape<T>&,            \
                                        const RowMatrixT<T>&, int, int, Conv1dLayerT<T>&);       \
  template RowMatrixT<T> ShortcutForward(const ShortcutWeightsT<T>&, const RowMatrixT<T>&,       \
                                         const PoolPairs&, const std::vector<uint8_t>&, int,     \
                                         int, ShortcutTape<T>*);                                 \
  template RowMatrixT<T> ShortcutBackward(const ShortcutWeightsT<T>&, const PoolPairs&,          \
                                          const std::vector<uint8_t>&, int, int,                 \
                                          const ShortcutTape<T>&, const RowMatrixT<T>&,          \
                                          ShortcutWeightsT<T>&);                                 \
  template LaneConvWeightsT<T> AllocateLaneConv<T>(int, int);                                    \
  template void CollectLaneConv(const std::string&, LaneConvWeightsT<T>&,                        \
                                std::vector<ParamRefT<T>>&);
LANERCNN_INSTANTIATE_LAYERS(float)
LANERCNN_INSTANTIATE_LAYERS(double)
#undef LANERCNN_INSTANTIATE_LAYERS

}  // namespace lanercnn::model
