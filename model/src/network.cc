#include "lanercnn/model/network.h"

#include <cmath>
#include <cstring>
#include <random>

#include "absl/strings/str_format.h"
#include "lanercnn/model/scene_input.h"

namespace lanercnn::model {
namespace {

NetworkBlock AllocateBlock(const ModelConfig& c) {
  NetworkBlock b;
  for (int j = 0; j < c.convs_per_block; ++j) b.convs.push_back(AllocateLaneConv(c.channels, c.num_relations()));
  if (c.use_shortcut) b.shortcut = ShortcutWeights::Allocate(c.channels, c.cnn_kernel, c.past_vectors());
  return b;
}

void CollectBlocks(const std::string& name, std::vector<NetworkBlock>& blocks, bool shortcut,
                   std::vector<ParamRef>& out) {
  for (size_t b = 0; b < blocks.size(); ++b) {
    const std::string prefix = absl::StrFormat("%s.block%d", name, b);
    for (size_t j = 0; j < blocks[b].convs.size(); ++j) {
      CollectLaneConv(absl::StrFormat("%s.conv%d", prefix, j), blocks[b].convs[j], out);
    }
    if (shortcut) blocks[b].shortcut.Collect(prefix + ".shortcut", out);
  }
}

// Adds each actor's shortcut embedding to every node of its RoI.
void ApplyShortcut(const ShortcutWeights& w, const SceneInput& in, RowMatrix& f) {
  const int pv = in.config.past_vectors();
  const RowMatrix g = ShortcutForward(w, f, in.shortcut_pairs, in.shortcut_valid,
                                      static_cast<int>(in.actors.size()), pv);
  for (size_t a = 0; a < in.actors.size(); ++a) {
    f.middleRows(in.actors[a].first_node, in.actors[a].num_nodes).rowwise() += g.row(a);
  }
}

absl::Status RunBlocks(const std::vector<NetworkBlock>& blocks, const SceneInput& in,
                       const IncomingEdges& graph, bool shortcut, RowMatrix& f) {
  for (const NetworkBlock& b : blocks) {
    for (const LaneConvWeights& conv : b.convs) {
      if (absl::Status s = LaneConvForward(conv, graph, f); !s.ok()) return s;
    }
    if (shortcut) ApplyShortcut(b.shortcut, in, f);
  }
  return absl::OkStatus();
}

}  // namespace

NetworkWeights NetworkWeights::Allocate(const ModelConfig& c) {
  NetworkWeights w;
  w.config = c;
  const int ch = c.channels;
  w.input_fc1 = Linear::Allocate(c.node_feature_dim(), ch, true);
  w.input_norm1 = AllocateLayerNorm(ch);
  w.input_fc2 = Linear::Allocate(ch, ch, true);
  w.input_norm2 = AllocateLayerNorm(ch);
  for (int b = 0; b < c.encoder_blocks; ++b) w.encoder.push_back(AllocateBlock(c));
  if (c.use_interactor) {
    w.gather = LanePoolWeights::Allocate(ch);
    for (int j = 0; j < c.interactor_convs; ++j) {
      w.interactor.push_back(AllocateLaneConv(ch, c.num_relations()));
    }
    w.scatter = LanePoolWeights::Allocate(ch);
  }
  for (int b = 0; b < c.decoder_blocks; ++b) w.decoder.push_back(AllocateBlock(c));
  w.cls_head = Mlp2::Allocate(ch, ch, 1);
  w.reg_head = Mlp2::Allocate(ch, ch, 4);
  if (c.use_refinement) {
    w.refine_shortcut = ShortcutWeights::Allocate(ch, c.cnn_kernel, c.future_steps);
    w.refine_head = Mlp2::Allocate(ch, ch, 2 * c.future_steps);
  }
  return w;
}

std::vector<ParamRef> NetworkWeights::Parameters() {
  std::vector<ParamRef> out;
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

int64_t NetworkWeights::NumParameters() {
  int64_t n = 0;
  for (const ParamRef& p : Parameters()) {
    int64_t k = 1;
    for (int64_t d : p.torch_shape) k *= d;
    n += k;
  }
  return n;
}

NetworkWeights NetworkWeights::Random(const ModelConfig& config, uint32_t seed) {
  NetworkWeights w = Allocate(config);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (ParamRef& p : w.Parameters()) {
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

absl::StatusOr<NetworkWeights> NetworkWeights::Load(const std::string& path) {
  auto file = SafetensorsFile::Load(path);
  if (!file.ok()) return file.status();
  return FromSafetensors(*file);
}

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

absl::StatusOr<NetworkOutput> NetworkForward(const NetworkWeights& w, const SceneInput& in) {
  const ModelConfig& c = w.config;
  if (in.node_features.cols() != c.node_feature_dim()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "node features have %d columns, the model expects %d", in.node_features.cols(),
        c.node_feature_dim()));
  }
  if (in.config.past_steps != c.past_steps || in.config.num_scales != c.num_scales) {
    return absl::InvalidArgumentError("scene input was encoded with a different model config");
  }
  auto roi_graph = CompileIncoming(in.roi_graph);
  if (!roi_graph.ok()) return roi_graph.status();
  NetworkOutput out;
  RowMatrix f = w.input_fc1.Apply(in.node_features);
  LayerNormRows(f, w.input_norm1);
  ReluInPlace(f);
  f = w.input_fc2.Apply(f);
  LayerNormRows(f, w.input_norm2);
  ReluInPlace(f);

  if (absl::Status s = RunBlocks(w.encoder, in, *roi_graph, c.use_shortcut, f); !s.ok()) return s;
  if (c.use_interactor && in.num_nodes() > 0) {
    auto global_graph = CompileIncoming(in.global_graph);
    if (!global_graph.ok()) return global_graph.status();
    RowMatrix global = LanePoolForward(w.gather, f, in.gather_pairs);
    for (const LaneConvWeights& conv : w.interactor) {
      if (absl::Status s = LaneConvForward(conv, *global_graph, global); !s.ok()) return s;
    }
    f += LanePoolForward(w.scatter, global, in.scatter_pairs);
  }
  if (absl::Status s = RunBlocks(w.decoder, in, *roi_graph, c.use_shortcut, f); !s.ok()) return s;

  const RowMatrix logits = w.cls_head.Apply(f);
  out.goal_logits = Eigen::Map<const Eigen::VectorXf>(logits.data(), logits.rows());
  out.goal_residuals = w.reg_head.Apply(f);
  out.node_features = std::move(f);
  return out;
}

RowMatrix RefineForward(const NetworkWeights& w, const RowMatrix& node_features,
                        const PoolPairs& pairs, int items) {
  const RowMatrix g =
      ShortcutForward(w.refine_shortcut, node_features, pairs, {}, items, w.config.future_steps);
  return w.refine_head.Apply(g);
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

}  // namespace lanercnn::model
