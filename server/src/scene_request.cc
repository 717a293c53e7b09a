#include "scene_request.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_set>

#include "absl/strings/str_format.h"
#include "lanercnn/input/resample.h"

namespace lanercnn::server {
namespace {

// ref - t without overflow (timestamps are any int64 the client chose).
int64_t Age(int64_t ref, int64_t t) {
  int64_t out = 0;
  if (__builtin_sub_overflow(ref, t, &out)) return ref > t ? INT64_MAX : INT64_MIN;
  return out;
}

// The track of one actor on the grid's past steps, by the one resampler (the
// present step is invalid when the actor is not observed recently enough; it
// is then no window track). Times are seconds relative to the reference.
input::WindowTrack ResampleActor(const v1::Actor& actor, int64_t ref_us, const GridSpec& grid,
                                 int64_t max_age_us, int64_t history_us) {
  input::WindowTrack track;
  track.id = actor.id();
  track.type = ToActorType(actor.type());
  if (actor.has_length()) track.length = actor.length();
  if (actor.has_width()) track.width = actor.width();
  track.steps.resize(grid.past_steps + grid.future_steps);

  std::vector<input::TimedState> states;
  for (const v1::ActorState& s : actor.states()) {
    const int64_t age = Age(ref_us, s.timestamp_us());
    if (age < 0 || age > history_us) continue;
    input::TimedState& t = states.emplace_back();
    t.t = -1e-6 * static_cast<double>(age);
    t.x = s.x();
    t.y = s.y();
    if (s.has_heading()) t.heading = s.heading();
    if (s.has_vx()) t.vx = s.vx();
    if (s.has_vy()) t.vy = s.vy();
  }
  input::ResampleOptions options;
  options.on_step_tolerance = 1e-6;
  options.max_interpolation_gap = std::numeric_limits<double>::infinity();
  // A step may be extrapolated when the last state is at most max_state_age_ms
  // before the reference; the present, the latest step, decides.
  options.max_extrapolation = 1e-6 * static_cast<double>(max_age_us) + options.on_step_tolerance;
  const int present = grid.past_steps - 1;
  for (const input::GridStep& s :
       input::ResampleToGrid(states, 0.0, grid.dt, -present, 0, options)) {
    track.steps[s.step + present] = s.state;
  }
  return track;
}

}  // namespace

input::ActorType ToActorType(v1::ActorType type) {
  switch (type) {
    case v1::ACTOR_TYPE_VEHICLE:
      return input::ActorType::kVehicle;
    case v1::ACTOR_TYPE_PEDESTRIAN:
      return input::ActorType::kPedestrian;
    case v1::ACTOR_TYPE_CYCLIST:
      return input::ActorType::kCyclist;
    case v1::ACTOR_TYPE_MOTORCYCLIST:
      return input::ActorType::kMotorcyclist;
    case v1::ACTOR_TYPE_BUS:
      return input::ActorType::kBus;
    case v1::ACTOR_TYPE_TRUCK:
      return input::ActorType::kTruck;
    default:
      return input::ActorType::kUnknown;
  }
}

SceneRequest BuildSceneRequest(const v1::PredictRequest& r, const ForecastPolicy& policy,
                               const GridSpec& grid) {
  SceneRequest out;
  int64_t ref = INT64_MIN;
  if (r.has_reference_time_us()) {
    ref = r.reference_time_us();
  } else {
    for (const v1::Actor& a : r.actors()) {
      for (const v1::ActorState& s : a.states()) ref = std::max(ref, s.timestamp_us());
    }
    if (ref == INT64_MIN) ref = 0;
  }
  out.reference_time_us = ref;
  input::Window& w = out.window;
  w.id = r.request_id();
  w.source = "request";
  w.map_id = r.map_id();
  w.past_steps = grid.past_steps;
  w.future_steps = grid.future_steps;
  w.dt = grid.dt;
  w.present_frame = 0;
  w.present_time = 0.0;

  const auto history_us = static_cast<int64_t>(std::llround(grid.history_seconds * 1e6));
  const int64_t max_age_us = int64_t{policy.max_state_age_ms} * 1000;
  std::unordered_set<std::string> requested(r.target_actor_ids().begin(),
                                            r.target_actor_ids().end());
  std::unordered_set<int> forecast_types(policy.forecast_actor_types.begin(),
                                         policy.forecast_actor_types.end());
  out.track_of_actor.assign(r.actors_size(), -1);

  for (int i = 0; i < r.actors_size(); ++i) {
    const v1::Actor& a = r.actors(i);
    int in_window = 0;
    int64_t latest = INT64_MIN;
    const v1::ActorState* first_in = nullptr;
    const v1::ActorState* last_in = nullptr;
    for (const v1::ActorState& s : a.states()) {
      const int64_t age = Age(ref, s.timestamp_us());
      latest = std::max(latest, s.timestamp_us());
      if (age >= 0 && age <= history_us) {
        ++in_window;
        if (first_in == nullptr) first_in = &s;
        last_in = &s;
      }
    }
    const int64_t age_us = Age(ref, latest);
    input::WindowTrack track = ResampleActor(a, ref, grid, max_age_us, history_us);
    const bool present = track.steps[grid.past_steps - 1].valid;
    if (present) {
      out.track_of_actor[i] = static_cast<int32_t>(w.tracks.size());
      out.actor_of_track.push_back(i);
      w.tracks.push_back(std::move(track));
    }

    auto skip = [&](v1::ForecastSkipReason reason, std::string message) {
      out.skipped.push_back({i, reason, std::move(message)});
    };
    if (!requested.empty() && requested.count(a.id()) == 0) {
      skip(v1::FORECAST_SKIP_REASON_NOT_REQUESTED, "not in target_actor_ids");
      continue;
    }
    const auto kinematic =
        std::find_if(policy.kinematic_forecasts.begin(), policy.kinematic_forecasts.end(),
                     [&](const KinematicForecast& f) { return f.type == a.type(); });
    const bool by_network = forecast_types.count(a.type()) > 0;
    const bool type_requested =
        r.forecast_actor_types().empty() ||
        std::find(r.forecast_actor_types().begin(), r.forecast_actor_types().end(), a.type()) !=
            r.forecast_actor_types().end();
    if (!type_requested) {
      skip(v1::FORECAST_SKIP_REASON_ACTOR_TYPE_NOT_FORECAST,
           absl::StrFormat("%s is not in this request's forecast_actor_types",
                           v1::ActorType_Name(a.type())));
      continue;
    }
    if (!by_network && kinematic == policy.kinematic_forecasts.end()) {
      skip(v1::FORECAST_SKIP_REASON_ACTOR_TYPE_NOT_FORECAST,
           absl::StrFormat("%s is not a forecast type", v1::ActorType_Name(a.type())));
      continue;
    }
    if (in_window < policy.min_history_states) {
      skip(v1::FORECAST_SKIP_REASON_TOO_FEW_STATES,
           absl::StrFormat("%d state%s in the %.1f s history window, need %d", in_window,
                           in_window == 1 ? "" : "s", grid.history_seconds,
                           policy.min_history_states));
      continue;
    }
    if (age_us > max_age_us || !present) {
      skip(v1::FORECAST_SKIP_REASON_STALE_TRACK,
           absl::StrFormat("latest state is %.0f ms before the reference time, at most %d ms",
                           1e-3 * static_cast<double>(age_us), policy.max_state_age_ms));
      continue;
    }
    if (policy.skip_stationary && first_in != nullptr) {
      const double d = std::hypot(last_in->x() - first_in->x(), last_in->y() - first_in->y());
      if (d < policy.stationary_max_displacement) {
        skip(v1::FORECAST_SKIP_REASON_STATIONARY,
             absl::StrFormat("moved %.2f m in the history window, less than %.2f m", d,
                             policy.stationary_max_displacement));
        continue;
      }
    }
    if (by_network) {
      out.targets.push_back(out.track_of_actor[i]);
    } else {
      out.kinematic_targets.push_back({out.track_of_actor[i], kinematic->method});
    }
  }
  w.target_indices.assign(out.targets.begin(), out.targets.end());
  return out;
}

}  // namespace lanercnn::server
