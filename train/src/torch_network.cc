#include "lanercnn/train/torch_network.h"

#include <cmath>
#include <map>
#include <random>
#include <set>

#include <torch/torch.h>

#include "absl/strings/str_format.h"
#include "lanercnn/model/safetensors.h"
#include "initial_weights.h"

namespace lanercnn::train {
namespace {

using torch::Tensor;

constexpr double kLayerNormEps = 1e-5;  // LayerNormWeights::epsilon, torch's default.

// Views of the parameter tensors, arranged like the engine's weights.
struct TLinear {
  Tensor weight;  // [out, in]
  Tensor bias;    // [out] or undefined.
};
struct TNorm {
  Tensor weight, bias;
};
struct TMlp2 {
  TLinear fc1;
  TNorm norm;
  TLinear fc2;
};
struct TLanePool {
  TMlp2 a, b;
};
struct TConv {
  Tensor weight;  // [out, in, k]
  Tensor bias;
  TNorm norm;
};
struct TShortcut {
  TLanePool pool;
  std::vector<TConv> cnn;
};
struct TLaneConv {
  Tensor fuse;  // [C, (R + 1) C]
  TNorm norm1;
  Tensor out;   // [C, C]
  TNorm norm2;
};
struct TBlock {
  std::vector<TLaneConv> convs;
  TShortcut shortcut;
};

// Looks tensors up by name and remembers which were used, so a layout that
// forgets or invents a tensor is caught when the network is built.
class Lookup {
 public:
  explicit Lookup(const std::vector<NamedTensor>& params) {
    for (const NamedTensor& p : params) index_[p.name] = p.tensor;
  }
  Tensor Get(const std::string& name) {
    const auto it = index_.find(name);
    if (it == index_.end()) {
      missing_.push_back(name);
      return Tensor();
    }
    used_.insert(name);
    return it->second;
  }
  TLinear Linear(const std::string& n, bool bias = true) {
    return {Get(n + ".weight"), bias ? Get(n + ".bias") : Tensor()};
  }
  TNorm Norm(const std::string& n) { return {Get(n + ".weight"), Get(n + ".bias")}; }
  TMlp2 Mlp2(const std::string& n) { return {Linear(n + ".fc1"), Norm(n + ".norm"), Linear(n + ".fc2")}; }
  TLanePool Pool(const std::string& n) { return {Mlp2(n + ".a"), Mlp2(n + ".b")}; }
  TShortcut Shortcut(const std::string& n, int layers) {
    TShortcut s;
    s.pool = Pool(n + ".pool");
    for (int l = 0; l < layers; ++l) {
      const std::string c = absl::StrFormat("%s.cnn%d", n, l);
      s.cnn.push_back({Get(c + ".weight"), Get(c + ".bias"), Norm(c + ".norm")});
    }
    return s;
  }
  TLaneConv LaneConv(const std::string& n) {
    return {Get(n + ".fuse.weight"), Norm(n + ".norm1"), Get(n + ".out.weight"), Norm(n + ".norm2")};
  }
  absl::Status Check() const {
    if (!missing_.empty()) {
      return absl::InternalError("TorchNetwork: no tensor named " + missing_.front());
    }
    if (used_.size() != index_.size()) {
      for (const auto& [name, t] : index_) {
        if (!used_.count(name)) return absl::InternalError("TorchNetwork: unused tensor " + name);
      }
    }
    return absl::OkStatus();
  }

 private:
  std::map<std::string, Tensor> index_;
  std::set<std::string> used_;
  std::vector<std::string> missing_;
};

Tensor ApplyLinear(const TLinear& l, const Tensor& x) {
  return l.bias.defined() ? torch::linear(x, l.weight, l.bias) : torch::matmul(x, l.weight.t());
}
Tensor ApplyNorm(const TNorm& n, const Tensor& x) {
  return torch::layer_norm(x, {x.size(-1)}, n.weight, n.bias, kLayerNormEps);
}
Tensor ApplyMlp2(const TMlp2& m, const Tensor& x) {
  return ApplyLinear(m.fc2, torch::relu(ApplyNorm(m.norm, ApplyLinear(m.fc1, x))));
}

// Eq. 2, arranged as LanePoolForward: the feature part of M_a's first layer
// once per source, the pose part per pair, scatter-add per target, then M_b.
Tensor LanePool(const TLanePool& w, const Tensor& sources, const PoolTensors& p) {
  const Tensor& w1 = w.a.fc1.weight;  // [C, C_in + kPoseDim]
  const int64_t c = w1.size(0);
  const int64_t feature_cols = w1.size(1) - model::kPoseDim;
  Tensor pooled = torch::zeros({p.num_targets, c}, sources.options());
  if (p.target.numel() > 0) {
    const Tensor projected = torch::matmul(sources, w1.narrow(1, 0, feature_cols).t());
    Tensor h = projected.index_select(0, p.source) +
               torch::matmul(p.pose, w1.narrow(1, feature_cols, model::kPoseDim).t()) +
               w.a.fc1.bias;
    h = torch::relu(ApplyNorm(w.a.norm, h));
    const Tensor messages = ApplyLinear(w.a.fc2, h);
    pooled = pooled.index_add(0, p.target, messages);
  }
  return ApplyMlp2(w.b, pooled);
}

Tensor LaneConv(const TLaneConv& w, const RelationTensors& g, const Tensor& f) {
  const int64_t c = f.size(1);
  Tensor agg = torch::zeros({g.num_nodes * g.num_relations, c}, f.options());
  if (g.source.numel() > 0) agg = agg.index_add(0, g.slot, f.index_select(0, g.source));
  const Tensor x = torch::cat({f, agg.view({g.num_nodes, g.num_relations * c})}, 1);
  Tensor y = torch::relu(ApplyNorm(w.norm1, torch::matmul(x, w.fuse.t())));
  y = ApplyNorm(w.norm2, torch::matmul(y, w.out.t()));
  return torch::relu(y + f);
}

// ShortcutForward's twin: LanePool per vector, invalid rows zeroed, the
// stride-2 CNN down each sequence, the last step per item.
Tensor Shortcut(const TShortcut& w, const Tensor& f, const PoolTensors& p, const Tensor& valid,
                int64_t items, int64_t length) {
  Tensor x = LanePool(w.pool, f, p);
  if (valid.defined()) x = x * valid;
  const int64_t c = x.size(1);
  if (items == 0) return torch::zeros({0, c}, f.options());
  x = x.view({items, length, c});
  for (const TConv& conv : w.cnn) {
    x = torch::conv1d(x.transpose(1, 2), conv.weight, conv.bias, /*stride=*/2,
                      /*padding=*/conv.weight.size(2) / 2);
    x = torch::relu(ApplyNorm(conv.norm, x.transpose(1, 2)));
  }
  return x.select(1, x.size(1) - 1);
}

template <typename Fn>
auto Guard(const char* what, Fn&& fn) -> absl::StatusOr<decltype(fn())> {
  try {
    return fn();
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrFormat("%s: libtorch: %s", what, e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrFormat("%s: %s", what, e.what()));
  }
}

}  // namespace

struct TorchNetwork::Impl {
  model::ModelConfig config;
  std::vector<NamedTensor> params;
  TLinear input_fc1, input_fc2;
  TNorm input_norm1, input_norm2;
  std::vector<TBlock> encoder, decoder;
  TLanePool gather, scatter;
  std::vector<TLaneConv> interactor;
  TMlp2 cls, reg;
  TShortcut refine_shortcut;
  TMlp2 refine_head;

  absl::Status Bind() {
    const model::ModelConfig& c = config;
    Lookup l(params);
    input_fc1 = l.Linear("input.fc1");
    input_norm1 = l.Norm("input.norm1");
    input_fc2 = l.Linear("input.fc2");
    input_norm2 = l.Norm("input.norm2");
    const int past_layers = static_cast<int>(model::CnnLengths(c.past_vectors()).size()) - 1;
    auto blocks = [&](const std::string& name, int count, std::vector<TBlock>& out) {
      for (int b = 0; b < count; ++b) {
        const std::string prefix = absl::StrFormat("%s.block%d", name, b);
        TBlock block;
        for (int j = 0; j < c.convs_per_block; ++j) {
          block.convs.push_back(l.LaneConv(absl::StrFormat("%s.conv%d", prefix, j)));
        }
        if (c.use_shortcut) block.shortcut = l.Shortcut(prefix + ".shortcut", past_layers);
        out.push_back(std::move(block));
      }
    };
    blocks("encoder", c.encoder_blocks, encoder);
    if (c.use_interactor) {
      gather = l.Pool("interactor.gather");
      for (int j = 0; j < c.interactor_convs; ++j) {
        interactor.push_back(l.LaneConv(absl::StrFormat("interactor.conv%d", j)));
      }
      scatter = l.Pool("interactor.scatter");
    }
    blocks("decoder", c.decoder_blocks, decoder);
    cls = l.Mlp2("head.cls");
    reg = l.Mlp2("head.reg");
    if (c.use_refinement) {
      refine_shortcut = l.Shortcut(
          "refine.shortcut", static_cast<int>(model::CnnLengths(c.future_steps).size()) - 1);
      refine_head = l.Mlp2("refine.head");
    }
    return l.Check();
  }

  Tensor RunBlocks(const std::vector<TBlock>& blocks, const SceneTensors& in, Tensor f) const {
    for (const TBlock& b : blocks) {
      for (const TLaneConv& conv : b.convs) f = LaneConv(conv, in.roi_graph, f);
      if (config.use_shortcut) {
        const Tensor g = Shortcut(b.shortcut, f, in.shortcut, in.shortcut_valid, in.num_actors,
                                  in.past_vectors);
        f = f + g.index_select(0, in.node_actor);
      }
    }
    return f;
  }

  TorchOutput Forward(const SceneTensors& in) const {
    Tensor f = torch::relu(ApplyNorm(input_norm1, ApplyLinear(input_fc1, in.node_features)));
    f = torch::relu(ApplyNorm(input_norm2, ApplyLinear(input_fc2, f)));
    f = RunBlocks(encoder, in, f);
    if (config.use_interactor && in.num_nodes > 0) {
      Tensor global = LanePool(gather, f, in.gather);
      for (const TLaneConv& conv : interactor) global = LaneConv(conv, in.global_graph, global);
      f = f + LanePool(scatter, global, in.scatter);
    }
    f = RunBlocks(decoder, in, f);
    TorchOutput out;
    out.goal_logits = ApplyMlp2(cls, f).squeeze(1);
    out.goal_residuals = ApplyMlp2(reg, f);
    out.node_features = f;
    return out;
  }
};

TorchNetwork::TorchNetwork(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TorchNetwork::TorchNetwork(TorchNetwork&&) noexcept = default;
TorchNetwork& TorchNetwork::operator=(TorchNetwork&&) noexcept = default;
TorchNetwork::~TorchNetwork() = default;

absl::StatusOr<TorchNetwork> TorchNetwork::Create(const model::ModelConfig& config,
                                                  uint64_t seed) {
  auto impl = std::make_unique<Impl>();
  impl->config = config;
  // The native backend's initial weights, so a seed starts both from the same point.
  model::NetworkWeights initial = InitialWeights(config, seed);
  const std::vector<model::ParamRef> refs = initial.Parameters();
  auto r = Guard("TorchNetwork::Create", [&] {
    for (const model::ParamRef& p : refs) {
      std::vector<float> v = model::WriteTorchLayout(p);
      Tensor t = torch::from_blob(v.data(), p.torch_shape, torch::kFloat32).clone();
      t.set_requires_grad(true);
      impl->params.push_back({p.name, t});
    }
    return 0;
  });
  if (!r.ok()) return r.status();
  if (absl::Status s = impl->Bind(); !s.ok()) return s;
  return TorchNetwork(std::move(impl));
}

absl::StatusOr<TorchNetwork> TorchNetwork::FromWeights(const model::NetworkWeights& weights) {
  auto net = Create(weights.config, 0);
  if (!net.ok()) return net.status();
  if (absl::Status s = net->LoadWeights(weights); !s.ok()) return s;
  return net;
}

const model::ModelConfig& TorchNetwork::config() const { return impl_->config; }
const std::vector<NamedTensor>& TorchNetwork::parameters() const { return impl_->params; }

int64_t TorchNetwork::NumParameters() const {
  int64_t n = 0;
  for (const NamedTensor& p : impl_->params) n += p.tensor.numel();
  return n;
}

absl::StatusOr<TorchOutput> TorchNetwork::Forward(const SceneTensors& input) const {
  if (input.node_features.defined() && input.node_features.size(1) != config().node_feature_dim()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "node features have %d columns, the model expects %d", input.node_features.size(1),
        config().node_feature_dim()));
  }
  if (input.roi_graph.num_relations != config().num_relations() ||
      input.past_vectors != config().past_vectors()) {
    return absl::InvalidArgumentError("scene tensors were made with a different model config");
  }
  return Guard("TorchNetwork::Forward", [&] { return impl_->Forward(input); });
}

absl::StatusOr<Tensor> TorchNetwork::Refine(const Tensor& node_features, const PoolTensors& pairs,
                                            int64_t items) const {
  if (!config().use_refinement) {
    return absl::FailedPreconditionError("the network has no refinement head (use_refinement)");
  }
  if (pairs.num_targets != items * config().future_steps) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "refinement pairs have %d targets, %d items need %d", pairs.num_targets, items,
        items * config().future_steps));
  }
  return Guard("TorchNetwork::Refine", [&] {
    const Tensor g = Shortcut(impl_->refine_shortcut, node_features, pairs, Tensor(), items,
                              config().future_steps);
    return ApplyMlp2(impl_->refine_head, g);
  });
}

model::NetworkWeights TorchNetwork::ToWeights() const {
  model::NetworkWeights w = model::NetworkWeights::Allocate(config());
  std::vector<model::ParamRef> refs = w.Parameters();
  for (size_t i = 0; i < refs.size(); ++i) {
    const Tensor t = impl_->params[i].tensor.detach().contiguous();
    const float* data = t.data_ptr<float>();
    model::ReadTorchLayout(refs[i], std::vector<float>(data, data + t.numel()));
  }
  return w;
}

absl::Status TorchNetwork::LoadWeights(const model::NetworkWeights& weights) {
  model::NetworkWeights copy = weights;
  std::vector<model::ParamRef> refs = copy.Parameters();
  if (refs.size() != impl_->params.size()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "weights hold %d tensors, the network %d", refs.size(), impl_->params.size()));
  }
  for (size_t i = 0; i < refs.size(); ++i) {
    const Tensor& t = impl_->params[i].tensor;
    if (refs[i].name != impl_->params[i].name ||
        refs[i].torch_shape != std::vector<int64_t>(t.sizes().begin(), t.sizes().end())) {
      return absl::InvalidArgumentError("weights do not match the network at tensor " +
                                        impl_->params[i].name);
    }
  }
  auto r = Guard("TorchNetwork::LoadWeights", [&] {
    torch::NoGradGuard no_grad;
    for (size_t i = 0; i < refs.size(); ++i) {
      std::vector<float> v = model::WriteTorchLayout(refs[i]);
      const Tensor& t = impl_->params[i].tensor;
      t.copy_(torch::from_blob(v.data(), t.sizes(), torch::kFloat32));
    }
    return 0;
  });
  return r.ok() ? absl::OkStatus() : r.status();
}

absl::Status TorchNetwork::Export(const std::string& path) const {
  model::NetworkWeights w = ToWeights();
  model::SafetensorsWriter writer;
  if (absl::Status s = w.AddTo(writer); !s.ok()) return s;
  return writer.Write(path);
}

std::vector<std::vector<float>> ParameterValues(const TorchNetwork& network) {
  std::vector<std::vector<float>> out;
  for (const NamedTensor& p : network.parameters()) {
    const Tensor t = p.tensor.detach().contiguous();
    out.emplace_back(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
  }
  return out;
}

}  // namespace lanercnn::train
