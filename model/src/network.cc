#include "lanercnn/model/network.h"

#include <cmath>
#include <cstring>
#include <random>
#include <type_traits>

#include "absl/strings/str_format.h"
#include "kernels.h"
#include "lanercnn/model/bf16_products.h"
#include "lanercnn/model/scene_input.h"

namespace lanercnn::model {
namespace {

template <typename T>
NetworkBlockT<T> AllocateBlock(const ModelConfig& c) {
  NetworkBlockT<T> b;
  for (int j = 0; j < c.convs_per_block; ++j) {
    b.convs.push_back(AllocateLaneConv<T>(c.channels, c.num_relations()));
  }
  if (c.use_shortcut) {
    b.shortcut = ShortcutWeightsT<T>::Allocate(c.channels, c.cnn_kernel, c.past_vectors());
  }
  return b;
}

template <typename T>
void CollectBlocks(const std::string& name, std::vector<NetworkBlockT<T>>& blocks, bool shortcut,
                   std::vector<ParamRefT<T>>& out) {
  for (size_t b = 0; b < blocks.size(); ++b) {
    const std::string prefix = absl::StrFormat("%s.block%d", name, b);
    for (size_t j = 0; j < blocks[b].convs.size(); ++j) {
      CollectLaneConv(absl::StrFormat("%s.conv%d", prefix, j), blocks[b].convs[j], out);
    }
    if (shortcut) blocks[b].shortcut.Collect(prefix + ".shortcut", out);
  }
}

}  // namespace

template <typename T>
NetworkWeightsT<T> NetworkWeightsT<T>::Allocate(const ModelConfig& c) {
  NetworkWeightsT w;
  w.config = c;
  const int ch = c.channels;
  w.input_fc1 = LinearT<T>::Allocate(c.node_feature_dim(), ch, true);
  w.input_norm1 = AllocateLayerNorm<T>(ch);
  w.input_fc2 = LinearT<T>::Allocate(ch, ch, true);
  w.input_norm2 = AllocateLayerNorm<T>(ch);
  for (int b = 0; b < c.encoder_blocks; ++b) w.encoder.push_back(AllocateBlock<T>(c));
  if (c.use_interactor) {
    w.gather = LanePoolWeightsT<T>::Allocate(ch);
    for (int j = 0; j < c.interactor_convs; ++j) {
      w.interactor.push_back(AllocateLaneConv<T>(ch, c.num_relations()));
    }
    w.scatter = LanePoolWeightsT<T>::Allocate(ch);
  }
  for (int b = 0; b < c.decoder_blocks; ++b) w.decoder.push_back(AllocateBlock<T>(c));
  w.cls_head = Mlp2T<T>::Allocate(ch, ch, 1);
  w.reg_head = Mlp2T<T>::Allocate(ch, ch, 4);
  if (c.use_refinement) {
    w.refine_shortcut = ShortcutWeightsT<T>::Allocate(ch, c.cnn_kernel, c.future_steps);
    w.refine_head = Mlp2T<T>::Allocate(ch, ch, 2 * c.future_steps);
  }
  return w;
}

template <typename T>
std::vector<ParamRefT<T>> NetworkWeightsT<T>::Parameters() {
  std::vector<ParamRefT<T>> out;
  input_fc1.Collect("input.fc1", out);
  CollectLayerNorm("input.norm1", input_norm1, out);
  input_fc2.Collect("input.fc2", out);
  CollectLayerNorm("input.norm2", input_norm2, out);
  CollectBlocks("encoder", encoder, config.use_shortcut, out);
  if (config.use_interactor) {
    gather.Collect("interactor.gather", out);
    for (size_t j = 0; j < interactor.size(); ++j) {
      CollectLaneConv(absl::StrFormat("interactor.conv%d", j), interactor[j], out);
    }
    scatter.Collect("interactor.scatter", out);
  }
  CollectBlocks("decoder", decoder, config.use_shortcut, out);
  cls_head.Collect("head.cls", out);
  reg_head.Collect("head.reg", out);
  if (config.use_refinement) {
    refine_shortcut.Collect("refine.shortcut", out);
    refine_head.Collect("refine.head", out);
  }
  return out;
}

template <typename T>
int64_t NetworkWeightsT<T>::NumParameters() {
  int64_t n = 0;
  for (const ParamRefT<T>& p : Parameters()) {
    int64_t k = 1;
    for (int64_t d : p.torch_shape) k *= d;
    n += k;
  }
  return n;
}

template <typename T>
NetworkWeightsT<T> NetworkWeightsT<T>::Random(const ModelConfig& config, uint32_t seed) {
  NetworkWeightsT w = Allocate(config);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (ParamRefT<T>& p : w.Parameters()) {
    if (p.layout == ParamLayout::kVector) {
      // LayerNorm gains sit near 1, every other vector near 0.
      const bool gain = p.name.ends_with(".weight");
      for (Eigen::Index i = 0; i < p.vector->size(); ++i) {
        (*p.vector)[i] = gain ? 1.f + 0.1f * u(rng) : 0.1f * u(rng);
      }
    } else {
      // Uniform with variance 1 / fan_in keeps activations O(1) (LeCun).
      const float scale = std::sqrt(3.f / static_cast<float>(p.matrix->rows()));
      for (Eigen::Index i = 0; i < p.matrix->size(); ++i) p.matrix->data()[i] = scale * u(rng);
    }
  }
  return w;
}

template <typename T>
NetworkWeightsT<T> ZerosLike(const NetworkWeightsT<T>& like) {
  NetworkWeightsT<T> zeros = like;
  // A gradient holder multiplies nothing: it does not keep the weights' bf16 copies.
  if constexpr (std::is_same_v<T, float>) DropBf16Products(zeros);
  for (ParamRefT<T>& p : zeros.Parameters()) {
    if (p.vector != nullptr) {
      p.vector->setZero();
    } else {
      p.matrix->setZero();
    }
  }
  return zeros;
}

void ReadTorchLayout(const ParamRef& p, const std::vector<float>& v) {
  switch (p.layout) {
    case ParamLayout::kVector:
      *p.vector = Eigen::Map<const Eigen::VectorXf>(v.data(), static_cast<Eigen::Index>(v.size()));
      break;
    case ParamLayout::kLinear: {
      const Eigen::Index out = p.torch_shape[0], in = p.torch_shape[1];
      *p.matrix = Eigen::Map<const RowMatrix>(v.data(), out, in).transpose();
      break;
    }
    case ParamLayout::kConv1d: {
      const int64_t out = p.torch_shape[0], in = p.torch_shape[1], k = p.torch_shape[2];
      p.matrix->resize(k * in, out);
      for (int64_t o = 0; o < out; ++o)
        for (int64_t i = 0; i < in; ++i)
          for (int64_t j = 0; j < k; ++j) (*p.matrix)(j * in + i, o) = v[(o * in + i) * k + j];
      break;
    }
  }
}

std::vector<float> WriteTorchLayout(const ParamRef& p) {
  std::vector<float> v;
  switch (p.layout) {
    case ParamLayout::kVector:
      v.assign(p.vector->data(), p.vector->data() + p.vector->size());
      break;
    case ParamLayout::kLinear: {
      const Eigen::Index out = p.torch_shape[0], in = p.torch_shape[1];
      v.resize(static_cast<size_t>(out * in));
      Eigen::Map<RowMatrix>(v.data(), out, in) = p.matrix->transpose();
      break;
    }
    case ParamLayout::kConv1d: {
      const int64_t out = p.torch_shape[0], in = p.torch_shape[1], k = p.torch_shape[2];
      v.resize(static_cast<size_t>(out * in * k));
      for (int64_t o = 0; o < out; ++o)
        for (int64_t i = 0; i < in; ++i)
          for (int64_t j = 0; j < k; ++j) v[(o * in + i) * k + j] = (*p.matrix)(j * in + i, o);
      break;
    }
  }
  return v;
}

template <>
absl::StatusOr<NetworkWeights> NetworkWeights::FromSafetensors(const SafetensorsFile& file) {
  auto json = file.ConfigJson();
  if (!json.ok()) return json.status();
  auto config = ModelConfig::FromJson(*json);
  if (!config.ok()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: %s", file.file_name(), config.status().message()));
  }
  if (absl::Status s = CheckTensors(file, ExpectedTensors(*config)); !s.ok()) return s;
  NetworkWeights w = Allocate(*config);
  for (ParamRef& p : w.Parameters()) {
    auto values = file.ReadFloats(p.name, p.torch_shape);
    if (!values.ok()) return values.status();
    for (float x : *values) {
      if (!std::isfinite(x)) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "%s: tensor %s holds a non-finite value", file.file_name(), p.name));
      }
    }
    ReadTorchLayout(p, *values);
  }
  return w;
}

template <>
absl::StatusOr<NetworkWeights> NetworkWeights::Load(const std::string& path) {
  auto file = SafetensorsFile::Load(path);
  if (!file.ok()) return file.status();
  return FromSafetensors(*file);
}

template <>
absl::Status NetworkWeights::AddTo(SafetensorsWriter& writer) {
  for (ParamRef& p : Parameters()) {
    const std::vector<float> v = WriteTorchLayout(p);
    std::string bytes(v.size() * sizeof(float), '\0');
    std::memcpy(bytes.data(), v.data(), bytes.size());
    if (absl::Status s = writer.AddTensor(p.name, DType::kF32, p.torch_shape, std::move(bytes));
        !s.ok()) {
      return s;
    }
  }
  writer.SetConfigJson(config.ToJson());
  return absl::OkStatus();
}

namespace {

// The input features in the pass's scalar type: the float matrix itself, or
// a widened copy for the double checks.
template <typename T>
const RowMatrixT<T>& InScalar(const RowMatrix& features, [[maybe_unused]] RowMatrixT<T>& widened) {
  if constexpr (std::is_same_v<T, float>) {
    return features;
  } else {
    widened = features.template cast<T>();
    return widened;
  }
}

// Adds each actor's shortcut embedding to every node of its RoI.
template <typename T>
void AddShortcut(const ShortcutWeightsT<T>& w, const SceneInput& in, RowMatrixT<T>& f,
                 ShortcutTape<T>* tape) {
  const RowMatrixT<T> g =
      ShortcutForward(w, f, in.shortcut_pairs, in.shortcut_valid,
                      static_cast<int>(in.actors.size()), in.config.past_vectors(), tape);
  for (size_t a = 0; a < in.actors.size(); ++a) {
    f.middleRows(in.actors[a].first_node, in.actors[a].num_nodes).rowwise() += g.row(a);
  }
}

// AddShortcut's backward: an actor's embedding went to all its nodes, so its
// gradient is the sum of theirs (a RoI without nodes sends it none), and the
// shortcut's own input gradient joins the skip's.
template <typename T>
void AddShortcutBackward(const ShortcutWeightsT<T>& w, const SceneInput& in,
                         const ShortcutTape<T>& tape, RowMatrixT<T>& grad_f,
                         ShortcutWeightsT<T>& grad) {
  const auto actors = static_cast<Eigen::Index>(in.actors.size());
  RowMatrixT<T> grad_g = RowMatrixT<T>::Zero(actors, grad_f.cols());
  for (Eigen::Index a = 0; a < actors; ++a) {
    // A block of an empty matrix offsets its null data pointer (undefined).
    if (in.actors[a].num_nodes == 0) continue;
    grad_g.row(a) =
        grad_f.middleRows(in.actors[a].first_node, in.actors[a].num_nodes).colwise().sum();
  }
  grad_f += ShortcutBackward(w, in.shortcut_pairs, in.shortcut_valid, static_cast<int>(actors),
                             in.config.past_vectors(), tape, grad_g, grad);
}

template <typename T>
absl::Status RunBlocks(const std::vector<NetworkBlockT<T>>& blocks, const SceneInput& in,
                       const IncomingEdges& graph, bool shortcut, RowMatrixT<T>& f,
                       std::vector<NetworkBlockTape<T>>* tapes) {
  if (tapes != nullptr) tapes->resize(blocks.size());
  for (size_t b = 0; b < blocks.size(); ++b) {
    NetworkBlockTape<T>* tape = tapes != nullptr ? &(*tapes)[b] : nullptr;
    if (tape != nullptr) tape->convs.resize(blocks[b].convs.size());
    for (size_t j = 0; j < blocks[b].convs.size(); ++j) {
      if (absl::Status s = LaneConvForward(blocks[b].convs[j], graph, f,
                                           tape != nullptr ? &tape->convs[j] : nullptr);
          !s.ok()) {
        return s;
      }
    }
    if (shortcut) {
      AddShortcut(blocks[b].shortcut, in, f, tape != nullptr ? &tape->shortcut : nullptr);
    }
  }
  return absl::OkStatus();
}

template <typename T>
absl::Status RunBlocksBackward(const std::vector<NetworkBlockT<T>>& blocks, const SceneInput& in,
                               const IncomingEdges& graph, const IncomingEdges& reversed,
                               bool shortcut, const std::vector<NetworkBlockTape<T>>& tapes,
                               RowMatrixT<T>& grad_f, std::vector<NetworkBlockT<T>>& grads) {
  for (size_t b = blocks.size(); b-- > 0;) {
    if (shortcut) {
      AddShortcutBackward(blocks[b].shortcut, in, tapes[b].shortcut, grad_f, grads[b].shortcut);
    }
    for (size_t j = blocks[b].convs.size(); j-- > 0;) {
      if (absl::Status s = LaneConvBackward(blocks[b].convs[j], graph, reversed, tapes[b].convs[j],
                                            grad_f, grads[b].convs[j]);
          !s.ok()) {
        return s;
      }
    }
  }
  return absl::OkStatus();
}

template <typename T>
bool BlockTapesFit(const std::vector<NetworkBlockT<T>>& blocks,
                   const std::vector<NetworkBlockTape<T>>& tapes, bool shortcut) {
  if (tapes.size() != blocks.size()) return false;
  for (size_t b = 0; b < blocks.size(); ++b) {
    if (tapes[b].convs.size() != blocks[b].convs.size()) return false;
    if (shortcut && tapes[b].shortcut.cnn.size() != blocks[b].shortcut.cnn.size()) return false;
  }
  return true;
}

// The backward passes trust every gradient tensor's shape, so a holder of
// another config is turned away first. Parameters() is non-const only
// because its refs are writable; this reads nothing but shapes.
template <typename T>
absl::Status CheckShapedLike(const NetworkWeightsT<T>& w, NetworkWeightsT<T>& grad,
                             const char* what) {
  const std::vector<ParamRefT<T>> expected = const_cast<NetworkWeightsT<T>&>(w).Parameters();
  const std::vector<ParamRefT<T>> got = grad.Parameters();
  if (expected.size() != got.size()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: the gradient holder has %d tensors, the weights %d", what, got.size(),
                        expected.size()));
  }
  for (size_t i = 0; i < got.size(); ++i) {
    const ParamRefT<T>& e = expected[i];
    const ParamRefT<T>& g = got[i];
    const bool same = e.name == g.name && (e.vector != nullptr) == (g.vector != nullptr) &&
                      (e.vector != nullptr ? e.vector->size() == g.vector->size()
                                           : e.matrix->rows() == g.matrix->rows() &&
                                                 e.matrix->cols() == g.matrix->cols());
    if (!same) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: the gradient holder is not shaped like the weights at %s", what, e.name));
    }
  }
  return absl::OkStatus();
}

}  // namespace

template <typename T>
absl::StatusOr<NetworkOutputT<T>> NetworkForward(const NetworkWeightsT<T>& w, const SceneInput& in,
                                                 NetworkTape<T>* tape) {
  const ModelConfig& c = w.config;
  if (in.node_features.cols() != c.node_feature_dim()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "node features have %d columns, the model expects %d", in.node_features.cols(),
        c.node_feature_dim()));
  }
  if (in.config.past_steps != c.past_steps || in.config.num_scales != c.num_scales) {
    return absl::InvalidArgumentError("scene input was encoded with a different model config");
  }
  auto compiled_roi = CompileIncoming(in.roi_graph);
  if (!compiled_roi.ok()) return compiled_roi.status();
  const IncomingEdges* roi_graph = &*compiled_roi;
  if (tape != nullptr) {
    tape->num_nodes = in.num_nodes();
    tape->roi_graph = *std::move(compiled_roi);
    roi_graph = &tape->roi_graph;
    tape->ran_interactor = false;
    tape->global_graph = {};
  }
  NetworkOutputT<T> out;
  RowMatrixT<T> widened;
  RowMatrixT<T> f = w.input_fc1.Apply(InScalar<T>(in.node_features, widened));
  LayerNormRows(f, w.input_norm1, tape != nullptr ? &tape->input_norm1 : nullptr);
  ReluInPlace(f);
  const RowMatrixT<T>* hidden = &f;
  if (tape != nullptr) {
    tape->input_hidden = std::move(f);
    hidden = &tape->input_hidden;
  }
  f = w.input_fc2.Apply(*hidden);
  LayerNormRows(f, w.input_norm2, tape != nullptr ? &tape->input_norm2 : nullptr);
  ReluInPlace(f);
  if (tape != nullptr) tape->input_output = f;

  if (absl::Status s = RunBlocks(w.encoder, in, *roi_graph, c.use_shortcut, f,
                                 tape != nullptr ? &tape->encoder : nullptr);
      !s.ok()) {
    return s;
  }
  if (c.use_interactor && in.num_nodes() > 0) {
    auto compiled_global = CompileIncoming(in.global_graph);
    if (!compiled_global.ok()) return compiled_global.status();
    const IncomingEdges* global_graph = &*compiled_global;
    if (tape != nullptr) {
      tape->ran_interactor = true;
      tape->global_graph = *std::move(compiled_global);
      global_graph = &tape->global_graph;
      tape->interactor.resize(w.interactor.size());
    }
    RowMatrixT<T> global =
        LanePoolForward(w.gather, f, in.gather_pairs, tape != nullptr ? &tape->gather : nullptr);
    for (size_t j = 0; j < w.interactor.size(); ++j) {
      if (absl::Status s = LaneConvForward(w.interactor[j], *global_graph, global,
                                           tape != nullptr ? &tape->interactor[j] : nullptr);
          !s.ok()) {
        return s;
      }
    }
    f += LanePoolForward(w.scatter, global, in.scatter_pairs,
                         tape != nullptr ? &tape->scatter : nullptr);
  }
  if (absl::Status s = RunBlocks(w.decoder, in, *roi_graph, c.use_shortcut, f,
                                 tape != nullptr ? &tape->decoder : nullptr);
      !s.ok()) {
    return s;
  }

  const RowMatrixT<T> logits = w.cls_head.Apply(f, tape != nullptr ? &tape->cls_head : nullptr);
  out.goal_logits = Eigen::Map<const VectorT<T>>(logits.data(), logits.rows());
  out.goal_residuals = w.reg_head.Apply(f, tape != nullptr ? &tape->reg_head : nullptr);
  out.node_features = std::move(f);
  return out;
}

template <typename T>
absl::Status NetworkBackward(const NetworkWeightsT<T>& w, const SceneInput& in,
                             const NetworkTape<T>& tape,
                             const std::type_identity_t<VectorT<T>>& d_goal_logits,
                             const std::type_identity_t<RowMatrixT<T>>& d_goal_residuals,
                             const std::type_identity_t<RowMatrixT<T>>& d_node_features,
                             NetworkWeightsT<T>& grad) {
  const ModelConfig& c = w.config;
  const Eigen::Index n = in.num_nodes();
  const Eigen::Index ch = c.channels;
  if (tape.num_nodes != n || tape.roi_graph.num_nodes != n || tape.input_output.rows() != n ||
      tape.input_output.cols() != ch || tape.cls_head.input.rows() != n ||
      tape.reg_head.input.rows() != n || !BlockTapesFit(w.encoder, tape.encoder, c.use_shortcut) ||
      !BlockTapesFit(w.decoder, tape.decoder, c.use_shortcut) ||
      tape.ran_interactor != (c.use_interactor && n > 0) ||
      (tape.ran_interactor && tape.interactor.size() != w.interactor.size())) {
    return absl::InvalidArgumentError("NetworkBackward: the tape is not of this input and weights");
  }
  if ((d_goal_logits.size() != 0 && d_goal_logits.size() != n) ||
      (d_goal_residuals.size() != 0 &&
       (d_goal_residuals.rows() != n || d_goal_residuals.cols() != w.reg_head.fc2.out())) ||
      (d_node_features.size() != 0 &&
       (d_node_features.rows() != n || d_node_features.cols() != ch))) {
    return absl::InvalidArgumentError(
        "NetworkBackward: an output gradient is not shaped like its output");
  }
  if (absl::Status s = CheckShapedLike(w, grad, "NetworkBackward"); !s.ok()) return s;

  RowMatrixT<T> grad_f;
  if (d_node_features.size() != 0) {
    grad_f = d_node_features;
  } else {
    grad_f = RowMatrixT<T>::Zero(n, ch);
  }
  if (d_goal_logits.size() != 0) {
    const RowMatrixT<T> grad_logits = Eigen::Map<const RowMatrixT<T>>(d_goal_logits.data(), n, 1);
    grad_f += Mlp2Backward(w.cls_head, tape.cls_head, grad_logits, grad.cls_head);
  }
  if (d_goal_residuals.size() != 0) {
    grad_f += Mlp2Backward(w.reg_head, tape.reg_head, d_goal_residuals, grad.reg_head);
  }

  const IncomingEdges roi_reversed = ReverseEdges(tape.roi_graph);
  if (absl::Status s = RunBlocksBackward(w.decoder, in, tape.roi_graph, roi_reversed,
                                         c.use_shortcut, tape.decoder, grad_f, grad.decoder);
      !s.ok()) {
    return s;
  }
  if (tape.ran_interactor) {
    // f + scatter(convs(gather(f))): the skip passes grad_f on as it is.
    const IncomingEdges global_reversed = ReverseEdges(tape.global_graph);
    RowMatrixT<T> grad_global =
        LanePoolBackward(w.scatter, in.scatter_pairs, tape.scatter, grad_f, grad.scatter);
    for (size_t j = w.interactor.size(); j-- > 0;) {
      if (absl::Status s = LaneConvBackward(w.interactor[j], tape.global_graph, global_reversed,
                                            tape.interactor[j], grad_global, grad.interactor[j]);
          !s.ok()) {
        return s;
      }
    }
    grad_f += LanePoolBackward(w.gather, in.gather_pairs, tape.gather, grad_global, grad.gather);
  }
  if (absl::Status s = RunBlocksBackward(w.encoder, in, tape.roi_graph, roi_reversed,
                                         c.use_shortcut, tape.encoder, grad_f, grad.encoder);
      !s.ok()) {
    return s;
  }

  ReluBackwardInPlace(tape.input_output, grad_f);
  LayerNormBackward(w.input_norm2, tape.input_norm2, grad_f, grad.input_norm2);
  RowMatrixT<T> grad_hidden =
      LinearBackward(w.input_fc2, tape.input_hidden, grad_f, grad.input_fc2);
  ReluBackwardInPlace(tape.input_hidden, grad_hidden);
  LayerNormBackward(w.input_norm1, tape.input_norm1, grad_hidden, grad.input_norm1);
  // The features are data: fc1 gets its weight gradients, and no input gradient is formed.
  RowMatrixT<T> widened;
  AddTransposedProduct<T>(InScalar<T>(in.node_features, widened), grad_hidden,
                          grad.input_fc1.weight,
                          Usable<T>(w.input_fc1.bf16, w.input_fc1.weight) != nullptr);
  AddColumnSums(grad_hidden, grad.input_fc1.bias);
  return absl::OkStatus();
}

template <typename T>
RowMatrixT<T> RefineForward(const NetworkWeightsT<T>& w, const RowMatrixT<T>& node_features,
                            const PoolPairs& pairs, int items, RefineTape<T>* tape) {
  const RowMatrixT<T> g =
      ShortcutForward(w.refine_shortcut, node_features, pairs, {}, items, w.config.future_steps,
                      tape != nullptr ? &tape->shortcut : nullptr);
  return w.refine_head.Apply(g, tape != nullptr ? &tape->head : nullptr);
}

template <typename T>
absl::StatusOr<RowMatrixT<T>> RefineBackward(const NetworkWeightsT<T>& w,
                                             const RowMatrixT<T>& node_features,
                                             const PoolPairs& pairs, int items,
                                             const RefineTape<T>& tape,
                                             const std::type_identity_t<RowMatrixT<T>>& d_refined,
                                             NetworkWeightsT<T>& grad) {
  const ModelConfig& c = w.config;
  if (!c.use_refinement) {
    return absl::FailedPreconditionError("RefineBackward: the network has no refinement head");
  }
  if (pairs.num_targets != items * c.future_steps || d_refined.rows() != items ||
      d_refined.cols() != w.refine_head.fc2.out() || tape.head.input.rows() != items ||
      tape.shortcut.pool.sources.rows() != node_features.rows() ||
      tape.shortcut.pool.sources.cols() != node_features.cols() ||
      tape.shortcut.cnn.size() != w.refine_shortcut.cnn.size()) {
    return absl::InvalidArgumentError(
        "RefineBackward: the tape, the pairs or the gradient do not fit the proposals");
  }
  if (absl::Status s = CheckShapedLike(w, grad, "RefineBackward"); !s.ok()) return s;
  const RowMatrixT<T> grad_g = Mlp2Backward(w.refine_head, tape.head, d_refined, grad.refine_head);
  return ShortcutBackward(w.refine_shortcut, pairs, {}, items, c.future_steps, tape.shortcut,
                          grad_g, grad.refine_shortcut);
}

namespace {

int64_t LinearFlops(int64_t rows, int64_t in, int64_t out) { return 2 * rows * in * out + rows * out; }
int64_t NormReluFlops(int64_t rows, int64_t c) { return 6 * rows * c; }
int64_t Mlp2Flops(int64_t rows, int64_t in, int64_t hidden, int64_t out) {
  return LinearFlops(rows, in, hidden) + NormReluFlops(rows, hidden) + LinearFlops(rows, hidden, out);
}
int64_t LaneConvFlops(const ModelConfig& c, const GraphRelations& g) {
  const int64_t n = g.num_nodes, ch = c.channels;
  int64_t edges = 0;
  for (const auto& r : g.relations) edges += static_cast<int64_t>(r.size());
  return edges * ch + 2 * n * (c.num_relations() + 1) * ch * ch + NormReluFlops(n, ch) +
         2 * n * ch * ch + NormReluFlops(n, ch) + n * ch;
}
int64_t LanePoolFlops(const ModelConfig& c, int64_t sources, const PoolPairs& pairs) {
  const int64_t ch = c.channels, p = static_cast<int64_t>(pairs.size());
  return 2 * sources * ch * ch + 2 * p * kPoseDim * ch + 2 * p * ch + NormReluFlops(p, ch) +
         LinearFlops(p, ch, ch) + p * ch + Mlp2Flops(pairs.num_targets, ch, ch, ch);
}
int64_t ShortcutFlops(const ModelConfig& c, int64_t sources, const PoolPairs& pairs, int items,
                      int length) {
  int64_t f = LanePoolFlops(c, sources, pairs);
  const std::vector<int> lengths = CnnLengths(length);
  for (size_t l = 1; l < lengths.size(); ++l) {
    const int64_t rows = static_cast<int64_t>(items) * lengths[l];
    f += LinearFlops(rows, c.cnn_kernel * c.channels, c.channels) + NormReluFlops(rows, c.channels);
  }
  return f;
}

}  // namespace

int64_t NetworkFlops(const ModelConfig& c, const SceneInput& in) {
  const int64_t n = in.num_nodes(), ch = c.channels;
  int64_t f = Mlp2Flops(n, c.node_feature_dim(), ch, ch) + NormReluFlops(n, ch);
  const int64_t blocks = c.encoder_blocks + c.decoder_blocks;
  f += blocks * c.convs_per_block * LaneConvFlops(c, in.roi_graph);
  if (c.use_shortcut) {
    f += blocks * (ShortcutFlops(c, n, in.shortcut_pairs, static_cast<int>(in.actors.size()),
                                 c.past_vectors()) +
                   n * ch);
  }
  if (c.use_interactor && n > 0) {
    f += LanePoolFlops(c, n, in.gather_pairs) +
         c.interactor_convs * LaneConvFlops(c, in.global_graph) +
         LanePoolFlops(c, static_cast<int64_t>(in.global_nodes.size()), in.scatter_pairs) + n * ch;
  }
  f += Mlp2Flops(n, ch, ch, 1) + Mlp2Flops(n, ch, ch, 4);
  return f;
}

int64_t RefineFlops(const ModelConfig& c, int64_t num_nodes, const PoolPairs& pairs, int items) {
  return ShortcutFlops(c, num_nodes, pairs, items, c.future_steps) +
         Mlp2Flops(items, c.channels, c.channels, 2 * c.future_steps);
}

#define LANERCNN_INSTANTIATE_NETWORK(T)                                                          \
  template struct NetworkWeightsT<T>;                                                            \
  template NetworkWeightsT<T> ZerosLike(const NetworkWeightsT<T>&);                              \
  template absl::StatusOr<NetworkOutputT<T>> NetworkForward(const NetworkWeightsT<T>&,           \
                                                            const SceneInput&, NetworkTape<T>*); \
  template absl::Status NetworkBackward(const NetworkWeightsT<T>&, const SceneInput&,            \
                                        const NetworkTape<T>&, const VectorT<T>&,                \
                                        const RowMatrixT<T>&, const RowMatrixT<T>&,              \
                                        NetworkWeightsT<T>&);                                    \
  template RowMatrixT<T> RefineForward(const NetworkWeightsT<T>&, const RowMatrixT<T>&,          \
                                       const PoolPairs&, int, RefineTape<T>*);                   \
  template absl::StatusOr<RowMatrixT<T>> RefineBackward(                                         \
      const NetworkWeightsT<T>&, const RowMatrixT<T>&, const PoolPairs&, int,                    \
      const RefineTape<T>&, const RowMatrixT<T>&, NetworkWeightsT<T>&);
LANERCNN_INSTANTIATE_NETWORK(float)
LANERCNN_INSTANTIATE_NETWORK(double)
#undef LANERCNN_INSTANTIATE_NETWORK

}  // namespace lanercnn::model
