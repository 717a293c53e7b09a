#include "config.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fnmatch.h>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "lanercnn/base/json_fields.h"

namespace lanercnn::server {
namespace {

using base::Json;
using base::JsonFieldError;
using base::JsonFields;

constexpr char kWhat[] = "server config";

JsonFields<ServerLimits> LimitsFields() {
  JsonFields<ServerLimits> f(kWhat);
  f.Integer("max_actors_per_request", &ServerLimits::max_actors_per_request)
      .Integer("max_states_per_actor", &ServerLimits::max_states_per_actor)
      .Integer("max_receive_message_bytes", &ServerLimits::max_receive_message_bytes)
      .Integer("max_queue_depth", &ServerLimits::max_queue_depth)
      .Integer("max_predict_streams", &ServerLimits::max_predict_streams)
      .Integer("max_pending_stream_ticks", &ServerLimits::max_pending_stream_ticks)
      .Integer("default_num_modes", &ServerLimits::default_num_modes)
      .Integer("max_map_bytes", &ServerLimits::max_map_bytes)
      .Integer("max_query_results", &ServerLimits::max_query_results)
      .Number("max_query_radius", &ServerLimits::max_query_radius)
      .Integer("max_list_page_size", &ServerLimits::max_list_page_size)
      .Number("max_distance_from_map", &ServerLimits::max_distance_from_map)
      .Integer("max_batch_items", &ServerLimits::max_batch_items)
      .Integer("max_batch_actors", &ServerLimits::max_batch_actors);
  return f;
}

JsonFields<ModelVersionPolicy> VersionPolicyFields() {
  JsonFields<ModelVersionPolicy> f(kWhat);
  f.Integer("latest", &ModelVersionPolicy::latest)
      .IntegerList<int64_t>("specific", &ModelVersionPolicy::specific, INT64_MIN, INT64_MAX);
  return f;
}

absl::Status ReadModelLabels(const Json& j, const std::string& path, ServerConfig& c) {
  if (!j.is_object()) return JsonFieldError(kWhat, path, "must be an object of label -> version");
  std::map<std::string, int64_t> out;
  for (const auto& [name, value] : j.items()) {
    auto v = base::ReadJsonInt(value, kWhat, path + "." + name, INT64_MIN, INT64_MAX);
    if (!v.ok()) return v.status();
    out[name] = *v;
  }
  c.model_labels = std::move(out);
  return absl::OkStatus();
}

absl::Status ReadMapModels(const Json& j, const std::string& path, ServerConfig& c) {
  if (!j.is_array()) {
    return JsonFieldError(kWhat, path,
                          "must be an array of {\"maps\": pattern, \"label\": model label}");
  }
  JsonFields<MapModelRule> fields(kWhat);
  fields.Text("maps", &MapModelRule::maps).Text("label", &MapModelRule::label);
  std::vector<MapModelRule> rules;
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string entry = absl::StrFormat("%s[%d]", path, i);
    MapModelRule rule;
    if (absl::Status s = fields.Read(j[i], rule, entry); !s.ok()) return s;
    if (!j[i].contains("maps") || !j[i].contains("label")) {
      return JsonFieldError(kWhat, entry, "needs both \"maps\" and \"label\"");
    }
    rules.push_back(std::move(rule));
  }
  c.map_models = std::move(rules);
  return absl::OkStatus();
}

absl::Status ReadActorTypes(const Json& j, const std::string& path, ForecastPolicy& p) {
  if (!j.is_array()) return JsonFieldError(kWhat, path, "must be an array of actor type names");
  std::vector<v1::ActorType> types;
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string entry = absl::StrFormat("%s[%d]", path, i);
    auto name = base::ReadJsonString(j[i], kWhat, entry);
    if (!name.ok()) return name.status();
    v1::ActorType t;
    if (absl::Status s = ParseActorType(*name, t); !s.ok()) {
      return JsonFieldError(kWhat, entry, absl::StrFormat("is not valid: %s", s.message()));
    }
    types.push_back(t);
  }
  p.forecast_actor_types = std::move(types);
  return absl::OkStatus();
}

absl::Status ReadKinematicForecasts(const Json& j, const std::string& path, ForecastPolicy& p) {
  if (!j.is_object()) {
    return JsonFieldError(kWhat, path,
                          "must be an object of actor type name -> \"constant_velocity\", "
                          "\"ctrv\" or \"kinematic_multimodal\"");
  }
  std::vector<KinematicForecast> forecasts;
  for (const auto& [type_name, forecaster] : j.items()) {
    const std::string entry = path + "." + type_name;
    KinematicForecast f;
    if (absl::Status s = ParseActorType(type_name, f.type); !s.ok()) {
      return JsonFieldError(kWhat, entry, absl::StrFormat("is not valid: %s", s.message()));
    }
    auto method = base::ReadJsonString(forecaster, kWhat, entry);
    if (!method.ok()) return method.status();
    if (absl::Status s = ParseForecastMethod(*method, f.method); !s.ok()) {
      return JsonFieldError(kWhat, entry, absl::StrFormat("is not valid: %s", s.message()));
    }
    forecasts.push_back(f);
  }
  p.kinematic_forecasts = std::move(forecasts);
  return absl::OkStatus();
}

JsonFields<ForecastPolicy> PolicyFields() {
  JsonFields<ForecastPolicy> f(kWhat);
  f.Custom("forecast_actor_types", ReadActorTypes)
      .Custom("kinematic_forecasts", ReadKinematicForecasts)
      .Integer("min_history_states", &ForecastPolicy::min_history_states)
      .Integer("max_state_age_ms", &ForecastPolicy::max_state_age_ms)
      .Flag("skip_stationary", &ForecastPolicy::skip_stationary)
      .Number("stationary_max_displacement", &ForecastPolicy::stationary_max_displacement)
      .Number("max_lane_distance", &ForecastPolicy::max_lane_distance)
      .Integer("min_lane_roi_segments", &ForecastPolicy::min_lane_roi_segments);
  return f;
}

JsonFields<TlsConfig> TlsFields() {
  JsonFields<TlsConfig> f(kWhat);
  f.Text("cert_file", &TlsConfig::cert_file)
      .Text("key_file", &TlsConfig::key_file)
      .Text("client_ca_file", &TlsConfig::client_ca_file);
  return f;
}

// Types only: the ranges are ValidateConfig's, checked after flags and the
// environment have had their say.
const JsonFields<ServerConfig>& ConfigFields() {
  static const auto* fields = [] {
    auto* f = new JsonFields<ServerConfig>(kWhat);
    f->Text("listen", &ServerConfig::listen)
        .Text("store", &ServerConfig::store)
        .Flag("read_only", &ServerConfig::read_only)
        .Text("weights", &ServerConfig::weights)
        .Text("model_repository", &ServerConfig::model_repository)
        .Object("model_version_policy", &ServerConfig::model_version_policy,
                VersionPolicyFields())
        .Custom("model_labels", ReadModelLabels)
        .Custom("map_models", ReadMapModels)
        .Integer("workers", &ServerConfig::workers)
        .Integer("engine_threads", &ServerConfig::engine_threads)
        .Integer("map_workers", &ServerConfig::map_workers)
        .Integer("region_cache_bytes", &ServerConfig::region_cache_bytes)
        .Number("region_tile_m", &ServerConfig::region_tile_m)
        .Number("map_refresh_interval_seconds", &ServerConfig::map_refresh_interval_seconds)
        .Integer("keep_map_versions", &ServerConfig::keep_map_versions)
        .Custom("auth_token",
                [](const Json&, const std::string& path, ServerConfig&) {
                  return JsonFieldError(kWhat, path,
                                        "is not read from a config: put the token in a file and "
                                        "name it with auth_token_file (or set "
                                        "LANERCNN_AUTH_TOKEN)");
                })
        .Text("auth_token_file", &ServerConfig::auth_token_file)
        .Object("tls", &ServerConfig::tls, TlsFields())
        .Text("metrics_listen", &ServerConfig::metrics_listen)
        .Number("drain_timeout_seconds", &ServerConfig::drain_timeout_seconds)
        .Number("max_connection_age_seconds", &ServerConfig::max_connection_age_seconds)
        .Text("log_level", &ServerConfig::log_level)
        .Text("log_format", &ServerConfig::log_format)
        .Flag("reflection", &ServerConfig::reflection)
        .Object("limits", &ServerConfig::limits, LimitsFields())
        .Object("forecast_policy", &ServerConfig::forecast_policy, PolicyFields());
    return f;
  }();
  return *fields;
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
  } else if (upper == "FORECAST_METHOD_KINEMATIC_MULTIMODAL") {
    out = v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL;
  } else {
    return absl::InvalidArgumentError(absl::StrFormat(
        "unknown kinematic forecaster '%s' (constant_velocity, ctrv or kinematic_multimodal)",
        name));
  }
  return absl::OkStatus();
}

absl::Status ParseConfigJson(std::string_view text, ServerConfig& c) {
  auto j = base::ParseJsonObject(text, kWhat);
  if (!j.ok()) return j.status();
  return ConfigFields().Read(*j, c);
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
      Range(c.keep_map_versions >= 1 && c.keep_map_versions <= 1000, "keep_map_versions",
            "in [1, 1000]"),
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
  for (size_t i = 0; i < c.map_models.size(); ++i) {
    const MapModelRule& rule = c.map_models[i];
    if (rule.maps.empty() || rule.maps.size() > 256) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "config key map_models[%d].maps: must be a pattern of 1 to 256 characters", i));
    }
    if (!c.model_labels.contains(rule.label)) {
      std::string known;
      for (const auto& [label, version] : c.model_labels) {
        absl::StrAppend(&known, known.empty() ? "" : ", ", label);
      }
      return absl::InvalidArgumentError(absl::StrFormat(
          "config key map_models[%d].label: '%s' is not one of model_labels (%s)", i, rule.label,
          known.empty() ? "none are configured" : known));
    }
  }
  return absl::OkStatus();
}

const MapModelRule* MatchMapModel(const std::vector<MapModelRule>& rules,
                                  std::string_view map_id) {
  const std::string id(map_id);  // fnmatch wants a terminated string.
  for (const MapModelRule& rule : rules) {
    if (fnmatch(rule.maps.c_str(), id.c_str(), 0) == 0) return &rule;
  }
  return nullptr;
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

v1::MapModelRule ToProto(const MapModelRule& rule) {
  v1::MapModelRule out;
  out.set_maps(rule.maps);
  out.set_model_label(rule.label);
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
