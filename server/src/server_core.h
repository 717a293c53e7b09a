// ServerCore: the state every service shares — configuration, lifecycle
// state, the map store and its caches, the model registry, the worker pools,
// the write authorizer and the stats.
//
// Lifecycle: STARTING (constructed; the RPC listener may already be up) ->
// Load() opens the store, builds the caches and pools, loads and warms the
// model -> SERVING -> DRAINING (BeginDrain; new work is refused with
// UNAVAILABLE, running work finishes). Components that need the store exist
// only after Load() succeeded; services call CheckAccepting() first, which
// guarantees that.
#ifndef LANERCNN_SERVER_SRC_SERVER_CORE_H_
#define LANERCNN_SERVER_SRC_SERVER_CORE_H_

#include <atomic>
#include <chrono>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "google/protobuf/timestamp.pb.h"
#include "lanercnn/mapdb/map_store.h"
#include "auth.h"
#include "config.h"
#include "errors.h"
#include "lane_index.h"
#include "map_catalog.h"
#include "map_ops.h"
#include "model_registry.h"
#include "predictor.h"
#include "region_cache.h"
#include "stats.h"
#include "worker_pool.h"
#include "lanercnn/v1/admin.pb.h"

namespace lanercnn::server {

// "0.1.0" plus the build's git description when known.
std::string ServerVersion();

class ServerCore {
 public:
  explicit ServerCore(ServerConfig config);
  ~ServerCore();

  // Opens the store, builds caches and pools, loads and warms the model, then
  // switches to SERVING. Errors name what failed (missing weights, store).
  absl::Status Load();

  const ServerConfig& config() const { return config_; }
  v1::ServingState state() const { return state_.load(); }
  void BeginDrain() { state_.store(v1::SERVING_STATE_DRAINING); }
  // Set when the drain budget ran out and the server cancels what still
  // runs: such calls are the server's cancellations, not the client's.
  void BeginForcedShutdown() { forced_shutdown_.store(true); }
  bool forced_shutdown() const { return forced_shutdown_.load(); }
  // Cancelled() worded for who cancelled.
  RpcError CancelledError() const {
    return forced_shutdown() ? CancelledByShutdown() : Cancelled();
  }

  // OK while SERVING; UNAVAILABLE (WARMING_UP / DRAINING + RetryInfo) otherwise.
  RpcError CheckAccepting() const;

  // Valid after Load() succeeded.
  mapdb::MapStore& store() { return *store_; }
  MapCatalog& catalog() { return *catalog_; }
  RegionCache& regions() { return *regions_; }
  MapOps& maps() { return *maps_; }
  Predictor& predictor() { return *predictor_; }
  WorkerPool& predict_pool() { return *predict_pool_; }
  // Store writes (ingest commits, deletes) and model reloads.
  WorkerPool& map_pool() { return *map_pool_; }
  // Store reads (ListMaps, GetMap, QueryLanes): a pool of their own, so a
  // long ingest never makes a listing wait.
  WorkerPool& map_read_pool() { return *map_read_pool_; }
  bool loaded() const { return loaded_.load(); }

  ModelRegistry& models() { return models_; }
  Stats& stats() { return stats_; }
  const WriteAuthorizer& auth() const { return auth_; }
  const ThreadPlan& threads() const { return plan_; }

  std::atomic<int> in_flight{0};     // Predict requests and stream ticks queued or running.
  std::atomic<int> open_streams{0};  // PredictStream calls.
  std::atomic<int> busy_calls{0};    // Every call not yet finished (for draining).

  google::protobuf::Timestamp start_time() const { return start_time_; }
  std::chrono::steady_clock::time_point start_steady() const { return start_steady_; }

  // Waits until no call is running or `timeout` passed; true when idle.
  bool WaitIdle(std::chrono::milliseconds timeout) const;

  // Stops the pools (running jobs finish first).
  void StopPools();

 private:
  ServerConfig config_;
  std::atomic<v1::ServingState> state_{v1::SERVING_STATE_STARTING};
  std::atomic<bool> loaded_{false};
  std::atomic<bool> forced_shutdown_{false};
  ThreadPlan plan_;
  ModelRegistry models_;
  Stats stats_;
  WriteAuthorizer auth_;
  google::protobuf::Timestamp start_time_;
  std::chrono::steady_clock::time_point start_steady_;

  std::unique_ptr<mapdb::MapStore> store_;
  std::unique_ptr<MapCatalog> catalog_;
  std::unique_ptr<RegionCache> regions_;
  std::unique_ptr<LaneIndexCache> lanes_;
  std::unique_ptr<MapOps> maps_;
  std::unique_ptr<Predictor> predictor_;
  std::unique_ptr<WorkerPool> predict_pool_;
  std::unique_ptr<WorkerPool> map_pool_;
  std::unique_ptr<WorkerPool> map_read_pool_;
};

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_SERVER_CORE_H_
