#include "lanercnn/server/scene_request.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <unordered_set>

#include "absl/strings/str_format.h"

namespace lanercnn::server {
namespace {

// ref - t without overflow (timestamps are any int64 the client chose).
int64_t Age(int64_t ref, int64_t t) {
  int64_t out = 0;
  if (__builtin_sub_overflow(ref, t, &out)) return ref > t ? INT64_MAX : INT64_MIN;
  return out;
}

double LerpAngle(double a, double b, double f) {
  double d = std::remainder(b - a, 2 * std::numbers::pi);
  return a + f * d;
}

// The track of one actor on the grid (the present step is invalid when the
// actor is not observed recently enough; it is then no window track).
scenes::WindowTrack ResampleActor(const v1::Actor& actor, int64_t ref_us, const GridSpec& grid,
                                  int64_t max_age_us, int64_t history_us) {
  scenes::WindowTrack track;
  track.id = actor.id();
  track.type = ToScenesType(actor.type());
  if (actor.has_length()) track.length = actor.length();
  if (actor.has_width()) track.width = actor.width();
  track.steps.resize(grid.past_steps + grid.future_steps);

  // The states inside the history window (times relative to the reference, s).
  struct S {
    double t;
    const v1::ActorState* s;
  };
  std::vector<S> states;
  for (const v1::ActorState& s : actor.states()) {
    const int64_t age = Age(ref_us, s.timestamp_us());
    if (age < 0 || age > history_us) continue;
    states.push_back({-1e-6 * static_cast<double>(age), &s});
  }
  if (states.empty()) return track;
  const double max_age_s = 1e-6 * static_cast<double>(max_age_us);
  const S& last = states.back();
  for (int i = 0; i < grid.past_steps; ++i) {
    const double g = -(grid.past_steps - 1 - i) * grid.dt;
    scenes::GridState& out = track.steps[i];
    const double tol = 1e-6;
    if (g < states.front().t - tol) continue;  // Before the first state: masked.
    if (g > last.t + tol) {
      // After the last state: extrapolate, only within the allowed age.
      if (-last.t > max_age_s + tol) continue;
      double vx = 0, vy = 0;
      if (last.s->has_vx() && last.s->has_vy()) {
        vx = last.s->vx();
        vy = last.s->vy();
      } else if (states.size() >= 2) {
        const S& prev = states[states.size() - 2];
        const double dt = last.t - prev.t;
        vx = (last.s->x() - prev.s->x()) / dt;
        vy = (last.s->y() - prev.s->y()) / dt;
      }
      const double h = g - last.t;
      out.valid = true;
      out.x = last.s->x() + vx * h;
      out.y = last.s->y() + vy * h;
      if (last.s->has_heading()) out.heading = last.s->heading();
      if (last.s->has_vx() && last.s->has_vy()) {
        out.vx = last.s->vx();
        out.vy = last.s->vy();
      }
      continue;
    }
    // Between two states (or on one).
    size_t k = 0;
    while (k + 1 < states.size() && states[k + 1].t < g - tol) ++k;
    const S& a = states[k];
    const S& b = k + 1 < states.size() ? states[k + 1] : states[k];
    double f = 0.0;
    if (b.t - a.t > 1e-9) f = std::clamp((g - a.t) / (b.t - a.t), 0.0, 1.0);
    if (std::abs(g - a.t) <= tol) f = 0.0;
    if (std::abs(g - b.t) <= tol) f = 1.0;
    out.valid = true;
    out.x = a.s->x() + f * (b.s->x() - a.s->x());
    out.y = a.s->y() + f * (b.s->y() - a.s->y());
    if (a.s->has_heading() && b.s->has_heading()) {
      out.heading = LerpAngle(a.s->heading(), b.s->heading(), f);
    } else if (f <= 0.5 && a.s->has_heading()) {
      out.heading = a.s->heading();
    } else if (f > 0.5 && b.s->has_heading()) {
      out.heading = b.s->heading();
    }
    if (a.s->has_vx() && b.s->has_vx() && a.s->has_vy() && b.s->has_vy()) {
      out.vx = a.s->vx() + f * (b.s->vx() - a.s->vx());
      out.vy = a.s->vy() + f * (b.s->vy() - a.s->vy());
    }
  }
  return track;
}

}  // namespace

scenes::ActorType ToScenesType(v1::ActorType type) {
  switch (type) {
    case v1::ACTOR_TYPE_VEHICLE:
      return scenes::ActorType::kVehicle;
    case v1::ACTOR_TYPE_PEDESTRIAN:
      return scenes::ActorType::kPedestrian;
    case v1::ACTOR_TYPE_CYCLIST:
      return scenes::ActorType::kCyclist;
    case v1::ACTOR_TYPE_MOTORCYCLIST:
      return scenes::ActorType::kMotorcyclist;
    case v1::ACTOR_TYPE_BUS:
      return scenes::ActorType::kBus;
    case v1::ACTOR_TYPE_TRUCK:
      return scenes::ActorType::kTruck;
    default:
      return scenes::ActorType::kUnknown;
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
  scenes::Window& w = out.window;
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
    scenes::WindowTrack track = ResampleActor(a, ref, grid, max_age_us, history_us);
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
