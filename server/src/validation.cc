#include "validation.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "absl/strings/str_format.h"
#include "lanercnn/base/text.h"
#include "lanercnn/mapdb/map_store.h"

namespace lanercnn::server {
namespace {

std::string Describe(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+inf" : "-inf";
  return absl::StrFormat("%g", v);
}

}  // namespace

bool IsValidRequestId(std::string_view id) {
  if (id.size() > 128) return false;
  for (char c : id) {
    if (c < 0x20 || c > 0x7e) return false;
  }
  return true;
}

bool IsValidActorId(std::string_view id) { return !id.empty() && id.size() <= 64 && base::IsValidUtf8(id); }

std::string ActorLabel(const v1::Actor& actor, int index) {
  if (IsValidActorId(actor.id())) return absl::StrFormat("actor '%s'", actor.id());
  return absl::StrFormat("actor #%d", index);
}

RpcError ValidateBatchLimits(const v1::PredictBatchRequest& batch, const ServerLimits& limits) {
  if (batch.requests_size() > limits.max_batch_items) {
    return LimitExceeded("max_batch_items", limits.max_batch_items, batch.requests_size(),
                         "requests",
                         absl::StrFormat("%d requests, at most %d allowed", batch.requests_size(),
                                         limits.max_batch_items));
  }
  int64_t actors = 0;
  for (const v1::PredictRequest& r : batch.requests()) actors += r.actors_size();
  if (actors > limits.max_batch_actors) {
    return LimitExceeded("max_batch_actors", limits.max_batch_actors, actors, "requests",
                         absl::StrFormat("%d actors over all requests, at most %d allowed",
                                         actors, limits.max_batch_actors));
  }
  return RpcError{};
}

RpcError ValidatePredictRequest(const v1::PredictRequest& r, const ServerLimits& limits,
                                int max_modes) {
  // Limits first: they bound the work the other checks do.
  if (r.actors_size() > limits.max_actors_per_request) {
    return LimitExceeded("max_actors_per_request", limits.max_actors_per_request, r.actors_size(),
                         "actors",
                         absl::StrFormat("%d actors, at most %d allowed", r.actors_size(),
                                         limits.max_actors_per_request));
  }
  for (int i = 0; i < r.actors_size(); ++i) {
    const v1::Actor& a = r.actors(i);
    if (a.states_size() > limits.max_states_per_actor) {
      return LimitExceeded("max_states_per_actor", limits.max_states_per_actor, a.states_size(),
                           absl::StrFormat("actors[%d].states", i),
                           absl::StrFormat("%s: %d states, at most %d allowed", ActorLabel(a, i),
                                           a.states_size(), limits.max_states_per_actor));
    }
  }

  RpcError e;
  auto add = [&e](std::string field, std::string description) {
    e.AddViolation(std::move(field), std::move(description));
  };
  if (absl::Status s = mapdb::ValidateMapId(r.map_id()); !s.ok()) {
    add("map_id", std::string(s.message()));
  }
  if (r.has_map_version() && r.map_version() < 1) {
    add("map_version", absl::StrFormat("must be >= 1 when set, got %d", r.map_version()));
  }
  if (r.num_modes() < 0 || r.num_modes() > max_modes) {
    add("num_modes",
        absl::StrFormat("must be 0 (server default) or 1 to %d, got %d", max_modes, r.num_modes()));
  }
  if (!IsValidRequestId(r.request_id())) {
    add("request_id", "must be at most 128 printable ASCII characters");
  }
  if (r.has_timeout_ms() && r.timeout_ms() < 1) add("timeout_ms", "must be >= 1 when set");
  if (r.model_version() < 0) {
    add("model_version", absl::StrFormat("must be >= 0 (0: the default model), got %d",
                                         r.model_version()));
  }
  if (!r.model_label().empty()) {
    if (!IsValidModelLabel(r.model_label())) {
      add("model_label", "must be at most 64 characters of [a-z0-9_-]");
    } else if (r.model_version() != 0) {
      add("model_label", "set model_version or model_label, not both");
    }
  }

  // Reference time: the request's, else the latest state.
  bool any_state = false;
  int64_t latest = INT64_MIN;
  for (const v1::Actor& a : r.actors()) {
    for (const v1::ActorState& s : a.states()) {
      any_state = true;
      latest = std::max(latest, s.timestamp_us());
    }
  }
  const bool has_ref = r.has_reference_time_us();
  const int64_t ref = has_ref ? r.reference_time_us() : latest;

  std::unordered_map<std::string, int> first_of_id;
  for (int i = 0; i < r.actors_size(); ++i) {
    const v1::Actor& a = r.actors(i);
    const std::string who = ActorLabel(a, i);
    const std::string path = absl::StrFormat("actors[%d]", i);
    if (!IsValidActorId(a.id())) {
      add(path + ".id", absl::StrFormat("%s: id must be 1 to 64 bytes of UTF-8", who));
    } else {
      const auto [it, inserted] = first_of_id.emplace(a.id(), i);
      if (!inserted) {
        add(path + ".id",
            absl::StrFormat("%s: duplicate actor id (also actors[%d])", who, it->second));
      }
    }
    if (a.type() == v1::ACTOR_TYPE_UNSPECIFIED || !v1::ActorType_IsValid(a.type())) {
      add(path + ".type",
          absl::StrFormat("%s: type must be set (ACTOR_TYPE_UNKNOWN when not known), got %d", who,
                          static_cast<int>(a.type())));
    }
    if (a.has_length() && !(std::isfinite(a.length()) && a.length() > 0)) {
      add(path + ".length",
          absl::StrFormat("%s: length must be finite and > 0, got %s", who, Describe(a.length())));
    }
    if (a.has_width() && !(std::isfinite(a.width()) && a.width() > 0)) {
      add(path + ".width",
          absl::StrFormat("%s: width must be finite and > 0, got %s", who, Describe(a.width())));
    }
    if (a.states_size() == 0) {
      add(path + ".states", absl::StrFormat("%s: has no states (at least 1 is required)", who));
    }
    for (int k = 0; k < a.states_size(); ++k) {
      const v1::ActorState& s = a.states(k);
      const std::string sp = absl::StrFormat("%s.states[%d]", path, k);
      if (!std::isfinite(s.x()))
        add(sp + ".x", absl::StrFormat("%s: x is %s", who, Describe(s.x())));
      if (!std::isfinite(s.y()))
        add(sp + ".y", absl::StrFormat("%s: y is %s", who, Describe(s.y())));
      if (s.has_heading() && !std::isfinite(s.heading())) {
        add(sp + ".heading", absl::StrFormat("%s: heading is %s", who, Describe(s.heading())));
      }
      if (s.has_vx() != s.has_vy()) {
        add(sp + (s.has_vx() ? ".vy" : ".vx"),
            absl::StrFormat("%s: vx and vy must be set together", who));
      }
      if (s.has_vx() && !std::isfinite(s.vx())) {
        add(sp + ".vx", absl::StrFormat("%s: vx is %s", who, Describe(s.vx())));
      }
      if (s.has_vy() && !std::isfinite(s.vy())) {
        add(sp + ".vy", absl::StrFormat("%s: vy is %s", who, Describe(s.vy())));
      }
      if (s.has_vx() && s.has_vy() && std::isfinite(s.vx()) && std::isfinite(s.vy())) {
        const double speed = std::hypot(s.vx(), s.vy());
        if (!(speed <= kMaxRoadUserSpeedMps)) {
          add(sp + ".vx", absl::StrFormat("%s: speed %s m/s (vx %s, vy %s) is over the %g m/s "
                                          "no road user reaches: wrong units?",
                                          who, Describe(speed), Describe(s.vx()), Describe(s.vy()),
                                          kMaxRoadUserSpeedMps));
        }
      }
      if (k > 0) {
        const int64_t prev = a.states(k - 1).timestamp_us();
        if (s.timestamp_us() == prev) {
          add(sp + ".timestamp_us", absl::StrFormat("%s: timestamp %d repeats the previous state's",
                                                    who, s.timestamp_us()));
        } else if (s.timestamp_us() < prev) {
          add(sp + ".timestamp_us",
              absl::StrFormat("%s: timestamp %d is before the previous state's %d (states must be "
                              "sorted by increasing time)",
                              who, s.timestamp_us(), prev));
        }
      }
      if (has_ref && any_state && s.timestamp_us() > ref) {
        add(sp + ".timestamp_us", absl::StrFormat("%s: timestamp %d is after reference_time_us %d",
                                                  who, s.timestamp_us(), ref));
      }
    }
  }
  std::unordered_map<std::string, int> target_seen;
  for (int i = 0; i < r.target_actor_ids_size(); ++i) {
    const std::string& id = r.target_actor_ids(i);
    const std::string path = absl::StrFormat("target_actor_ids[%d]", i);
    if (!IsValidActorId(id)) {
      // Not echoed: it may be anything up to the message size.
      add(path, absl::StrFormat("target id of %d bytes: must be 1 to 64 bytes of UTF-8, as "
                                "actor ids are", id.size()));
    } else if (first_of_id.find(id) == first_of_id.end()) {
      add(path, absl::StrFormat("actor '%s': names no actor of the request", id));
    } else if (const auto [it, inserted] = target_seen.emplace(id, i); !inserted) {
      add(path,
          absl::StrFormat("actor '%s': listed twice (also target_actor_ids[%d])", id, it->second));
    }
  }
  if (e.violations.empty()) return RpcError{};
  RpcError out = InvalidArgument(std::move(e.violations));
  out.omitted_violations = e.omitted_violations;
  if (out.omitted_violations > 0) {
    out.message += absl::StrFormat(" (%d more not listed)", out.omitted_violations);
  }
  // The first actor named, for ErrorInfo.metadata.
  const std::string& first = out.violations.front().description;
  if (first.rfind("actor '", 0) == 0) {
    const size_t end = first.find("':");
    if (end != std::string::npos) out.metadata["actor_id"] = first.substr(7, end - 7);
  }
  return out;
}

RpcError CheckMapDistance(const v1::PredictRequest& r, const mapdb::Box2& b, double max_distance) {
  RpcError e;
  for (int i = 0; i < r.actors_size(); ++i) {
    const v1::Actor& a = r.actors(i);
    for (int k = 0; k < a.states_size(); ++k) {
      const v1::ActorState& s = a.states(k);
      const double dx = std::max({b.min_x - s.x(), 0.0, s.x() - b.max_x});
      const double dy = std::max({b.min_y - s.y(), 0.0, s.y() - b.max_y});
      const double d = std::hypot(dx, dy);
      if (d > max_distance) {
        e.AddViolation(
            absl::StrFormat("actors[%d].states[%d].x", i, k),
            absl::StrFormat("%s: position (%.6g, %.6g) is %.6g m outside the map's bounds "
                            "[%.6g, %.6g] - [%.6g, %.6g] (limit %.6g m): wrong map or frame?",
                            ActorLabel(a, i), s.x(), s.y(), d, b.min_x, b.min_y, b.max_x, b.max_y,
                            max_distance));
        break;  // One violation per actor is enough.
      }
    }
  }
  if (e.violations.empty()) return RpcError{};
  RpcError out = InvalidArgument(std::move(e.violations));
  out.omitted_violations = e.omitted_violations;
  return out;
}

RpcError ValidateRequestedActorTypes(const v1::PredictRequest& request,
                                     const ForecastPolicy& policy) {
  RpcError e;
  std::vector<int> seen;
  for (int i = 0; i < request.forecast_actor_types_size(); ++i) {
    const v1::ActorType t = request.forecast_actor_types(i);
    const std::string field = absl::StrFormat("forecast_actor_types[%d]", i);
    const std::string name =
        v1::ActorType_IsValid(t) ? v1::ActorType_Name(t) : absl::StrFormat("actor type %d", t);
    const bool by_network = std::find(policy.forecast_actor_types.begin(),
                                      policy.forecast_actor_types.end(),
                                      t) != policy.forecast_actor_types.end();
    const bool kinematic =
        std::any_of(policy.kinematic_forecasts.begin(), policy.kinematic_forecasts.end(),
                    [t](const KinematicForecast& f) { return f.type == t; });
    if (std::find(seen.begin(), seen.end(), static_cast<int>(t)) != seen.end()) {
      e.AddViolation(field, absl::StrFormat("%s is listed twice", name));
    } else if (!by_network && !kinematic) {
      e.AddViolation(field, absl::StrFormat("%s is not a type this server forecasts "
                                            "(ServerStatus.forecast_policy); a request can only "
                                            "narrow the policy",
                                            name));
    }
    seen.push_back(static_cast<int>(t));
  }
  if (e.violations.empty() && e.omitted_violations == 0) return RpcError{};
  RpcError out = InvalidArgument(std::move(e.violations));
  out.omitted_violations = e.omitted_violations;
  return out;
}

}  // namespace lanercnn::server
