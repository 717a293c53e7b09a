#include "lanercnn/server/config.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"

namespace lanercnn::server {
namespace {

using Json = nlohmann::json;

absl::Status TypeError(const std::string& key, const char* expected) {
  return absl::InvalidArgumentError(absl::StrFormat("config key %s: expected %s", key, expected));
}

// One JSON object's keys applied through setters; unknown keys are errors.
class ObjectReader {
 public:
  using Setter = std::function<absl::Status(const Json&, const std::string& key)>;
  ObjectReader(std::string prefix) : prefix_(std::move(prefix)) {}

  void Int(const char* name, int& out) {
    setters_[name] = [&out](const Json& v, const std::string& key) {
      if (!v.is_number_integer()) return TypeError(key, "an integer");
      const auto x = v.get<int64_t>();
      if (x < INT32_MIN || x > INT32_MAX) return TypeError(key, "a 32-bit integer");
      out = static_cast<int>(x);
      return absl::OkStatus();
    };
  }
  void Int64(const char* name, int64_t& out) {
    setters_[name] = [&out](const Json& v, const std::string& key) {
      if (!v.is_number_integer()) return TypeError(key, "an integer");
      out = v.get<int64_t>();
      return absl::OkStatus();
    };
  }
  void Double(const char* name, double& out) {
    setters_[name] = [&out](const Json& v, const std::string& key) {
      if (!v.is_number()) return TypeError(key, "a number");
      out = v.get<double>();
      return absl::OkStatus();
    };
  }
  void Bool(const char* name, bool& out) {
    setters_[name] = [&out](const Json& v, const std::string& key) {
      if (!v.is_boolean()) return TypeError(key, "true or false");
      out = v.get<bool>();
      return absl::OkStatus();
    };
  }
  void String(const char* name, std::string& out) {
    setters_[name] = [&out](const Json& v, const std::string& key) {
      if (!v.is_string()) return TypeError(key, "a string");
      out = v.get<std::string>();
      return absl::OkStatus();
    };
  }
  void Custom(const char* name, Setter setter) { setters_[name] = std::move(setter); }

  absl::Status Apply(const Json& object) const {
    if (!object.is_object()) {
      return absl::InvalidArgumentError(absl::StrFormat("config%s: expected an object",
                                                        prefix_.empty() ? "" : " key " + prefix_));
    }
    for (const auto& [name, value] : object.items()) {
      const std::string key = prefix_.empty() ? name : prefix_ + "." + name;
      const auto it = setters_.find(name);
      if (it == setters_.end()) {
        return absl::InvalidArgumentError(absl::StrFormat("config key %s: unknown key", key));
      }
      if (absl::Status s = it->second(value, key); !s.ok()) return s;
    }
    return absl::OkStatus();
  }

 private:
  std::string prefix_;
  std::map<std::string, Setter> setters_;
};

absl::Status ApplyLimits(const Json& j, ServerLimits& l) {
  ObjectReader r("limits");
  r.Int("max_actors_per_request", l.max_actors_per_request);
  r.Int("max_states_per_actor", l.max_states_per_actor);
  r.Int64("max_receive_message_bytes", l.max_receive_message_bytes);
  r.Int("max_queue_depth", l.max_queue_depth);
  r.Int("max_predict_streams", l.max_predict_streams);
  r.Int("max_pending_stream_ticks", l.max_pending_stream_ticks);
  r.Int("default_num_modes", l.default_num_modes);
  r.Int64("max_map_bytes", l.max_map_bytes);
  r.Int("max_query_results", l.max_query_results);
  r.Double("max_query_radius", l.max_query_radius);
  r.Int("max_list_page_size", l.max_list_page_size);
  r.Double("max_distance_from_map", l.max_distance_from_map);
  r.Int("max_batch_items", l.max_batch_items);
  r.Int("max_batch_actors", l.max_batch_actors);
  return r.Apply(j);
}

absl::Status ApplyVersionPolicy(const Json& j, ModelVersionPolicy& p) {
  ObjectReader r("model_version_policy");
  r.Int("latest", p.latest);
  r.Custom("specific", [&p](const Json& v, const std::string& key) {
    if (!v.is_array()) return TypeError(key, "an array of version numbers");
    std::vector<int64_t> versions;
    for (const Json& e : v) {
      if (!e.is_number_integer()) return TypeError(key, "an array of version numbers");
      versions.push_back(e.get<int64_t>());
    }
    p.specific = std::move(versions);
    return absl::OkStatus();
  });
  return r.Apply(j);
}

absl::Status ApplyModelLabels(const Json& j, std::map<std::string, int64_t>& labels) {
  if (!j.is_object()) return TypeError("model_labels", "an object of label -> version");
  std::map<std::string, int64_t> out;
  for (const auto& [name, value] : j.items()) {
    if (!value.is_number_integer()) {
      return TypeError("model_labels." + name, "an integer version");
    }
    out[name] = value.get<int64_t>();
  }
  labels = std::move(out);
  return absl::OkStatus();
}

absl::Status ApplyPolicy(const Json& j, ForecastPolicy& p) {
  ObjectReader r("forecast_policy");
  r.Custom("forecast_actor_types", [&p](const Json& v, const std::string& key) {
    if (!v.is_array()) return TypeError(key, "an array of actor type names");
    std::vector<v1::ActorType> types;
    for (const Json& e : v) {
      if (!e.is_string()) return TypeError(key, "an array of actor type names");
      v1::ActorType t;
      if (absl::Status s = ParseActorType(e.get<std::string>(), t); !s.ok()) {
        return absl::InvalidArgumentError(absl::StrFormat("config key %s: %s", key, s.message()));
      }
      types.push_back(t);
    }
    p.forecast_actor_types = std::move(types);
    return absl::OkStatus();
  });
  r.Custom("kinematic_forecasts", [&p](const Json& v, const std::string& key) {
    if (!v.is_object()) {
      return TypeError(key, "an object of actor type name -> \"constant_velocity\" or \"ctrv\"");
    }
    std::vector<KinematicForecast> forecasts;
    for (const auto& [type_name, forecaster] : v.items()) {
      KinematicForecast f;
      if (absl::Status s = ParseActorType(type_name, f.type); !s.ok()) {
        return absl::InvalidArgumentError(absl::StrFormat("config key %s: %s", key, s.message()));
      }
      if (!forecaster.is_string()) return TypeError(key + "." + type_name, "a forecaster name");
      if (absl::Status s = ParseForecastMethod(forecaster.get<std::string>(), f.method);
          !s.ok()) {
        return absl::InvalidArgumentError(
            absl::StrFormat("config key %s.%s: %s", key, type_name, s.message()));
      }
      forecasts.push_back(f);
    }
    p.kinematic_forecasts = std::move(forecasts);
    return absl::OkStatus();
  });
  r.Int("min_history_states", p.min_history_states);
  r.Int("max_state_age_ms", p.max_state_age_ms);
  r.Bool("skip_stationary", p.skip_stationary);
  r.Double("stationary_max_displacement", p.stationary_max_displacement);
  r.Double("max_lane_distance", p.max_lane_distance);
  r.Int("min_lane_roi_segments", p.min_lane_roi_segments);
  return r.Apply(j);
}

absl::Status ApplyTls(const Json& j, TlsConfig& t) {
  ObjectReader r("tls");
  r.String("cert_file", t.cert_file);
  r.String("key_file", t.key_file);
  r.String("client_ca_file", t.client_ca_file);
  return r.Apply(j);
}

absl::Status Range(bool ok, const char* key, const char* rule) {
  if (ok) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrFormat("config key %s: must be %s", key, rule));
}

}  // namespace

absl::Status ParseActorType(std::string_view name, v1::ActorType& out) {
  std::string upper;
  for (char c : name) upper += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (upper.rfind("ACTOR_TYPE_", 0) != 0) upper = "ACTOR_TYPE_" + upper;
  v1::ActorType t;
  if (!v1::ActorType_Parse(upper, &t) || t == v1::ACTOR_TYPE_UNSPECIFIED) {
    return absl::InvalidArgumentError(absl::StrFormat("unknown actor type '%s'", name));
  }
  out = t;
  return absl::OkStatus();
}

absl::Status ParseForecastMethod(std::string_view name, v1::ForecastMethod& out) {
  std::string upper;
  for (char c : name) upper += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (upper.rfind("FORECAST_METHOD_", 0) != 0) upper = "FORECAST_METHOD_" + upper;
  if (upper == "FORECAST_METHOD_CONSTANT_VELOCITY") {
    out = v1::FORECAST_METHOD_CONSTANT_VELOCITY;
  } else if (upper == "FORECAST_METHOD_CTRV") {
    out = v1::FORECAST_METHOD_CTRV;
  } else {
    return absl::InvalidArgumentError(absl::StrFormat(
        "unknown kinematic forecaster '%s' (constant_velocity or ctrv)", name));
  }
  return absl::OkStatus();
}

absl::Status ParseConfigJson(std::string_view text, ServerConfig& c) {
  const Json j = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError("config: not valid JSON");
  ObjectReader r("");
  r.String("listen", c.listen);
  r.String("store", c.store);
  r.Bool("read_only", c.read_only);
  r.String("weights", c.weights);
  r.String("model_repository", c.model_repository);
  r.Custom("model_version_policy", [&c](const Json& v, const std::string&) {
    return ApplyVersionPolicy(v, c.model_version_policy);
  });
  r.Custom("model_labels", [&c](const Json& v, const std::string&) {
    return ApplyModelLabels(v, c.model_labels);
  });
  r.Int("workers", c.workers);
  r.Int("engine_threads", c.engine_threads);
  r.Int("map_workers", c.map_workers);
  r.Int64("region_cache_bytes", c.region_cache_bytes);
  r.Double("region_tile_m", c.region_tile_m);
  r.Double("map_refresh_interval_seconds", c.map_refresh_interval_seconds);
  r.Custom("auth_token", [](const Json&, const std::string& key) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "config key %s: put the token in a file and name it with auth_token_file (or set "
        "LANERCNN_AUTH_TOKEN)",
        key));
  });
  r.String("auth_token_file", c.auth_token_file);
  r.Custom("tls", [&c](const Json& v, const std::string&) { return ApplyTls(v, c.tls); });
  r.String("metrics_listen", c.metrics_listen);
  r.Double("drain_timeout_seconds", c.drain_timeout_seconds);
  r.Double("max_connection_age_seconds", c.max_connection_age_seconds);
  r.String("log_level", c.log_level);
  r.String("log_format", c.log_format);
  r.Bool("reflection", c.reflection);
  r.Custom("limits", [&c](const Json& v, const std::string&) { return ApplyLimits(v, c.limits); });
  r.Custom("forecast_policy",
           [&c](const Json& v, const std::string&) { return ApplyPolicy(v, c.forecast_policy); });
  return r.Apply(j);
}

absl::Status LoadConfigFile(const std::string& path, ServerConfig& config) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrFormat("cannot read config file %s", path));
  std::stringstream ss;
  ss << in.rdbuf();
  absl::Status s = ParseConfigJson(ss.str(), config);
  if (!s.ok()) return absl::InvalidArgumentError(absl::StrFormat("%s: %s", path, s.message()));
  return absl::OkStatus();
}

absl::Status ValidateConfig(const ServerConfig& c) {
  const ServerLimits& l = c.limits;
  const ForecastPolicy& p = c.forecast_policy;
  const absl::Status checks[] = {
      Range(!c.listen.empty() && c.listen.find(':') != std::string::npos, "listen", "host:port"),
      Range(!c.store.empty(), "store", "a path"),
      Range(!c.weights.empty() || !c.model_repository.empty(), "weights",
            "a path (or set model_repository)"),
      Range(c.workers >= 0 && c.workers <= 1024, "workers", "in [0, 1024]"),
      Range(c.engine_threads >= 0 && c.engine_threads <= 1024, "engine_threads", "in [0, 1024]"),
      Range(c.map_workers >= 1 && c.map_workers <= 64, "map_workers", "in [1, 64]"),
      Range(c.region_cache_bytes >= 0, "region_cache_bytes", ">= 0"),
      Range(std::isfinite(c.region_tile_m) && c.region_tile_m >= 1 && c.region_tile_m <= 10000,
            "region_tile_m", "in [1, 10000]"),
      Range(std::isfinite(c.map_refresh_interval_seconds) && c.map_refresh_interval_seconds >= 0,
            "map_refresh_interval_seconds", ">= 0"),
      Range(c.tls.cert_file.empty() == c.tls.key_file.empty(), "tls.key_file",
            "set together with tls.cert_file"),
      Range(c.tls.client_ca_file.empty() || !c.tls.cert_file.empty(), "tls.client_ca_file",
            "used only with tls.cert_file"),
      Range(std::isfinite(c.drain_timeout_seconds) && c.drain_timeout_seconds >= 0,
            "drain_timeout_seconds", ">= 0"),
      Range(std::isfinite(c.max_connection_age_seconds) && c.max_connection_age_seconds >= 0 &&
                c.max_connection_age_seconds <= 86400,
            "max_connection_age_seconds", "in [0, 86400]"),
      Range(c.log_format == "text" || c.log_format == "json", "log_format", "text or json"),
      Range(c.log_level == "trace" || c.log_level == "debug" || c.log_level == "info" ||
                c.log_level == "warn" || c.log_level == "error" || c.log_level == "off",
            "log_level", "trace, debug, info, warn, error or off"),
      Range(l.max_actors_per_request >= 1, "limits.max_actors_per_request", ">= 1"),
      Range(l.max_states_per_actor >= 1, "limits.max_states_per_actor", ">= 1"),
      Range(l.max_receive_message_bytes >= 1024 && l.max_receive_message_bytes <= INT32_MAX,
            "limits.max_receive_message_bytes", "in [1024, 2^31 - 1]"),
      Range(l.max_queue_depth >= 0, "limits.max_queue_depth", ">= 0"),
      Range(l.max_predict_streams >= 0, "limits.max_predict_streams", ">= 0"),
      Range(l.max_pending_stream_ticks >= 1, "limits.max_pending_stream_ticks", ">= 1"),
      Range(l.default_num_modes >= 1 && l.default_num_modes <= 6, "limits.default_num_modes",
            "in [1, 6]"),
      Range(l.max_map_bytes >= 1, "limits.max_map_bytes", ">= 1"),
      Range(l.max_query_results >= 1, "limits.max_query_results", ">= 1"),
      Range(std::isfinite(l.max_query_radius) && l.max_query_radius > 0, "limits.max_query_radius",
            "> 0"),
      Range(l.max_list_page_size >= 1, "limits.max_list_page_size", ">= 1"),
      Range(std::isfinite(l.max_distance_from_map) && l.max_distance_from_map >= 0,
            "limits.max_distance_from_map", ">= 0"),
      Range(l.max_batch_items >= 0, "limits.max_batch_items", ">= 0"),
      Range(l.max_batch_actors >= 0, "limits.max_batch_actors", ">= 0"),
      Range(c.model_version_policy.latest >= 1 && c.model_version_policy.latest <= 16,
            "model_version_policy.latest", "in [1, 16]"),
      Range(c.model_version_policy.specific.size() <= 16, "model_version_policy.specific",
            "at most 16 versions"),
      Range(!c.model_repository.empty() || c.model_version_policy.latest == 1,
            "model_version_policy.latest", "1 without model_repository"),
      Range(p.min_history_states >= 1, "forecast_policy.min_history_states", ">= 1"),
      Range(p.max_state_age_ms >= 0, "forecast_policy.max_state_age_ms", ">= 0"),
      Range(std::isfinite(p.stationary_max_displacement) && p.stationary_max_displacement >= 0,
            "forecast_policy.stationary_max_displacement", ">= 0"),
      Range(std::isfinite(p.max_lane_distance) && p.max_lane_distance > 0,
            "forecast_policy.max_lane_distance", "> 0"),
      Range(p.min_lane_roi_segments >= 1, "forecast_policy.min_lane_roi_segments", ">= 1"),
  };
  for (const absl::Status& s : checks) {
    if (!s.ok()) return s;
  }
  for (int64_t v : c.model_version_policy.specific) {
    if (v < 1) return Range(false, "model_version_policy.specific", "versions >= 1");
  }
  for (const auto& [label, version] : c.model_labels) {
    if (!IsValidModelLabel(label)) {
      return Range(false, "model_labels", "labels of 1 to 64 characters of [a-z0-9_-]");
    }
    if (version < 1) return Range(false, ("model_labels." + label).c_str(), "a version >= 1");
  }
  return absl::OkStatus();
}

absl::Status ResolveAuthToken(ServerConfig& config) {
  if (config.auth_token_file.empty()) return absl::OkStatus();
  std::ifstream in(config.auth_token_file);
  if (!in) {
    return absl::NotFoundError(
        absl::StrFormat("cannot read auth_token_file %s", config.auth_token_file));
  }
  std::string line;
  std::getline(in, line);
  while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
  size_t start = 0;
  while (start < line.size() && std::isspace(static_cast<unsigned char>(line[start]))) ++start;
  line = line.substr(start);
  if (line.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("auth_token_file %s holds no token", config.auth_token_file));
  }
  config.auth_token = line;
  return absl::OkStatus();
}

std::string WeakTokenWarning(const std::string& token) {
  if (token.empty() || token.size() >= kMinStrongTokenBytes) return "";
  return absl::StrFormat(
      "the auth token is %d bytes long, so it can be guessed; use at least %d random bytes "
      "(e.g. openssl rand -hex 32)",
      token.size(), kMinStrongTokenBytes);
}

namespace {

std::optional<std::string> ReadSmallFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  std::string line;
  std::getline(in, line);
  return line;
}

std::optional<double> PositiveNumber(const std::string& text) {
  double v = 0;
  if (!absl::SimpleAtod(text, &v) || !(v > 0) || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace

std::optional<double> CgroupCpuQuota(const std::optional<std::string>& cpu_max,
                                     const std::optional<std::string>& cfs_quota_us,
                                     const std::optional<std::string>& cfs_period_us) {
  if (cpu_max.has_value()) {
    // "max 100000" (no limit) or "<quota> <period>" in microseconds.
    const std::vector<std::string> parts = absl::StrSplit(*cpu_max, ' ', absl::SkipWhitespace());
    if (parts.size() != 2 || parts[0] == "max") return std::nullopt;
    const auto quota = PositiveNumber(parts[0]);  // -1 in v1 means none: not positive.
    const auto period = PositiveNumber(std::string(absl::StripAsciiWhitespace(parts[1])));
    if (!quota || !period) return std::nullopt;
    return *quota / *period;
  }
  if (!cfs_quota_us || !cfs_period_us) return std::nullopt;
  const auto quota = PositiveNumber(std::string(absl::StripAsciiWhitespace(*cfs_quota_us)));
  const auto period = PositiveNumber(std::string(absl::StripAsciiWhitespace(*cfs_period_us)));
  if (!quota || !period) return std::nullopt;
  return *quota / *period;
}

int UsableCores(const std::string& cgroup_root) {
  int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const auto quota = CgroupCpuQuota(ReadSmallFile(cgroup_root + "/cpu.max"),
                                    ReadSmallFile(cgroup_root + "/cpu/cpu.cfs_quota_us"),
                                    ReadSmallFile(cgroup_root + "/cpu/cpu.cfs_period_us"));
  if (quota) cores = std::clamp(static_cast<int>(std::ceil(*quota - 1e-9)), 1, cores);
  return cores;
}

ThreadPlan PlanThreads(const ServerConfig& config, int cores) {
  cores = std::max(1, cores);
  ThreadPlan plan;
  plan.workers = config.workers > 0 ? config.workers : cores;
  plan.engine_threads =
      config.engine_threads > 0 ? config.engine_threads : std::max(1, cores / plan.workers);
  return plan;
}

v1::ServerLimits ToProto(const ServerLimits& l) {
  v1::ServerLimits out;
  out.set_max_actors_per_request(l.max_actors_per_request);
  out.set_max_states_per_actor(l.max_states_per_actor);
  out.set_max_receive_message_bytes(l.max_receive_message_bytes);
  out.set_max_queue_depth(l.max_queue_depth);
  out.set_max_predict_streams(l.max_predict_streams);
  out.set_max_pending_stream_ticks(l.max_pending_stream_ticks);
  out.set_default_num_modes(l.default_num_modes);
  out.set_max_map_bytes(l.max_map_bytes);
  out.set_max_query_results(l.max_query_results);
  out.set_max_query_radius(l.max_query_radius);
  out.set_max_list_page_size(l.max_list_page_size);
  out.set_max_distance_from_map(l.max_distance_from_map);
  out.set_max_batch_items(l.max_batch_items);
  out.set_max_batch_actors(l.max_batch_actors);
  return out;
}

v1::ForecastPolicy ToProto(const ForecastPolicy& p) {
  v1::ForecastPolicy out;
  for (v1::ActorType t : p.forecast_actor_types) out.add_forecast_actor_types(t);
  for (const KinematicForecast& f : p.kinematic_forecasts) {
    v1::KinematicForecast* k = out.add_kinematic_forecasts();
    k->set_actor_type(f.type);
    k->set_method(f.method);
  }
  out.set_min_history_states(p.min_history_states);
  out.set_max_state_age_ms(p.max_state_age_ms);
  out.set_skip_stationary(p.skip_stationary);
  out.set_stationary_max_displacement(p.stationary_max_displacement);
  out.set_max_lane_distance(p.max_lane_distance);
  out.set_min_lane_roi_segments(p.min_lane_roi_segments);
  return out;
}

bool IsValidModelLabel(std::string_view label) {
  if (label.empty() || label.size() > 64) return false;
  for (char ch : label) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '-';
    if (!ok) return false;
  }
  return true;
}

}  // namespace lanercnn::server
