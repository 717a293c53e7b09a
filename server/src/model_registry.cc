#include "lanercnn/server/model_registry.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "absl/strings/str_format.h"
#include "google/protobuf/util/time_util.h"
#include "lanercnn/mapdb/map_store.h"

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

scenes::Window SyntheticWindow(const model::ModelConfig& config) {
  scenes::Window w;
  w.id = "warmup";
  w.map_id = "warmup";
  w.past_steps = config.past_steps;
  w.future_steps = config.future_steps;
  w.dt = config.dt;
  const double starts[3][3] = {{10.0, 0.0, 8.0}, {14.0, 3.5, 6.0}, {25.0, 0.0, 2.0}};
  for (int a = 0; a < 3; ++a) {
    scenes::WindowTrack t;
    t.id = absl::StrFormat("warmup-%d", a);
    t.type = scenes::ActorType::kVehicle;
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
  const scenes::Window window = SyntheticWindow(engine.config());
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

ModelRegistry::ModelRegistry(Options options) : options_(std::move(options)) {}

absl::StatusOr<std::pair<int64_t, std::string>> ModelRegistry::Resolve(
    std::optional<int64_t> version) const {
  if (options_.repository.empty()) {
    if (version && *version != 1) {
      return absl::NotFoundError(absl::StrFormat(
          "model version %d not found: this server serves the single weights file %s as "
          "version 1 (configure model_repository for numbered versions)",
          *version, options_.weights));
    }
    if (!fs::exists(options_.weights)) {
      return absl::NotFoundError(absl::StrFormat(
          "weights file %s does not exist (train a model with lanercnn-train, see docs/model.md, "
          "or pass --weights PATH)",
          options_.weights));
    }
    return std::make_pair(int64_t{1}, options_.weights);
  }
  std::error_code ec;
  if (!fs::is_directory(options_.repository, ec)) {
    return absl::NotFoundError(
        absl::StrFormat("model repository %s is not a directory", options_.repository));
  }
  int64_t best = -1;
  for (const auto& entry : fs::directory_iterator(options_.repository, ec)) {
    if (!entry.is_directory()) continue;
    const std::string name = entry.path().filename().string();
    if (name.empty() || name.size() > 18 ||
        name.find_first_not_of("0123456789") != std::string::npos) {
      continue;
    }
    const int64_t v = std::stoll(name);
    if (v < 1) continue;
    if (version ? v == *version : v > best) best = v;
  }
  if (best < 0) {
    return absl::NotFoundError(
        version ? absl::StrFormat("model version %d not found in %s", *version, options_.repository)
                : absl::StrFormat("model repository %s holds no version directory",
                                  options_.repository));
  }
  const fs::path dir = fs::path(options_.repository) / std::to_string(best);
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
  return std::make_pair(best, files.front().string());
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
  if (load_s != nullptr) *load_s = SecondsSince(t);
  t = Clock::now();
  if (absl::Status s = Warmup(*engine); !s.ok()) {
    return absl::FailedPreconditionError(absl::StrFormat("%s: %s", path, s.message()));
  }
  if (warm_s != nullptr) *warm_s = SecondsSince(t);
  auto loaded =
      std::make_shared<LoadedModel>(LoadedModel{*std::move(engine), v1::ModelInfo(), path});
  loaded->info = DescribeModel(loaded->engine, version, mapdb::Sha256Hex(*bytes));
  return ModelPtr(std::move(loaded));
}

absl::Status ModelRegistry::LoadInitial() {
  auto where = Resolve(std::nullopt);
  if (!where.ok()) return where.status();
  auto model = LoadAndWarm(where->first, where->second, nullptr, nullptr);
  if (!model.ok()) return model.status();
  current_.store(*std::move(model));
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
  auto model = LoadAndWarm(where->first, where->second, &load_s, &warm_s);
  if (!model.ok()) {
    RpcError e;
    e.code = absl::StatusCode::kFailedPrecondition;
    e.reason = v1::ERROR_REASON_MODEL_LOAD_FAILED;
    e.message = absl::StrFormat("%s; the previous model keeps serving", model.status().message());
    e.metadata["version"] = std::to_string(where->first);
    e.metadata["path"] = where->second;
    return finish(std::move(e));
  }
  ModelPtr previous = current_.exchange(*model);
  if (previous) *out.response.mutable_previous_model() = previous->info;
  *out.response.mutable_model() = (*model)->info;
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
