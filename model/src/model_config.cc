#include "lanercnn/model/model_config.h"

#include <functional>
#include <map>

#include "absl/strings/str_format.h"
#include "lanercnn/model/network.h"
#include "nlohmann/json.hpp"

namespace lanercnn::model {
namespace {

using Json = nlohmann::json;

// One config field: how to write it, read it and check its range.
struct Field {
  std::function<Json(const ModelConfig&)> get;
  std::function<absl::Status(const Json&, ModelConfig&)> set;
};

template <typename T>
Field IntField(T ModelConfig::*member, int lo, int hi, std::string name) {
  return {[member](const ModelConfig& c) { return Json(c.*member); },
          [member, lo, hi, name](const Json& j, ModelConfig& c) -> absl::Status {
            if (!j.is_number_integer()) {
              return absl::InvalidArgumentError(
                  absl::StrFormat("model config: \"%s\" must be an integer", name));
            }
            const int64_t v = j.get<int64_t>();
            if (v < lo || v > hi) {
              return absl::InvalidArgumentError(absl::StrFormat(
                  "model config: \"%s\" = %d is outside [%d, %d]", name, v, lo, hi));
            }
            c.*member = static_cast<T>(v);
            return absl::OkStatus();
          }};
}

Field DoubleField(double ModelConfig::*member, double lo, double hi, std::string name) {
  return {[member](const ModelConfig& c) { return Json(c.*member); },
          [member, lo, hi, name](const Json& j, ModelConfig& c) -> absl::Status {
            if (!j.is_number()) {
              return absl::InvalidArgumentError(
                  absl::StrFormat("model config: \"%s\" must be a number", name));
            }
            const double v = j.get<double>();
            if (!(v >= lo && v <= hi)) {
              return absl::InvalidArgumentError(absl::StrFormat(
                  "model config: \"%s\" = %g is outside [%g, %g]", name, v, lo, hi));
            }
            c.*member = v;
            return absl::OkStatus();
          }};
}

Field BoolField(bool ModelConfig::*member, std::string name) {
  return {[member](const ModelConfig& c) { return Json(c.*member); },
          [member, name](const Json& j, ModelConfig& c) -> absl::Status {
            if (!j.is_boolean()) {
              return absl::InvalidArgumentError(
                  absl::StrFormat("model config: \"%s\" must be true or false", name));
            }
            c.*member = j.get<bool>();
            return absl::OkStatus();
          }};
}

const std::map<std::string, Field>& Fields() {
  static const auto* fields = new std::map<std::string, Field>{
      {"channels", IntField(&ModelConfig::channels, 4, 1024, "channels")},
      {"num_scales", IntField(&ModelConfig::num_scales, 1, mapdb::kNumScales, "num_scales")},
      {"encoder_blocks", IntField(&ModelConfig::encoder_blocks, 0, 16, "encoder_blocks")},
      {"interactor_convs", IntField(&ModelConfig::interactor_convs, 0, 16, "interactor_convs")},
      {"decoder_blocks", IntField(&ModelConfig::decoder_blocks, 0, 16, "decoder_blocks")},
      {"convs_per_block", IntField(&ModelConfig::convs_per_block, 0, 16, "convs_per_block")},
      {"cnn_kernel", IntField(&ModelConfig::cnn_kernel, 1, 9, "cnn_kernel")},
      {"use_shortcut", BoolField(&ModelConfig::use_shortcut, "use_shortcut")},
      {"use_interactor", BoolField(&ModelConfig::use_interactor, "use_interactor")},
      {"use_refinement", BoolField(&ModelConfig::use_refinement, "use_refinement")},
      {"past_steps", IntField(&ModelConfig::past_steps, 2, 200, "past_steps")},
      {"future_steps", IntField(&ModelConfig::future_steps, 1, 200, "future_steps")},
      {"dt", DoubleField(&ModelConfig::dt, 1e-3, 10.0, "dt")},
      {"roi_buffer_m", DoubleField(&ModelConfig::roi_buffer_m, 0.0, 1000.0, "roi_buffer_m")},
      {"actor_clamp_m", DoubleField(&ModelConfig::actor_clamp_m, 0.0, 1000.0, "actor_clamp_m")},
      {"shortcut_radius_m",
       DoubleField(&ModelConfig::shortcut_radius_m, 0.01, 100.0, "shortcut_radius_m")},
      {"interactor_radius_m",
       DoubleField(&ModelConfig::interactor_radius_m, 0.01, 100.0, "interactor_radius_m")},
      {"refine_radius_m",
       DoubleField(&ModelConfig::refine_radius_m, 0.01, 100.0, "refine_radius_m")},
      {"num_modes", IntField(&ModelConfig::num_modes, 1, 64, "num_modes")},
      {"goal_dedup_m", DoubleField(&ModelConfig::goal_dedup_m, 0.0, 100.0, "goal_dedup_m")},
  };
  return *fields;
}

}  // namespace

std::string ModelConfig::ToJson() const {
  Json j = Json::object();
  for (const auto& [name, field] : Fields()) j[name] = field.get(*this);
  return j.dump();
}

absl::StatusOr<ModelConfig> ModelConfig::FromJson(std::string_view text) {
  const Json j = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError("model config: not a JSON object");
  }
  ModelConfig config;
  for (const auto& [key, value] : j.items()) {
    const auto it = Fields().find(key);
    if (it == Fields().end()) {
      return absl::InvalidArgumentError(absl::StrFormat("model config: unknown key \"%s\"", key));
    }
    if (absl::Status s = it->second.set(value, config); !s.ok()) return s;
  }
  if (config.cnn_kernel % 2 == 0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "model config: \"cnn_kernel\" = %d must be odd (same padding)", config.cnn_kernel));
  }
  return config;
}

std::vector<int> CnnLengths(int input_length) {
  std::vector<int> lengths = {input_length};
  while (lengths.back() > 4) lengths.push_back((lengths.back() + 1) / 2);
  return lengths;
}

std::vector<TensorSpec> ExpectedTensors(const ModelConfig& config) {
  NetworkWeights weights = NetworkWeights::Allocate(config);
  std::vector<TensorSpec> specs;
  for (const ParamRef& p : weights.Parameters()) specs.push_back({p.name, p.torch_shape, DType::kF32});
  return specs;
}

}  // namespace lanercnn::model
