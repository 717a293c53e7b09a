// Engine: the LaneRCNN forecaster as one call — region, LaneRoIs, features,
// network, decoding — with the time each stage took.
//
// An Engine holds one immutable set of weights; Predict is const and safe to
// call from several threads at once (each call owns its buffers). All of a
// scene's LaneRoIs are stacked into one block-diagonal graph, so the network
// runs as a few large GEMMs whatever the number of actors; Eigen spreads them
// over the cores (OpenMP).
//
// Every track of the window is context (has a LaneRoI and takes part in the
// interactor); forecasts are returned for the requested targets, in their
// order. A target without a LaneRoI (off the map, bad history) still gets a
// constant-velocity forecast, with the reason in its status.
#ifndef LANERCNN_MODEL_ENGINE_H_
#define LANERCNN_MODEL_ENGINE_H_

#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/input/window.h"
#include "lanercnn/mapdb/region_graph.h"
#include "lanercnn/mapdb/region_source.h"
#include "lanercnn/model/decode.h"
#include "lanercnn/model/network.h"

namespace lanercnn::model {

struct StageTimings {
  double region_ms = 0.0;    // Loading the region from its source (0 when given).
  double laneroi_ms = 0.0;   // LaneRoI construction.
  double features_ms = 0.0;  // Node features, stacking, pooling neighbourhoods.
  double network_ms = 0.0;   // Forward pass up to the heads.
  double decode_ms = 0.0;    // Goals, proposals, refinement, Frenet decoding.
  double total_ms() const { return region_ms + laneroi_ms + features_ms + network_ms + decode_ms; }
};

struct ScenePrediction {
  std::vector<ActorForecast> actors;  // One per requested target, in order.
  StageTimings timings;
  int32_t context_actors = 0;         // Actors with a LaneRoI.
  int32_t roi_nodes = 0;              // Stacked nodes.
  int32_t global_nodes = 0;
  std::string map_id;
  int64_t map_version = 0;
};

struct PredictOptions {
  int num_modes = 0;  // 0: the config's num_modes.
};

class Engine {
 public:
  explicit Engine(NetworkWeights weights);
  // Loads and checks a weights file.
  static absl::StatusOr<Engine> Load(const std::string& path);

  const ModelConfig& config() const { return weights_.config; }
  const NetworkWeights& weights() const { return weights_; }

  // On a region that covers SceneRegion(window, all tracks, config()).
  absl::StatusOr<ScenePrediction> Predict(const input::Window& window,
                                          const mapdb::RegionGraph& region,
                                          std::span<const int32_t> targets,
                                          const PredictOptions& options = {}) const;
  // Loads the region of window.map_id from `regions` first.
  absl::StatusOr<ScenePrediction> Predict(const input::Window& window, mapdb::RegionSource& regions,
                                          std::span<const int32_t> targets,
                                          const PredictOptions& options = {}) const;

 private:
  NetworkWeights weights_;
};

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_ENGINE_H_
