#include "model_registry.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "google/protobuf/util/time_util.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/model/safetensors.h"
#include <nlohmann/json.hpp>

namespace lanercnn::server {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

absl::StatusOr<std::string> ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrFormat("cannot read %s", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Two parallel eastbound lanes, 80 one-metre segments each, left/right
// neighbours of each other, as a region the engine can run on.
mapdb::RegionGraph SyntheticRegion() {
  mapdb::RegionData data;
  data.map_id = "warmup";
  data.map_version = 1;
  const int n = 80;
  for (int lane = 0; lane < 2; ++lane) {
    mapdb::RegionLane l;
    l.map_index = lane;
    l.source_id = lane == 0 ? "right" : "left";
    l.attributes.lane_type = mapdb::LaneType::kVehicle;
    l.map_segment_count = n;
    data.lanes.push_back(l);
    for (int i = 0; i < n; ++i) {
      mapdb::RegionSegment s;
      s.map_index = lane * n + i;
      s.lane = lane;
      s.index_in_lane = i;
      s.start = {static_cast<double>(i), 3.5 * lane};
      s.end = {static_cast<double>(i + 1), 3.5 * lane};
      s.center = {i + 0.5, 3.5 * lane};
      s.heading = 0.0;
      s.length = 1.0;
      data.segments.push_back(s);
      data.segment_left.push_back(lane == 0 ? n + i : -1);
      data.segment_right.push_back(lane == 1 ? i : -1);
    }
  }
  data.lane_relations.push_back({0, 1, mapdb::LaneRelationType::kLeft, true, false});
  data.lane_relations.push_back({1, 0, mapdb::LaneRelationType::kRight, true, false});
  return mapdb::RegionGraph(std::move(data));
}

input::Window SyntheticWindow(const model::ModelConfig& config) {
  input::Window w;
  w.id = "warmup";
  w.map_id = "warmup";
  w.past_steps = config.past_steps;
  w.future_steps = config.future_steps;
  w.dt = config.dt;
  const double starts[3][3] = {{10.0, 0.0, 8.0}, {14.0, 3.5, 6.0}, {25.0, 0.0, 2.0}};
  for (int a = 0; a < 3; ++a) {
    input::WindowTrack t;
    t.id = absl::StrFormat("warmup-%d", a);
    t.type = input::ActorType::kVehicle;
    t.steps.resize(config.past_steps + config.future_steps);
    for (int i = 0; i < config.past_steps; ++i) {
      const double tt = (i - (config.past_steps - 1)) * config.dt;
      t.steps[i].valid = true;
      t.steps[i].x = starts[a][0] + 10.0 + starts[a][2] * tt;
      t.steps[i].y = starts[a][1];
      t.steps[i].heading = 0.0;
    }
    w.tracks.push_back(std::move(t));
    w.target_indices.push_back(a);
  }
  return w;
}

}  // namespace

absl::Status Warmup(const model::Engine& engine) {
  const mapdb::RegionGraph region = SyntheticRegion();
  const input::Window window = SyntheticWindow(engine.config());
  const std::vector<int32_t> targets = {0, 1, 2};
  auto out = engine.Predict(window, region, targets);
  if (!out.ok()) {
    return absl::FailedPreconditionError(
        absl::StrFormat("warm-up forward pass failed: %s", out.status().message()));
  }
  for (const model::ActorForecast& f : out->actors) {
    for (const model::ModeForecast& m : f.modes) {
      for (const auto& p : m.positions) {
        if (!std::isfinite(p.x()) || !std::isfinite(p.y())) {
          return absl::FailedPreconditionError("warm-up forward pass gave non-finite positions");
        }
      }
    }
  }
  return absl::OkStatus();
}

v1::ModelInfo DescribeModel(const model::Engine& engine, int64_t version,
                            const std::string& weights_sha256) {
  const model::ModelConfig& c = engine.config();
  v1::ModelInfo info;
  info.set_name("lanercnn");
  info.set_version(version);
  info.set_weights_sha256(weights_sha256);
  *info.mutable_loaded_time() = google::protobuf::util::TimeUtil::GetCurrentTime();
  info.set_history_seconds(c.past_steps * c.dt);
  info.set_horizon_seconds(c.future_steps * c.dt);
  info.set_output_rate_hz(static_cast<int32_t>(std::lround(1.0 / c.dt)));
  info.set_max_modes(c.num_modes);
  return info;
}

ModelPtr ModelSet::Default() const {
  const auto it = versions.find(default_version);
  return it == versions.end() ? nullptr : it->second;
}

std::vector<std::string> ModelSet::LabelsOf(int64_t version) const {
  std::vector<std::string> out;
  for (const auto& [label, v] : labels) {
    if (v == version) out.push_back(label);
  }
  return out;
}

// Numbers of nested objects are named by their path, e.g.
// "sources.interaction.minFDE6"; other values are not metrics.
void FlattenMetrics(const nlohmann::json& j, const std::string& prefix, int depth,
                    std::map<std::string, double>& out) {
  for (const auto& [key, value] : j.items()) {
    const std::string name = prefix.empty() ? key : prefix + "." + key;
    if (value.is_number()) {
      out[name] = value.get<double>();
    } else if (value.is_object() && depth < 4) {
      FlattenMetrics(value, name, depth + 1, out);
    }
  }
}

std::map<std::string, double> ParseValMetrics(const std::string& json) {
  std::map<std::string, double> out;
  const auto j = nlohmann::json::parse(json, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return out;
  FlattenMetrics(j, "", 0, out);
  return out;
}

std::vector<int64_t> ListRepositoryVersions(const std::string& repository) {
  std::vector<int64_t> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(repository, ec)) {
    if (!entry.is_directory()) continue;
    const std::string name = entry.path().filename().string();
    if (name.empty() || name.size() > 18 ||
        name.find_first_not_of("0123456789") != std::string::npos) {
      continue;
    }
    const int64_t v = std::stoll(name);
    if (v >= 1) out.push_back(v);
  }
  std::sort(out.begin(), out.end());
  return out;
}

absl::StatusOr<std::vector<int64_t>> SelectVersions(const ModelVersionPolicy& policy,
                                                    const std::vector<int64_t>& present,
                                                    std::optional<int64_t> upto) {
  auto has = [&present](int64_t v) {
    return std::binary_search(present.begin(), present.end(), v);
  };
  if (upto && !has(*upto)) {
    return absl::NotFoundError(absl::StrFormat("model version %d not found", *upto));
  }
  if (!policy.specific.empty()) {
    std::vector<int64_t> out = policy.specific;
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    if (upto && !std::binary_search(out.begin(), out.end(), *upto)) {
      return absl::NotFoundError(absl::StrFormat(
          "model version %d is not one of the versions the specific policy serves", *upto));
    }
    for (int64_t v : out) {
      if (!has(v)) {
        return absl::NotFoundError(absl::StrFormat(
            "model version %d (model_version_policy.specific) not found", v));
      }
    }
    return out;
  }
  std::vector<int64_t> out;
  for (auto it = present.rbegin(); it != present.rend(); ++it) {
    if (upto && *it > *upto) continue;
    out.push_back(*it);
    if (static_cast<int>(out.size()) == policy.latest) break;
  }
  if (out.empty()) return absl::NotFoundError("no model version directory");
  std::sort(out.begin(), out.end());
  return out;
}

ModelRegistry::ModelRegistry(Options options) : options_(std::move(options)) {}

ModelPtr ModelRegistry::Current() const {
  const ModelSetPtr set = current_.load();
  return set ? set->Default() : nullptr;
}

RpcError ModelRegistry::Select(int64_t version, const std::string& label, ModelPtr& out) const {
  const ModelSetPtr set = current_.load();
  if (!set) return Unavailable(v1::ERROR_REASON_WARMING_UP, "no model loaded yet", 1.0);
  int64_t want = set->default_version;
  bool found = true;
  if (!label.empty()) {
    const auto it = set->labels.find(label);
    found = it != set->labels.end();
    if (found) want = it->second;
  } else if (version != 0) {
    want = version;
  }
  const auto it = set->versions.find(want);
  if (found && it != set->versions.end()) {
    out = it->second;
    return RpcError{};
  }
  std::string served, labels;
  for (const auto& [v, m] : set->versions) {
    absl::StrAppend(&served, served.empty() ? "" : ",", v);
  }
  for (const auto& [l, v] : set->labels) {
    absl::StrAppend(&labels, labels.empty() ? "" : ",", l, "=", v);
  }
  RpcError e;
  e.code = absl::StatusCode::kFailedPrecondition;
  e.reason = v1::ERROR_REASON_MODEL_VERSION_UNAVAILABLE;
  e.message = !label.empty()
                  ? absl::StrFormat("model label '%s' is not served by this server (labels: %s)",
                                    label, labels.empty() ? "none" : labels)
                  : absl::StrFormat(
                        "model version %d is not served by this server (it serves versions %s)",
                        version, served);
  if (!label.empty()) {
    e.metadata["requested_label"] = label;
  } else {
    e.metadata["requested_version"] = std::to_string(version);
  }
  e.metadata["served_versions"] = served;
  e.metadata["labels"] = labels;
  return e;
}

absl::StatusOr<std::string> ModelRegistry::WeightsOf(int64_t version) const {
  const fs::path dir = fs::path(options_.repository) / std::to_string(version);
  std::error_code ec;
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && entry.path().extension() == ".safetensors") {
      files.push_back(entry.path());
    }
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    return absl::NotFoundError(
        absl::StrFormat("model version directory %s holds no *.safetensors file", dir.string()));
  }
  return files.front().string();
}

absl::StatusOr<std::vector<std::pair<int64_t, std::string>>> ModelRegistry::Resolve(
    std::optional<int64_t> version) const {
  std::vector<std::pair<int64_t, std::string>> out;
  if (options_.repository.empty()) {
    if (version && *version != 1) {
      return absl::NotFoundError(absl::StrFormat(
          "model version %d not found: this server serves the single weights file %s as "
          "version 1 (configure model_repository for numbered versions)",
          *version, options_.weights));
    }
    for (int64_t v : options_.policy.specific) {
      if (v != 1) {
        return absl::NotFoundError(absl::StrFormat(
            "model version %d (model_version_policy.specific) not found: a single weights file "
            "is version 1 (configure model_repository for numbered versions)",
            v));
      }
    }
    if (!fs::exists(options_.weights)) {
      return absl::NotFoundError(absl::StrFormat(
          "weights file %s does not exist (train a model with lanercnn-train, see docs/model.md, "
          "or pass --weights PATH)",
          options_.weights));
    }
    out.emplace_back(1, options_.weights);
    return out;
  }
  std::error_code ec;
  if (!fs::is_directory(options_.repository, ec)) {
    return absl::NotFoundError(
        absl::StrFormat("model repository %s is not a directory", options_.repository));
  }
  const std::vector<int64_t> present = ListRepositoryVersions(options_.repository);
  if (present.empty()) {
    return absl::NotFoundError(
        absl::StrFormat("model repository %s holds no version directory", options_.repository));
  }
  auto versions = SelectVersions(options_.policy, present, version);
  if (!versions.ok()) {
    return absl::NotFoundError(
        absl::StrFormat("%s in %s", versions.status().message(), options_.repository));
  }
  for (int64_t v : *versions) {
    auto path = WeightsOf(v);
    if (!path.ok()) return path.status();
    out.emplace_back(v, *path);
  }
  return out;
}

absl::StatusOr<ModelPtr> ModelRegistry::LoadAndWarm(int64_t version, const std::string& path,
                                                    double* load_s, double* warm_s) const {
  auto t = Clock::now();
  auto bytes = ReadBytes(path);
  if (!bytes.ok()) return bytes.status();
  auto engine = model::Engine::Load(path);
  if (!engine.ok()) {
    return absl::FailedPreconditionError(
        absl::StrFormat("cannot load weights %s: %s", path, engine.status().message()));
  }
  if (load_s != nullptr) *load_s += SecondsSince(t);
  t = Clock::now();
  if (absl::Status s = Warmup(*engine); !s.ok()) {
    return absl::FailedPreconditionError(absl::StrFormat("%s: %s", path, s.message()));
  }
  if (warm_s != nullptr) *warm_s += SecondsSince(t);
  auto loaded =
      std::make_shared<LoadedModel>(LoadedModel{*std::move(engine), v1::ModelInfo(), path});
  loaded->info = DescribeModel(loaded->engine, version, mapdb::Sha256Hex(*bytes));
  // The model card: the trainer's validation metrics, when the file has them.
  if (auto file = model::SafetensorsFile::Parse(*std::move(bytes), path); file.ok()) {
    if (auto it = file->metadata().find("val_metrics"); it != file->metadata().end()) {
      for (const auto& [k, v] : ParseValMetrics(it->second)) {
        (*loaded->info.mutable_val_metrics())[k] = v;
      }
    }
  }
  return ModelPtr(std::move(loaded));
}

absl::StatusOr<ModelSetPtr> ModelRegistry::LoadSet(
    const std::vector<std::pair<int64_t, std::string>>& where, double* load_s, double* warm_s,
    RpcError* error) const {
  auto set = std::make_shared<ModelSet>();
  for (const auto& [version, path] : where) {
    auto model = LoadAndWarm(version, path, load_s, warm_s);
    if (!model.ok()) {
      if (error != nullptr) {
        error->code = absl::StatusCode::kFailedPrecondition;
        error->reason = v1::ERROR_REASON_MODEL_LOAD_FAILED;
        error->message =
            absl::StrFormat("%s; the previous model keeps serving", model.status().message());
        error->metadata["version"] = std::to_string(version);
        error->metadata["path"] = path;
      }
      return model.status();
    }
    set->versions[version] = *std::move(model);
  }
  set->labels = options_.labels;
  for (const auto& [label, version] : set->labels) {
    if (!set->versions.contains(version)) {
      std::string served;
      for (const auto& [v, m] : set->versions) absl::StrAppend(&served, served.empty() ? "" : ",", v);
      const std::string message = absl::StrFormat(
          "model label '%s' points at version %d, which the model_version_policy does not serve "
          "(it serves %s)",
          label, version, served);
      if (error != nullptr) {
        error->code = absl::StatusCode::kFailedPrecondition;
        error->reason = v1::ERROR_REASON_MODEL_LOAD_FAILED;
        error->message = message + "; the previous models keep serving";
        error->metadata["label"] = label;
        error->metadata["version"] = std::to_string(version);
      }
      return absl::FailedPreconditionError(message);
    }
  }
  const auto stable = set->labels.find("stable");
  set->default_version =
      stable != set->labels.end() ? stable->second : set->versions.rbegin()->first;
  return ModelSetPtr(std::move(set));
}

absl::Status ModelRegistry::LoadInitial() {
  auto where = Resolve(std::nullopt);
  if (!where.ok()) return where.status();
  auto set = LoadSet(*where, nullptr, nullptr, nullptr);
  if (!set.ok()) return set.status();
  current_.store(*std::move(set));
  return absl::OkStatus();
}

ModelRegistry::ReloadOutcome ModelRegistry::Reload(std::optional<int64_t> version) {
  ReloadOutcome out;
  bool expected = false;
  if (!reloading_.compare_exchange_strong(expected, true)) {
    out.error.code = absl::StatusCode::kAborted;
    out.error.reason = v1::ERROR_REASON_RELOAD_IN_PROGRESS;
    out.error.message = "another model reload is in progress";
    out.error.retry_delay_seconds = 1.0;
    return out;
  }
  auto finish = [&](RpcError e) {
    {
      std::lock_guard<std::mutex> lock(result_mutex_);
      last_reload_result_ =
          e.ok() ? "OK" : absl::StrFormat("%s: %s", StatusCodeName(e.code), e.message);
    }
    out.error = std::move(e);
    reloading_.store(false);
    return out;
  };
  if (version && *version < 1) {
    return finish(InvalidField("version", absl::StrFormat("must be >= 1, got %d", *version)));
  }
  auto where = Resolve(version);
  if (!where.ok()) {
    RpcError e = FromAbsl(where.status(), v1::ERROR_REASON_MODEL_VERSION_NOT_FOUND);
    if (version) e.metadata["version"] = std::to_string(*version);
    return finish(std::move(e));
  }
  double load_s = 0, warm_s = 0;
  RpcError load_error;
  auto set = LoadSet(*where, &load_s, &warm_s, &load_error);
  if (!set.ok()) return finish(std::move(load_error));
  ModelSetPtr previous = current_.exchange(*set);
  if (previous && previous->Default()) {
    *out.response.mutable_previous_model() = previous->Default()->info;
  }
  *out.response.mutable_model() = (*set)->Default()->info;
  *out.response.mutable_load_duration() =
      google::protobuf::util::TimeUtil::NanosecondsToDuration(static_cast<int64_t>(load_s * 1e9));
  *out.response.mutable_warmup_duration() =
      google::protobuf::util::TimeUtil::NanosecondsToDuration(static_cast<int64_t>(warm_s * 1e9));
  return finish(RpcError{});
}

std::string ModelRegistry::last_reload_result() const {
  std::lock_guard<std::mutex> lock(result_mutex_);
  return last_reload_result_;
}

}  // namespace lanercnn::server
