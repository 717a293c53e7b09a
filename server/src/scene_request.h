// SceneRequest: a validated PredictRequest as the engine sees it — an
// input::Window on the model's 10 Hz history grid ending at the reference
// time — plus which actors are forecast and why the others are not.
//
// Resampling (forecaster.proto, Actor.states) is the one resampler's
// (input/resample.h), on the past steps only: states older than the history
// window (history_seconds before the reference time) are ignored; grid step
// times are reference - (past_steps - 1 - i) * dt. A state within 1 us of a
// step time is that step; a step between two states is linearly interpolated
// however far apart they are (position, velocity when both states have it,
// heading along the shorter arc when both have it); a step before the first
// state is masked (no extrapolation backwards); a step after the last state —
// only when the last state is within max_state_age_ms of the reference — is
// extrapolated at the last velocity (recorded, else from the last two
// states, else held).
//
// Only actors valid at the present step are window tracks (context for every
// forecast). Forecast targets are the tracks that pass the ForecastPolicy
// checks that need no map, in this order: requested (target_actor_ids), a
// type the request asks for (forecast_actor_types; empty: any), a forecast
// type (the network's, else a kinematic one), min_history_states
// inside the history window, latest state at most max_state_age_ms old, and
// not stationary (when skip_stationary). Network targets go to `targets`,
// kinematic ones to `kinematic_targets` with their forecaster.
#ifndef LANERCNN_SERVER_SRC_SCENE_REQUEST_H_
#define LANERCNN_SERVER_SRC_SCENE_REQUEST_H_

#include <cstdint>
#include <string>
#include <vector>

#include "lanercnn/input/window.h"
#include "config.h"
#include "lanercnn/v1/forecaster.pb.h"

namespace lanercnn::server {

struct GridSpec {
  int past_steps = 20;  // Including the present.
  int future_steps = 30;
  double dt = 0.1;
  double history_seconds = 2.0;
};

struct SkipDecision {
  int actor = 0;  // Index into PredictRequest.actors.
  v1::ForecastSkipReason reason = v1::FORECAST_SKIP_REASON_UNSPECIFIED;
  std::string message;
};

struct KinematicTarget {
  int32_t track = 0;
  v1::ForecastMethod method = v1::FORECAST_METHOD_CONSTANT_VELOCITY;
};

struct SceneRequest {
  input::Window window;
  std::vector<int32_t> track_of_actor;  // Request actor -> window track, or -1.
  std::vector<int> actor_of_track;      // Window track -> request actor.
  std::vector<int32_t> targets;         // Window tracks the network forecasts, in request order.
  std::vector<KinematicTarget> kinematic_targets;  // In request order.
  std::vector<SkipDecision> skipped;    // Actors already decided not to forecast.
  int64_t reference_time_us = 0;
};

// `request` must have passed ValidatePredictRequest.
SceneRequest BuildSceneRequest(const v1::PredictRequest& request, const ForecastPolicy& policy,
                               const GridSpec& grid);

// The proto actor type as the model-input type (ACTOR_TYPE_UNKNOWN -> kUnknown).
input::ActorType ToActorType(v1::ActorType type);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_SCENE_REQUEST_H_
