// Predictor: one PredictRequest through the whole pipeline, independent of
// gRPC (the Forecaster service runs it on a worker thread; tests call it
// directly).
//
//   validate (ValidatePredictRequest; done before queueing)
//   -> model (one ModelPtr for the whole request: its pin, else the
//      map_models rule of its map_id, else the default)
//   -> map (MapCatalog: NOT_FOUND, pinned version, far-off-map check)
//   -> scene (BuildSceneRequest: resampled window, targets, skip reasons)
//   -> region (RegionCache, tile-snapped SceneRegion of every track)
//   -> off-map check per target (no lane within max_lane_distance)
//   -> engine (Engine::Predict on the region)
//   -> response (K modes of 30 waypoints per forecast actor; skipped actors
//      with their reason; model, map version, reference time, timings).
// The deadline (the earlier of the gRPC deadline and timeout_ms) and
// cancellation are checked before each expensive stage: work past them is
// abandoned, not computed.
#ifndef LANERCNN_SERVER_SRC_PREDICTOR_H_
#define LANERCNN_SERVER_SRC_PREDICTOR_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>

#include "config.h"
#include "errors.h"
#include "map_catalog.h"
#include "model_registry.h"
#include "region_cache.h"
#include "lanercnn/v1/forecaster.pb.h"

namespace lanercnn::server {

using SteadyTime = std::chrono::steady_clock::time_point;

struct PredictContext {
  SteadyTime received;  // When the server got the request.
  SteadyTime enqueued;  // When it was queued for a worker.
  SteadyTime deadline = SteadyTime::max();
  std::function<bool()> cancelled;  // May be empty.
  // Who cancelled: the client, or the server's forced shutdown. May be empty.
  std::function<RpcError()> cancelled_error;
  int64_t validation_us = 0;
  std::string request_id;  // Effective id (the request's or generated).
};

// What the pipeline did, for logs and stats (also on failure).
struct PredictTrace {
  std::string stage = "queue";  // The last stage started.
  bool region_cache_hit = false;
  int forecasts = 0;
  int skipped = 0;
  int context_actors = 0;
  int roi_nodes = 0;
};

class Predictor {
 public:
  Predictor(const ServerConfig& config, MapCatalog& catalog, RegionCache& regions,
            ModelRegistry& models);

  // Validation (limits and field rules) against the K of the model that
  // will answer (its pin, else its map's rule, else the default; the
  // current model's K when that one is not served, and Run reports why).
  RpcError Validate(const v1::PredictRequest& request) const;

  // The pipeline after validation. Fills `response` on success.
  RpcError Run(const v1::PredictRequest& request, const PredictContext& context,
               v1::PredictResponse& response, PredictTrace& trace) const;

  // Deadline of a request received at `received`: timeout_ms when set, and
  // the gRPC deadline `rpc_deadline` (max() for none), whichever is earlier.
  static SteadyTime Deadline(const v1::PredictRequest& request, SteadyTime received,
                             SteadyTime rpc_deadline);

 private:
  // The label `request`'s model is chosen by: its own, else (when it pins
  // no version either) its map's rule's, else none.
  std::string ModelLabelOf(const v1::PredictRequest& request) const;

  const ServerConfig& config_;
  MapCatalog& catalog_;
  RegionCache& regions_;
  ModelRegistry& models_;
};

// A fresh request id ("req-<16 hex digits>").
std::string GenerateRequestId();

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_PREDICTOR_H_
