#include "lanercnn/train/train_config.h"

#include <cmath>
#include <functional>
#include <map>

#include "absl/strings/str_format.h"
#include "nlohmann/json.hpp"

namespace lanercnn::train {
namespace {

using Json = nlohmann::json;

absl::Status TypeError(const std::string& key, const char* want) {
  return absl::InvalidArgumentError(absl::StrFormat("train config: \"%s\" must be %s", key, want));
}

template <typename T>
std::function<absl::Status(const Json&)> Int(T& dst, const std::string& key, int64_t lo, int64_t hi) {
  return [&dst, key, lo, hi](const Json& j) -> absl::Status {
    if (!j.is_number_integer()) return TypeError(key, "an integer");
    const auto v = j.get<int64_t>();
    if (v < lo || v > hi) {
      return absl::InvalidArgumentError(
          absl::StrFormat("train config: \"%s\" = %d is outside [%d, %d]", key, v, lo, hi));
    }
    dst = static_cast<T>(v);
    return absl::OkStatus();
  };
}
std::function<absl::Status(const Json&)> Real(double& dst, const std::string& key, double lo, double hi) {
  return [&dst, key, lo, hi](const Json& j) -> absl::Status {
    if (!j.is_number()) return TypeError(key, "a number");
    const auto v = j.get<double>();
    if (!(v >= lo && v <= hi)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("train config: \"%s\" = %g is outside [%g, %g]", key, v, lo, hi));
    }
    dst = v;
    return absl::OkStatus();
  };
}
std::function<absl::Status(const Json&)> Flag(bool& dst, const std::string& key) {
  return [&dst, key](const Json& j) -> absl::Status {
    if (!j.is_boolean()) return TypeError(key, "true or false");
    dst = j.get<bool>();
    return absl::OkStatus();
  };
}
std::function<absl::Status(const Json&)> Text(std::string& dst, const std::string& key) {
  return [&dst, key](const Json& j) -> absl::Status {
    if (!j.is_string()) return TypeError(key, "a string");
    dst = j.get<std::string>();
    return absl::OkStatus();
  };
}

}  // namespace

absl::StatusOr<TrainConfig> TrainConfig::FromJson(std::string_view text) {
  const Json j = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError("train config: not a JSON object");
  }
  TrainConfig c;
  std::map<std::string, std::function<absl::Status(const Json&)>> fields = {
      {"data_dir", Text(c.data_dir, "data_dir")},
      {"splits_dir", Text(c.splits_dir, "splits_dir")},
      {"map_store", Text(c.map_store, "map_store")},
      {"cache_dir", Text(c.cache_dir, "cache_dir")},
      {"window_stride_steps", Int(c.window_stride_steps, "window_stride_steps", 1, 1000)},
      {"max_train_windows", Int(c.max_train_windows, "max_train_windows", 0, int64_t{1} << 40)},
      {"val_windows", Int(c.val_windows, "val_windows", 0, int64_t{1} << 40)},
      {"max_supervised_actors", Int(c.max_supervised_actors, "max_supervised_actors", 0, 10000)},
      {"context_radius_m", Real(c.context_radius_m, "context_radius_m", 0.0, 1e6)},
      {"history_truncation_probability",
       Real(c.history_truncation_probability, "history_truncation_probability", 0.0, 1.0)},
      {"history_min_steps", Int(c.history_min_steps, "history_min_steps", 1, 200)},
      {"source_weight_exponent", Real(c.source_weight_exponent, "source_weight_exponent", 0.0, 1.0)},
      {"keep_validated_weights", Flag(c.keep_validated_weights, "keep_validated_weights")},
      {"seed", Int(c.seed, "seed", 0, int64_t{1} << 62)},
      {"epochs", Int(c.epochs, "epochs", 0, 100000)},
      {"batch_windows", Int(c.batch_windows, "batch_windows", 1, 4096)},
      {"learning_rate", Real(c.learning_rate, "learning_rate", 0.0, 10.0)},
      {"lr_decay_factor", Real(c.lr_decay_factor, "lr_decay_factor", 0.0, 1.0)},
      {"grad_clip_norm", Real(c.grad_clip_norm, "grad_clip_norm", 0.0, 1e9)},
      {"threads", Int(c.threads, "threads", 1, 256)},
      {"backend", Text(c.backend, "backend")},
      {"out_dir", Text(c.out_dir, "out_dir")},
      {"checkpoint_minutes", Real(c.checkpoint_minutes, "checkpoint_minutes", 0.0, 1e6)},
      {"val_every_steps", Int(c.val_every_steps, "val_every_steps", 0, int64_t{1} << 40)},
      {"log_every_steps", Int(c.log_every_steps, "log_every_steps", 1, 1000000)},
      {"init_weights", Text(c.init_weights, "init_weights")},
      {"negative_radius_m", Real(c.loss.negative_radius_m, "negative_radius_m", 0.0, 1000.0)},
      {"negative_fraction", Real(c.loss.negative_fraction, "negative_fraction", 0.0, 1.0)},
      {"hardest_negatives", Int(c.loss.hardest_negatives, "hardest_negatives", 1, 1000000)},
      {"reg_weight", Real(c.loss.reg_weight, "reg_weight", 0.0, 1000.0)},
      {"refine_weight", Real(c.loss.refine_weight, "refine_weight", 0.0, 1000.0)},
  };
  for (const auto& [key, value] : j.items()) {
    if (key == "sources") {
      if (!value.is_array()) return TypeError(key, "an array of source names");
      c.sources.clear();
      for (const Json& s : value) {
        if (!s.is_string()) return TypeError(key, "an array of source names");
        c.sources.push_back(s.get<std::string>());
      }
      continue;
    }
    if (key == "lr_decay_epochs") {
      if (!value.is_array()) return TypeError(key, "an array of epochs");
      c.lr_decay_epochs.clear();
      for (const Json& e : value) {
        if (!e.is_number_integer() || e.get<int64_t>() < 0) return TypeError(key, "an array of epochs");
        c.lr_decay_epochs.push_back(e.get<int>());
      }
      continue;
    }
    if (key == "model") {
      if (!value.is_object()) return TypeError(key, "an object of model config keys");
      auto m = model::ModelConfig::FromJson(value.dump());
      if (!m.ok()) return m.status();
      c.model = *m;
      continue;
    }
    const auto it = fields.find(key);
    if (it == fields.end()) {
      return absl::InvalidArgumentError(absl::StrFormat("train config: unknown key \"%s\"", key));
    }
    if (absl::Status s = it->second(value); !s.ok()) return s;
  }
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
  return c;
}

std::string TrainConfig::ToJson() const {
  Json j = {
      {"data_dir", data_dir},
      {"sources", sources},
      {"splits_dir", splits_dir},
      {"map_store", map_store},
      {"cache_dir", cache_dir},
      {"window_stride_steps", window_stride_steps},
      {"max_train_windows", max_train_windows},
      {"val_windows", val_windows},
      {"max_supervised_actors", max_supervised_actors},
      {"context_radius_m", context_radius_m},
      {"history_truncation_probability", history_truncation_probability},
      {"history_min_steps", history_min_steps},
      {"source_weight_exponent", source_weight_exponent},
      {"seed", seed},
      {"epochs", epochs},
      {"batch_windows", batch_windows},
      {"learning_rate", learning_rate},
      {"lr_decay_epochs", lr_decay_epochs},
      {"lr_decay_factor", lr_decay_factor},
      {"grad_clip_norm", grad_clip_norm},
      {"threads", threads},
      {"backend", backend},
      {"out_dir", out_dir},
      {"checkpoint_minutes", checkpoint_minutes},
      {"val_every_steps", val_every_steps},
      {"log_every_steps", log_every_steps},
      {"init_weights", init_weights},
      {"keep_validated_weights", keep_validated_weights},
      {"negative_radius_m", loss.negative_radius_m},
      {"negative_fraction", loss.negative_fraction},
      {"hardest_negatives", loss.hardest_negatives},
      {"reg_weight", loss.reg_weight},
      {"refine_weight", loss.refine_weight},
      {"model", Json::parse(model.ToJson())},
  };
  return j.dump(2);
}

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
  s.seed = seed;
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
