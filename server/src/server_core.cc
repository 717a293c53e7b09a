#include "server_core.h"

#include <omp.h>

#include <thread>

#include "absl/strings/str_format.h"
#include "google/protobuf/util/time_util.h"
#include "logging.h"

#ifndef LANERCNN_GIT_DESCRIBE
#define LANERCNN_GIT_DESCRIBE ""
#endif

namespace lanercnn::server {

std::string ServerVersion() {
  const std::string git = LANERCNN_GIT_DESCRIBE;
  return git.empty() ? std::string("0.1.0") : "0.1.0+" + git;
}

ServerCore::ServerCore(ServerConfig config)
    : config_(std::move(config)),
      plan_(PlanThreads(config_, UsableCores())),
      models_(ModelRegistry::Options{config_.weights, config_.model_repository,
                                     config_.model_version_policy, config_.model_labels}),
      auth_(config_.auth_token, config_.read_only),
      start_time_(google::protobuf::util::TimeUtil::GetCurrentTime()),
      start_steady_(std::chrono::steady_clock::now()) {
  stats_.AddGauge({"lanercnn_requests_in_flight",
                   "Predict requests and stream ticks queued or running.",
                   [this] { return static_cast<double>(in_flight.load()); }});
  stats_.AddGauge({"lanercnn_open_streams", "Open PredictStream calls.",
                   [this] { return static_cast<double>(open_streams.load()); }});
  stats_.AddGauge({"lanercnn_queue_depth", "Predict work waiting for a worker.", [this] {
                     return loaded_.load() ? static_cast<double>(predict_pool_->queued()) : 0.0;
                   }});
  stats_.AddGauge({"lanercnn_workers_busy", "Predict workers running a request.", [this] {
                     return loaded_.load() ? static_cast<double>(predict_pool_->running()) : 0.0;
                   }});
  stats_.AddGauge({"lanercnn_serving_state", "1 starting, 2 serving, 3 draining.",
                   [this] { return static_cast<double>(state_.load()); }});
  stats_.AddGauge({"lanercnn_region_cache_bytes", "Estimated bytes of cached map regions.", [this] {
                     return loaded_.load() ? static_cast<double>(regions_->bytes()) : 0.0;
                   }});
  stats_.AddGauge({"lanercnn_region_cache_entries", "Cached map regions.", [this] {
                     return loaded_.load() ? static_cast<double>(regions_->entries()) : 0.0;
                   }});
  stats_.AddGauge({"lanercnn_region_cache_hits_total", "Region lookups served from memory.",
                   [this] { return loaded_.load() ? static_cast<double>(regions_->hits()) : 0.0; },
                   true});
  stats_.AddGauge(
      {"lanercnn_region_cache_misses_total", "Region lookups loaded from the store.",
       [this] { return loaded_.load() ? static_cast<double>(regions_->misses()) : 0.0; }, true});
  stats_.AddGauge({"lanercnn_model_version", "Version of the model serving.", [this] {
                     const ModelPtr m = models_.Current();
                     return m ? static_cast<double>(m->info.version()) : 0.0;
                   }});
}

ServerCore::~ServerCore() { StopPools(); }

absl::Status ServerCore::Load() {
  mapdb::MapStore::Options options;
  options.read_only = config_.read_only;
  options.create_if_missing = !config_.read_only;
  options.max_connections = std::max(8, plan_.workers + 2 * config_.map_workers + 2);
  options.keep_versions = config_.keep_map_versions;
  auto store = mapdb::MapStore::Open(config_.store, options);
  if (!store.ok()) {
    return absl::Status(
        store.status().code(),
        absl::StrFormat("cannot open map store %s: %s", config_.store, store.status().message()));
  }
  store_ = *std::move(store);
  catalog_ = std::make_unique<MapCatalog>(*store_, config_.map_refresh_interval_seconds);
  regions_ =
      std::make_unique<RegionCache>(*store_, config_.region_cache_bytes, config_.region_tile_m);
  lanes_ = std::make_unique<LaneIndexCache>(
      *store_, std::max<int64_t>(config_.region_cache_bytes / 4, int64_t{16} << 20));
  maps_ = std::make_unique<MapOps>(*store_, *catalog_, *regions_, *lanes_, config_.limits);
  predictor_ = std::make_unique<Predictor>(config_, *catalog_, *regions_, models_);
  const int engine_threads = plan_.engine_threads;
  predict_pool_ =
      std::make_unique<WorkerPool>("predict", plan_.workers, config_.limits.max_queue_depth,
                                   [engine_threads] { omp_set_num_threads(engine_threads); });
  map_pool_ = std::make_unique<WorkerPool>("map", config_.map_workers, -1);
  map_read_pool_ = std::make_unique<WorkerPool>("map-read", config_.map_workers, -1);

  if (absl::Status s = models_.LoadInitial(); !s.ok()) return s;
  loaded_.store(true);
  v1::ServingState expected = v1::SERVING_STATE_STARTING;
  state_.compare_exchange_strong(expected, v1::SERVING_STATE_SERVING);
  const ModelPtr model = models_.Current();
  LogEvent(LogLevel::kInfo, "ready",
           LogFields()
               .Add("store", config_.store)
               .Add("weights", model->path)
               .Add("model_version", static_cast<int64_t>(model->info.version()))
               .Add("weights_sha256", model->info.weights_sha256())
               .Add("workers", plan_.workers)
               .Add("engine_threads", plan_.engine_threads));
  return absl::OkStatus();
}

RpcError ServerCore::CheckAccepting() const {
  switch (state_.load()) {
    case v1::SERVING_STATE_SERVING:
      return RpcError{};
    case v1::SERVING_STATE_DRAINING:
      return Unavailable(v1::ERROR_REASON_DRAINING,
                         "the server is draining for shutdown; use another replica", 0.1);
    default:
      return Unavailable(v1::ERROR_REASON_WARMING_UP,
                         "the server is starting (loading the map store and the model)", 1.0);
  }
}

bool ServerCore::WaitIdle(std::chrono::milliseconds timeout) const {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (busy_calls.load() > 0) {
    if (std::chrono::steady_clock::now() >= until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

void ServerCore::StopPools() {
  if (predict_pool_) predict_pool_->Shutdown();
  if (map_pool_) map_pool_->Shutdown();
  if (map_read_pool_) map_read_pool_->Shutdown();
}

}  // namespace lanercnn::server
