#include "lanercnn/train/checkpoint.h"

#include <cmath>
#include <cstring>

#include <torch/torch.h>

#include "absl/strings/str_format.h"
#include "lanercnn/model/safetensors.h"
#include "nlohmann/json.hpp"

namespace lanercnn::train {
namespace {

constexpr char kStateKey[] = "trainer_state";

std::string Bytes(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().contiguous();
  std::string bytes(static_cast<size_t>(c.numel()) * sizeof(float), '\0');
  std::memcpy(bytes.data(), c.data_ptr<float>(), bytes.size());
  return bytes;
}

}  // namespace

std::string TrainerState::ToJson() const {
  nlohmann::json j = {{"step", step},
                      {"epoch", epoch},
                      {"position", position},
                      {"best_val", std::isfinite(best_val) ? nlohmann::json(best_val) : nlohmann::json()},
                      {"best_step", best_step},
                      {"train_seconds", train_seconds},
                      {"windows_seen", windows_seen}};
  return j.dump();
}

absl::StatusOr<TrainerState> TrainerState::FromJson(std::string_view text) {
  const auto j = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return absl::DataLossError("trainer_state: not JSON");
  TrainerState s;
  try {
    s.step = j.at("step").get<int64_t>();
    s.epoch = j.at("epoch").get<int32_t>();
    s.position = j.at("position").get<int64_t>();
    s.best_val = j.at("best_val").is_null() ? std::numeric_limits<double>::infinity()
                                            : j.at("best_val").get<double>();
    s.best_step = j.at("best_step").get<int64_t>();
    s.train_seconds = j.at("train_seconds").get<double>();
    s.windows_seen = j.at("windows_seen").get<int64_t>();
  } catch (const nlohmann::json::exception& e) {
    return absl::DataLossError(absl::StrFormat("trainer_state: %s", e.what()));
  }
  return s;
}

absl::Status SaveCheckpoint(const std::string& path, const TorchNetwork& network, Adam& adam,
                            const TrainerState& state) {
  model::SafetensorsWriter writer;
  const auto& params = network.parameters();
  for (size_t i = 0; i < params.size(); ++i) {
    const auto sizes = params[i].tensor.sizes();
    const std::vector<int64_t> shape(sizes.begin(), sizes.end());
    const std::pair<const char*, const torch::Tensor*> parts[] = {
        {"param/", &params[i].tensor},
        {"adam_m/", &adam.first_moments()[i]},
        {"adam_v/", &adam.second_moments()[i]}};
    for (const auto& [prefix, tensor] : parts) {
      if (absl::Status s = writer.AddTensor(prefix + params[i].name, model::DType::kF32, shape,
                                            Bytes(*tensor));
          !s.ok()) {
        return s;
      }
    }
  }
  writer.SetConfigJson(network.config().ToJson());
  TrainerState saved = state;
  writer.SetMetadata(kStateKey, saved.ToJson());
  writer.SetMetadata("adam_steps", std::to_string(adam.steps()));
  return writer.Write(path);
}

absl::Status LoadCheckpoint(const std::string& path, TorchNetwork& network, Adam& adam,
                            TrainerState& state) {
  auto file = model::SafetensorsFile::Load(path);
  if (!file.ok()) return file.status();
  auto config_json = file->ConfigJson();
  if (!config_json.ok()) return config_json.status();
  auto config = model::ModelConfig::FromJson(*config_json);
  if (!config.ok()) return config.status();
  if (config->ToJson() != network.config().ToJson()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: checkpoint model config %s differs from the run's %s", path, config->ToJson(),
        network.config().ToJson()));
  }
  const auto it = file->metadata().find(kStateKey);
  const auto steps = file->metadata().find("adam_steps");
  if (it == file->metadata().end() || steps == file->metadata().end()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: not a trainer checkpoint", path));
  }
  auto loaded_state = TrainerState::FromJson(it->second);
  if (!loaded_state.ok()) return loaded_state.status();
  const auto& params = network.parameters();
  // Read everything first, so a bad file changes nothing.
  std::vector<std::vector<float>> values[3];
  const char* prefixes[3] = {"param/", "adam_m/", "adam_v/"};
  for (size_t i = 0; i < params.size(); ++i) {
    const auto sizes = params[i].tensor.sizes();
    const std::vector<int64_t> shape(sizes.begin(), sizes.end());
    for (int k = 0; k < 3; ++k) {
      auto v = file->ReadFloats(prefixes[k] + params[i].name, shape);
      if (!v.ok()) return v.status();
      values[k].push_back(*std::move(v));
    }
  }
  if (file->tensors().size() != 3 * params.size()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: unexpected tensors", path));
  }
  try {
    torch::NoGradGuard no_grad;
    for (size_t i = 0; i < params.size(); ++i) {
      const torch::Tensor* targets[3] = {&params[i].tensor, &adam.first_moments()[i],
                                         &adam.second_moments()[i]};
      for (int k = 0; k < 3; ++k) {
        targets[k]->copy_(
            torch::from_blob(values[k][i].data(), targets[k]->sizes(), torch::kFloat32));
      }
    }
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrFormat("LoadCheckpoint: libtorch: %s", e.what_without_backtrace()));
  }
  adam.set_steps(std::stoll(steps->second));
  state = *loaded_state;
  return absl::OkStatus();
}

}  // namespace lanercnn::train
