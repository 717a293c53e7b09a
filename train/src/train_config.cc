#include "train_config.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "lanercnn/base/json_fields.h"

namespace lanercnn::train {
namespace {

const base::JsonFields<TrainConfig>& Fields() {
  static const auto* fields = [] {
    auto* f = new base::JsonFields<TrainConfig>("train config");
    constexpr int64_t kMany = int64_t{1} << 40;
    f->Text("data_dir", &TrainConfig::data_dir)
        .TextList("sources", &TrainConfig::sources)
        .Text("splits_dir", &TrainConfig::splits_dir)
        .Text("map_store", &TrainConfig::map_store)
        .Text("cache_dir", &TrainConfig::cache_dir)
        .Integer("window_stride_steps", &TrainConfig::window_stride_steps, 1, 1000)
        .Integer("max_train_windows", &TrainConfig::max_train_windows, 0, kMany)
        .Integer("val_windows", &TrainConfig::val_windows, 0, kMany)
        .Integer("max_supervised_actors", &TrainConfig::max_supervised_actors, 0, 10000)
        .Number("context_radius_m", &TrainConfig::context_radius_m, 0.0, 1e6)
        .Number("history_truncation_probability", &TrainConfig::history_truncation_probability,
                0.0, 1.0)
        .Integer("history_min_steps", &TrainConfig::history_min_steps, 1, 200)
        .Number("source_weight_exponent", &TrainConfig::source_weight_exponent, 0.0, 1.0)
        .Flag("keep_validated_weights", &TrainConfig::keep_validated_weights)
        .Integer("seed", &TrainConfig::seed, 0, int64_t{1} << 62)
        .Integer("data_seed", &TrainConfig::data_seed, -1, int64_t{1} << 62)
        .Integer("epochs", &TrainConfig::epochs, 0, 100000)
        .Integer("batch_windows", &TrainConfig::batch_windows, 1, 4096)
        .Number("learning_rate", &TrainConfig::learning_rate, 0.0, 10.0)
        .IntegerList<int>("lr_decay_epochs", &TrainConfig::lr_decay_epochs, 0, 100000)
        .Number("lr_decay_factor", &TrainConfig::lr_decay_factor, 0.0, 1.0)
        .Number("grad_clip_norm", &TrainConfig::grad_clip_norm, 0.0, 1e9)
        .Integer("threads", &TrainConfig::threads, 1, 256)
        .Text("backend", &TrainConfig::backend)
        .Text("matmul_precision", &TrainConfig::matmul_precision)
        .Text("out_dir", &TrainConfig::out_dir)
        .Number("checkpoint_minutes", &TrainConfig::checkpoint_minutes, 0.0, 1e6)
        .Integer("val_every_steps", &TrainConfig::val_every_steps, 0, kMany)
        .Integer("log_every_steps", &TrainConfig::log_every_steps, 1, 1000000)
        .Text("init_weights", &TrainConfig::init_weights)
        .NumberAt("negative_radius_m", [](auto& c) -> auto& { return c.loss.negative_radius_m; },
                  0.0, 1000.0)
        .NumberAt("negative_fraction", [](auto& c) -> auto& { return c.loss.negative_fraction; },
                  0.0, 1.0)
        .IntegerAt<int>("hardest_negatives",
                        [](auto& c) -> auto& { return c.loss.hardest_negatives; }, 1, 1000000)
        .NumberAt("reg_weight", [](auto& c) -> auto& { return c.loss.reg_weight; }, 0.0, 1000.0)
        .NumberAt("refine_weight", [](auto& c) -> auto& { return c.loss.refine_weight; }, 0.0,
                  1000.0)
        .NumberAt("reg_radius_m", [](auto& c) -> auto& { return c.loss.reg_radius_m; }, 0.0,
                  100.0)
        .NumberAt("refine_goal_radius_m",
                  [](auto& c) -> auto& { return c.loss.refine_goal_radius_m; }, 0.0, 100.0)
        .Custom(
            "model",
            [](const base::Json& j, const std::string& path, TrainConfig& c) -> absl::Status {
              auto m = model::ModelConfig::FromJsonObject(j, path);
              if (!m.ok()) return m.status();
              c.model = *m;
              return absl::OkStatus();
            },
            [](const TrainConfig& c) { return base::Json::parse(c.model.ToJson()); });
    return f;
  }();
  return *fields;
}

}  // namespace

absl::StatusOr<TrainConfig> TrainConfig::FromJson(std::string_view text) {
  auto j = base::ParseJsonObject(text, "train config");
  if (!j.ok()) return j.status();
  TrainConfig c;
  if (absl::Status s = Fields().Read(*j, c); !s.ok()) return s;
  if (c.sources.empty()) return absl::InvalidArgumentError("train config: \"sources\" is empty");
  if (c.history_min_steps >= c.model.past_steps) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "train config: \"history_min_steps\" = %d must be below the model's past_steps %d",
        c.history_min_steps, c.model.past_steps));
  }
  if (c.backend != "native" && c.backend != "torch") {
    return absl::InvalidArgumentError(absl::StrFormat(
        "train config: \"backend\" = \"%s\": must be \"native\" or \"torch\"", c.backend));
  }
  if (c.backend == "torch" && (c.loss.reg_radius_m > 0.0 || c.loss.refine_goal_radius_m > 0.0)) {
    return absl::InvalidArgumentError(
        "train config: \"reg_radius_m\" and \"refine_goal_radius_m\" are the native "
        "backend's; the libtorch objective has only the paper's targets");
  }
  if (c.matmul_precision != "fp32" && c.matmul_precision != "bf16") {
    return absl::InvalidArgumentError(absl::StrFormat(
        "train config: \"matmul_precision\" = \"%s\": must be \"fp32\" or \"bf16\"",
        c.matmul_precision));
  }
  return c;
}

std::string TrainConfig::ToJson() const { return Fields().Write(*this).dump(2); }

scenes::WindowOptions TrainConfig::TrainWindows() const {
  scenes::WindowOptions w;
  w.past_steps = model.past_steps;
  w.future_steps = model.future_steps;
  w.dt = model.dt;
  w.stride_steps = window_stride_steps;
  return w;
}

scenes::WindowOptions TrainConfig::ValWindows() const {
  scenes::WindowOptions w = TrainWindows();
  w.stride_steps = scenes::WindowOptions{}.stride_steps;  // lanercnn-eval's windows.
  return w;
}

SampleOptions TrainConfig::TrainSamples() const {
  SampleOptions s;
  s.max_supervised_actors = max_supervised_actors;
  s.context_radius_m = context_radius_m;
  s.truncation.probability = history_truncation_probability;
  s.truncation.min_steps = history_min_steps;
  s.labels.negative_radius_m = loss.negative_radius_m;
  s.seed = DataSeed();
  return s;
}

SampleOptions TrainConfig::ValSamples() const {
  SampleOptions s;
  s.labels.negative_radius_m = loss.negative_radius_m;
  return s;
}

double TrainConfig::LearningRateAt(int epoch) const {
  double lr = learning_rate;
  for (int e : lr_decay_epochs) {
    if (epoch >= e) lr *= lr_decay_factor;
  }
  return lr;
}

}  // namespace lanercnn::train
