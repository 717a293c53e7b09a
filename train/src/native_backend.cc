#include "native_backend.h"

#include <cmath>
#include <cstring>
#include <vector>

#include <Eigen/Core>

#include "absl/strings/str_format.h"
#include "lanercnn/model/bf16_products.h"
#include "lanercnn/model/safetensors.h"
#include "initial_weights.h"
#include "native_adam.h"
#include "lanercnn/train/native_step.h"

namespace lanercnn::train {
namespace {

constexpr const char* kPrefixes[3] = {"param/", "adam_m/", "adam_v/"};

void SetZero(model::NetworkWeights& w) {
  for (model::ParamRef& p : w.Parameters()) {
    if (p.vector != nullptr) {
      p.vector->setZero();
    } else {
      p.matrix->setZero();
    }
  }
}

class NativeBackend final : public TrainingBackend {
 public:
  NativeBackend(model::NetworkWeights weights, int threads, MatmulPrecision precision)
      : weights_(std::move(weights)),
        grads_(model::ZerosLike(weights_)),
        adam_(weights_),
        threads_(threads),
        bf16_(precision == MatmulPrecision::kBf16 && model::Bf16ProductsSupported()) {
    RefreshBf16();
  }

  std::string Describe() const override {
    return absl::StrFormat(
        "native backend: %d data-parallel workers (single-threaded kernels each), Eigen %d.%d.%d, "
        "%s, matrix products %s",
        threads_, EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION,
        Eigen::SimdInstructionSetsInUse(),
        bf16_ ? "bf16 (AVX-512 BF16, fp32 accumulation and master weights)" : "fp32");
  }
  const model::ModelConfig& config() const override { return weights_.config; }
  int64_t NumParameters() const override {
    return const_cast<model::NetworkWeights&>(weights_).NumParameters();
  }

  absl::StatusOr<StepStats> Step(std::span<const TrainingSample* const> batch,
                                 const StepOptions& options) override {
    SetZero(grads_);
    auto r = NativeLossAndGradient(weights_, batch, options.loss, options.seed, threads_, grads_);
    if (!r.ok()) return r.status();
    StepStats stats;
    stats.loss = r->loss;
    stats.counts = r->counts;
    stats.nodes = r->nodes;
    if (!std::isfinite(r->loss.total)) return stats;
    NativeAdam::ClipGradNorm(grads_, options.grad_clip_norm);
    adam_.Step(weights_, grads_, options.learning_rate);
    RefreshBf16();
    stats.updated = true;
    return stats;
  }

  model::NetworkWeights Weights() const override {
    model::NetworkWeights copy = weights_;
    model::DropBf16Products(copy);  // Validation and serving run fp32.
    return copy;
  }

  absl::Status SetWeights(const model::NetworkWeights& weights) override {
    if (weights.config.ToJson() != weights_.config.ToJson()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("weights of model config %s, the run's is %s", weights.config.ToJson(),
                          weights_.config.ToJson()));
    }
    weights_ = weights;
    RefreshBf16();
    return absl::OkStatus();
  }

  absl::Status SaveCheckpoint(const std::string& path, const TrainerState& state) override {
    return WriteCheckpoint(path, weights_, adam_.first_moments(), adam_.second_moments(),
                           adam_.steps(), state);
  }

  absl::Status LoadCheckpoint(const std::string& path, TrainerState& state) override {
    int64_t steps = 0;
    if (absl::Status s = ReadCheckpoint(path, weights_, adam_.first_moments(),
                                        adam_.second_moments(), steps, state);
        !s.ok()) {
      return s;
    }
    adam_.set_steps(steps);
    RefreshBf16();
    return absl::OkStatus();
  }

 private:
  // The bf16 copies are a snapshot of weights_: made again whenever it changes.
  void RefreshBf16() {
    if (bf16_) model::PackBf16Products(weights_);
  }

  model::NetworkWeights weights_;
  model::NetworkWeights grads_;
  NativeAdam adam_;
  int threads_;
  bool bf16_;  // bf16 asked for and supported.
};

}  // namespace

absl::StatusOr<std::unique_ptr<TrainingBackend>> MakeNativeBackend(
    const model::ModelConfig& config, uint64_t seed, int threads, MatmulPrecision precision) {
  if (threads < 1) {
    return absl::InvalidArgumentError(absl::StrFormat("threads must be >= 1, got %d", threads));
  }
  return std::make_unique<NativeBackend>(InitialWeights(config, seed), threads, precision);
}

absl::Status WriteCheckpoint(const std::string& path, const model::NetworkWeights& params,
                             const model::NetworkWeights& first_moments,
                             const model::NetworkWeights& second_moments, int64_t adam_steps,
                             const TrainerState& state) {
  model::SafetensorsWriter writer;
  // Parameters() hands out mutable refs; the tensors are only read here.
  const std::vector<model::ParamRef> lists[3] = {
      const_cast<model::NetworkWeights&>(params).Parameters(),
      const_cast<model::NetworkWeights&>(first_moments).Parameters(),
      const_cast<model::NetworkWeights&>(second_moments).Parameters()};
  for (size_t i = 0; i < lists[0].size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      const model::ParamRef& p = lists[k][i];
      const std::vector<float> v = model::WriteTorchLayout(p);
      std::string bytes(v.size() * sizeof(float), '\0');
      std::memcpy(bytes.data(), v.data(), bytes.size());
      if (absl::Status s = writer.AddTensor(kPrefixes[k] + lists[0][i].name, model::DType::kF32,
                                            p.torch_shape, std::move(bytes));
          !s.ok()) {
        return s;
      }
    }
  }
  writer.SetConfigJson(params.config.ToJson());
  writer.SetMetadata(kTrainerStateKey, state.ToJson());
  writer.SetMetadata(kAdamStepsKey, std::to_string(adam_steps));
  return writer.Write(path);
}

absl::Status ReadCheckpoint(const std::string& path, model::NetworkWeights& params,
                            model::NetworkWeights& first_moments,
                            model::NetworkWeights& second_moments, int64_t& adam_steps,
                            TrainerState& state) {
  auto file = model::SafetensorsFile::Load(path);
  if (!file.ok()) return file.status();
  auto config_json = file->ConfigJson();
  if (!config_json.ok()) return config_json.status();
  auto config = model::ModelConfig::FromJson(*config_json);
  if (!config.ok()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s", path, config.status().message()));
  }
  if (config->ToJson() != params.config.ToJson()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: checkpoint model config %s differs from the run's %s", path,
                        config->ToJson(), params.config.ToJson()));
  }
  const auto state_it = file->metadata().find(kTrainerStateKey);
  const auto steps_it = file->metadata().find(kAdamStepsKey);
  if (state_it == file->metadata().end() || steps_it == file->metadata().end()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: not a trainer checkpoint (no %s / %s metadata)", path, kTrainerStateKey, kAdamStepsKey));
  }
  auto loaded_state = TrainerState::FromJson(state_it->second);
  if (!loaded_state.ok()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: %s", path, loaded_state.status().message()));
  }
  int64_t steps = 0;
  const std::string& steps_text = steps_it->second;
  char* end = nullptr;
  steps = std::strtoll(steps_text.c_str(), &end, 10);
  if (steps_text.empty() || end != steps_text.c_str() + steps_text.size() || steps < 0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: %s is not a step count: '%s'", path, kAdamStepsKey, steps_text));
  }
  model::NetworkWeights* targets[3] = {&params, &first_moments, &second_moments};
  std::vector<model::ParamRef> refs = params.Parameters();
  if (file->tensors().size() != 3 * refs.size()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: %d tensors, a checkpoint of this config has %d", path,
                        file->tensors().size(), 3 * refs.size()));
  }
  // Everything is read and checked before anything changes.
  std::vector<std::vector<float>> values[3];
  for (const model::ParamRef& p : refs) {
    for (int k = 0; k < 3; ++k) {
      auto v = file->ReadFloats(kPrefixes[k] + p.name, p.torch_shape);
      if (!v.ok()) return v.status();
      for (float x : *v) {
        if (!std::isfinite(x)) {
          return absl::InvalidArgumentError(absl::StrFormat(
              "%s: tensor %s%s holds a non-finite value", path, kPrefixes[k], p.name));
        }
      }
      values[k].push_back(*std::move(v));
    }
  }
  for (int k = 0; k < 3; ++k) {
    std::vector<model::ParamRef> into = targets[k]->Parameters();
    for (size_t i = 0; i < into.size(); ++i) model::ReadTorchLayout(into[i], values[k][i]);
  }
  adam_steps = steps;
  state = *loaded_state;
  return absl::OkStatus();
}

}  // namespace lanercnn::train
