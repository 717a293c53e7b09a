#include "checkpoint.h"

#include <vector>

#include <torch/torch.h>

#include "absl/strings/str_format.h"
#include "native_backend.h"

namespace lanercnn::train {
namespace {

// NetworkWeights holding a copy of `tensors` (PyTorch layout, Parameters() order).
model::NetworkWeights ToWeights(const model::ModelConfig& config,
                                const std::vector<torch::Tensor>& tensors) {
  model::NetworkWeights w = model::NetworkWeights::Allocate(config);
  std::vector<model::ParamRef> refs = w.Parameters();
  for (size_t i = 0; i < refs.size(); ++i) {
    const torch::Tensor t = tensors[i].detach().contiguous();
    model::ReadTorchLayout(refs[i], std::vector<float>(t.data_ptr<float>(),
                                                       t.data_ptr<float>() + t.numel()));
  }
  return w;
}

void CopyInto(model::NetworkWeights& from, const std::vector<torch::Tensor>& into) {
  std::vector<model::ParamRef> refs = from.Parameters();
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < refs.size(); ++i) {
    std::vector<float> v = model::WriteTorchLayout(refs[i]);
    torch::Tensor target = into[i];
    target.copy_(torch::from_blob(v.data(), target.sizes(), torch::kFloat32));
  }
}

}  // namespace

absl::Status SaveCheckpoint(const std::string& path, const TorchNetwork& network, Adam& adam,
                            const TrainerState& state) {
  try {
    return WriteCheckpoint(path, network.ToWeights(),
                           ToWeights(network.config(), adam.first_moments()),
                           ToWeights(network.config(), adam.second_moments()), adam.steps(),
                           state);
  } catch (const c10::Error& e) {
    return absl::InternalError(
        absl::StrFormat("SaveCheckpoint: libtorch: %s", e.what_without_backtrace()));
  }
}

absl::Status LoadCheckpoint(const std::string& path, TorchNetwork& network, Adam& adam,
                            TrainerState& state) {
  model::NetworkWeights params = model::NetworkWeights::Allocate(network.config());
  model::NetworkWeights m = model::ZerosLike(params), v = model::ZerosLike(params);
  int64_t steps = 0;
  TrainerState loaded;
  if (absl::Status s = ReadCheckpoint(path, params, m, v, steps, loaded); !s.ok()) return s;
  try {
    if (absl::Status s = network.LoadWeights(params); !s.ok()) return s;
    CopyInto(m, adam.first_moments());
    CopyInto(v, adam.second_moments());
  } catch (const c10::Error& e) {
    return absl::InternalError(
        absl::StrFormat("LoadCheckpoint: libtorch: %s", e.what_without_backtrace()));
  }
  adam.set_steps(steps);
  state = loaded;
  return absl::OkStatus();
}

}  // namespace lanercnn::train
