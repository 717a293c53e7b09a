#include "torch_backend.h"

#include <cmath>
#include <fstream>
#include <mutex>

#include <torch/torch.h>

#include "absl/strings/str_format.h"
#include "adam.h"
#include "checkpoint.h"
#include "objective.h"
#include "lanercnn/train/torch_network.h"

namespace lanercnn::train {
namespace {

std::vector<torch::Tensor> Tensors(const TorchNetwork& network) {
  std::vector<torch::Tensor> out;
  for (const NamedTensor& p : network.parameters()) out.push_back(p.tensor);
  return out;
}

class TorchBackend final : public TrainingBackend {
 public:
  TorchBackend(TorchNetwork network, std::string threads)
      : network_(std::move(network)), adam_(Tensors(network_)), threads_(std::move(threads)) {}

  std::string Describe() const override { return "torch backend: " + threads_; }
  const model::ModelConfig& config() const override { return network_.config(); }
  int64_t NumParameters() const override { return network_.NumParameters(); }

  absl::StatusOr<StepStats> Step(std::span<const TrainingSample* const> batch,
                                 const StepOptions& options) override {
    auto terms = ComputeLoss(network_, batch, options.loss, options.seed);
    if (!terms.ok()) return terms.status();
    StepStats stats;
    stats.loss.total = terms->total.item<double>();
    stats.loss.cls = terms->cls;
    stats.loss.reg = terms->reg;
    stats.loss.refine = terms->refine;
    stats.counts.positives = terms->positives;
    stats.counts.negatives = terms->negatives;
    stats.counts.refine_items = terms->refined;
    stats.nodes = terms->nodes;
    if (!std::isfinite(stats.loss.total)) return stats;
    try {
      adam_.ZeroGrad();
      terms->total.backward();
      if (options.grad_clip_norm > 0) adam_.ClipGradNorm(options.grad_clip_norm);
      adam_.Step(options.learning_rate);
    } catch (const c10::Error& e) {
      return absl::InternalError(absl::StrFormat("libtorch: %s", e.what_without_backtrace()));
    }
    stats.updated = true;
    return stats;
  }

  model::NetworkWeights Weights() const override { return network_.ToWeights(); }
  absl::Status SetWeights(const model::NetworkWeights& weights) override {
    return network_.LoadWeights(weights);
  }
  absl::Status SaveCheckpoint(const std::string& path, const TrainerState& state) override {
    return train::SaveCheckpoint(path, network_, adam_, state);
  }
  absl::Status LoadCheckpoint(const std::string& path, TrainerState& state) override {
    return train::LoadCheckpoint(path, network_, adam_, state);
  }

 private:
  TorchNetwork network_;
  Adam adam_;
  std::string threads_;  // What ConfigureTorchThreads reported.
};

}  // namespace

absl::StatusOr<std::unique_ptr<TrainingBackend>> MakeTorchBackend(
    const model::ModelConfig& config, uint64_t seed, int threads) {
  std::string threads_line = ConfigureTorchThreads(threads);
  auto network = TorchNetwork::Create(config, seed);
  if (!network.ok()) return network.status();
  return std::make_unique<TorchBackend>(*std::move(network), std::move(threads_line));
}

std::string ConfigureTorchThreads(int threads) {
  torch::set_num_threads(threads);
  // Inter-op threads can be set once per process, before any parallel work.
  static std::once_flag interop_once;
  std::call_once(interop_once, [] {
    try {
      at::set_num_interop_threads(1);
    } catch (const c10::Error&) {
      // Parallel work already started (e.g. a test ran first): keep the default.
    }
  });
  std::string blas = "unknown";
  std::ifstream maps("/proc/self/maps");
  for (std::string line; std::getline(maps, line);) {
    const auto at = line.find('/');
    if (at != std::string::npos && line.find("libblas.so") != std::string::npos) {
      blas = line.substr(at);
      break;
    }
  }
  std::string out = absl::StrFormat("libtorch %d threads; BLAS: %s", torch::get_num_threads(), blas);
  if (blas.find("openblas") == std::string::npos) {
    out += " -- WARNING: not OpenBLAS; libtorch's fallback BLAS is ~20x slower "
           "(apt-get install libopenblas0-openmp, scripts/install-deps.sh --trainer)";
  }
  return out;
}

}  // namespace lanercnn::train
