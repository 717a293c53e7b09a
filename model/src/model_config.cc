#include "lanercnn/model/model_config.h"

#include "absl/strings/str_format.h"
#include "lanercnn/base/json_fields.h"
#include "lanercnn/model/network.h"

namespace lanercnn::model {
namespace {

const base::JsonFields<ModelConfig>& Fields() {
  static const auto* fields = [] {
    auto* f = new base::JsonFields<ModelConfig>("model config");
    f->Integer("channels", &ModelConfig::channels, 4, 1024)
        .Integer("num_scales", &ModelConfig::num_scales, 1, mapdb::kNumScales)
        .Integer("encoder_blocks", &ModelConfig::encoder_blocks, 0, 16)
        .Integer("interactor_convs", &ModelConfig::interactor_convs, 0, 16)
        .Integer("decoder_blocks", &ModelConfig::decoder_blocks, 0, 16)
        .Integer("convs_per_block", &ModelConfig::convs_per_block, 0, 16)
        .Integer("cnn_kernel", &ModelConfig::cnn_kernel, 1, 9)
        .Flag("use_shortcut", &ModelConfig::use_shortcut)
        .Flag("use_interactor", &ModelConfig::use_interactor)
        .Flag("use_refinement", &ModelConfig::use_refinement)
        .Integer("past_steps", &ModelConfig::past_steps, 2, 200)
        .Integer("future_steps", &ModelConfig::future_steps, 1, 200)
        .Number("dt", &ModelConfig::dt, 1e-3, 10.0)
        .Number("roi_buffer_m", &ModelConfig::roi_buffer_m, 0.0, 1000.0)
        .Number("actor_clamp_m", &ModelConfig::actor_clamp_m, 0.0, 1000.0)
        .Number("shortcut_radius_m", &ModelConfig::shortcut_radius_m, 0.01, 100.0)
        .Number("interactor_radius_m", &ModelConfig::interactor_radius_m, 0.01, 100.0)
        .Number("refine_radius_m", &ModelConfig::refine_radius_m, 0.01, 100.0)
        .Integer("num_modes", &ModelConfig::num_modes, 1, 64)
        .Number("goal_dedup_m", &ModelConfig::goal_dedup_m, 0.0, 100.0)
        .Number("goal_nms_across_m", &ModelConfig::goal_nms_across_m, 0.0, 100.0)
        .Number("goal_nms_along_m", &ModelConfig::goal_nms_along_m, 0.0, 100.0)
        .Number("goal_nms_along_fast_m", &ModelConfig::goal_nms_along_fast_m, 0.0, 100.0)
        .Number("stay_speed_mps", &ModelConfig::stay_speed_mps, 0.0, 100.0)
        .Number("stay_radius_m", &ModelConfig::stay_radius_m, 0.0, 100.0);
    return f;
  }();
  return *fields;
}

}  // namespace

std::string ModelConfig::ToJson() const { return Fields().Write(*this).dump(); }

absl::StatusOr<ModelConfig> ModelConfig::FromJson(std::string_view text) {
  auto j = base::ParseJsonObject(text, "model config");
  if (!j.ok()) return j.status();
  return FromJsonObject(*j);
}

absl::StatusOr<ModelConfig> ModelConfig::FromJsonObject(const base::Json& j, std::string_view prefix) {
  ModelConfig config;
  if (absl::Status s = Fields().Read(j, config, prefix); !s.ok()) return s;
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
