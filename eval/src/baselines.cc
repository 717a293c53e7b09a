// The baselines: constant velocity, CTRV, lane following at constant speed,
// the multi-modal kinematic forecaster, and the name -> baseline factory.
#include "baselines.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "lane_paths.h"
#include "lanercnn/mapdb/segmentation.h"
#include "lanercnn/model/geometry.h"

namespace lanercnn::eval {
namespace {

using mapdb::Point2;

absl::Status ValidateInputs(const input::Window& window, const PredictionContext& context) {
  if (window.past_steps < 1) {
    return absl::InvalidArgumentError(
        absl::StrFormat("window %s: past_steps is %d, need >= 1", window.id, window.past_steps));
  }
  if (window.future_steps < 1) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "window %s: future_steps is %d, need >= 1", window.id, window.future_steps));
  }
  if (!(window.dt > 0.0) || !std::isfinite(window.dt)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("window %s: dt is %g, need a positive finite step", window.id, window.dt));
  }
  if (context.num_modes < 1) {
    return absl::InvalidArgumentError(
        absl::StrFormat("num_modes is %d, need >= 1", context.num_modes));
  }
  for (int ti : window.target_indices) {
    if (ti < 0 || static_cast<size_t>(ti) >= window.tracks.size()) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "window %s: target index %d out of range (%d tracks)", window.id, ti,
          window.tracks.size()));
    }
  }
  return absl::OkStatus();
}

MultiModalPrediction OneMode(Trajectory mode) {
  MultiModalPrediction p;
  p.modes.push_back(std::move(mode));
  p.probabilities.push_back(1.0);
  return p;
}

Trajectory StationaryTrajectory(const MotionState& m, int steps) {
  return Trajectory(static_cast<size_t>(steps), m.position);
}

// Runs `one` on every target and collects the predictions.
template <typename Fn>
absl::StatusOr<std::vector<MultiModalPrediction>> ForEachTarget(const input::Window& window,
                                                                const PredictionContext& context,
                                                                Fn one) {
  if (absl::Status s = ValidateInputs(window, context); !s.ok()) return s;
  std::vector<MultiModalPrediction> out;
  out.reserve(window.target_indices.size());
  for (int ti : window.target_indices) {
    absl::StatusOr<MultiModalPrediction> p = one(window.tracks[ti]);
    if (!p.ok()) return p.status();
    out.push_back(std::move(*p));
  }
  return out;
}

}  // namespace

// ---- Constant velocity --------------------------------------------------------

absl::StatusOr<std::vector<MultiModalPrediction>> ConstantVelocityPredictor::Predict(
    const input::Window& window, const PredictionContext& context) {
  return ForEachTarget(window, context,
                       [&](const input::WindowTrack& track) -> absl::StatusOr<MultiModalPrediction> {
                         absl::StatusOr<MotionState> m =
                             EstimateMotion(track, window.past_steps, window.dt, options_);
                         if (!m.ok()) return m.status();
                         return OneMode(model::ConstantVelocityRollout(*m, window.future_steps, window.dt));
                       });
}

// ---- CTRV ---------------------------------------------------------------------

absl::StatusOr<std::vector<MultiModalPrediction>> CtrvPredictor::Predict(
    const input::Window& window, const PredictionContext& context) {
  return ForEachTarget(window, context,
                       [&](const input::WindowTrack& track) -> absl::StatusOr<MultiModalPrediction> {
                         absl::StatusOr<MotionState> m =
                             EstimateMotion(track, window.past_steps, window.dt, options_);
                         if (!m.ok()) return m.status();
                         return OneMode(model::CtrvRollout(*m, window.future_steps, window.dt));
                       });
}

// ---- Multi-modal kinematic ----------------------------------------------------

absl::StatusOr<std::vector<MultiModalPrediction>> KinematicMultiModalPredictor::Predict(
    const input::Window& window, const PredictionContext& context) {
  return ForEachTarget(
      window, context, [&](const input::WindowTrack& track) -> absl::StatusOr<MultiModalPrediction> {
        absl::StatusOr<MotionState> m =
            EstimateMotion(track, window.past_steps, window.dt, options_);
        if (!m.ok()) return m.status();
        std::vector<model::KinematicForecastMode> modes = model::MultiModalKinematicRollout(
            *m, modes_.For(track.type), context.num_modes, window.future_steps, window.dt);
        // An empty set (a caller's table) still owes the target a forecast.
        if (modes.empty()) {
          return OneMode(model::ConstantVelocityRollout(*m, window.future_steps, window.dt));
        }
        MultiModalPrediction p;
        for (model::KinematicForecastMode& mode : modes) {
          p.modes.push_back(std::move(mode.positions));
          p.probabilities.push_back(mode.probability);
        }
        return p;
      });
}

// ---- Lane following -----------------------------------------------------------

namespace {

struct ScoredMode {
  double score = 0.0;
  Trajectory trajectory;
};

// Rolls the actor along `path` at constant speed: arc length grows by
// speed * t from the actor's projection, and the actor's lateral offset at
// the present shrinks linearly to 0 at `decay_s`.
Trajectory RollAlong(const internal::PathLine& line, double s0, double lateral0,
                     double lateral_speed, double tau, double speed, double decay_s, int steps,
                     double dt) {
  Trajectory out(static_cast<size_t>(steps));
  for (int k = 0; k < steps; ++k) {
    const double t = (k + 1) * dt;
    const double s = s0 + speed * t;
    const double drift = tau > 0.0 ? lateral_speed * tau * (1.0 - std::exp(-t / tau)) : 0.0;
    const double offset = (lateral0 + drift) * std::max(0.0, 1.0 - t / decay_s);
    const Point2 c = line.PointAt(s);
    const Point2 n = line.LeftNormalAt(s);
    out[k] = {c.x + offset * n.x, c.y + offset * n.y};
  }
  return out;
}

absl::StatusOr<MultiModalPrediction> LaneFollowOne(const LaneFollowingOptions& o,
                                                   const input::Window& window,
                                                   const input::WindowTrack& track,
                                                   const PredictionContext& context) {
  absl::StatusOr<MotionState> est = EstimateMotion(track, window.past_steps, window.dt, o.motion);
  if (!est.ok()) return est.status();
  const MotionState& m = *est;
  const int steps = window.future_steps;
  const double dt = window.dt;
  if (m.stationary) return OneMode(StationaryTrajectory(m, steps));
  auto fallback = [&] { return OneMode(model::ConstantVelocityRollout(m, steps, dt)); };
  if (context.regions == nullptr || window.map_id.empty()) return fallback();

  const double horizon_s = steps * dt;
  const double reach = m.speed * horizon_s;
  mapdb::RegionOptions region_options;
  region_options.whole_lanes = true;  // A path needs each lane whole, not clipped at the box.
  absl::StatusOr<mapdb::SharedRegion> loaded = context.regions->LoadRegion(
      window.map_id, mapdb::Box2::Around(m.position, reach + o.region_margin_m), region_options);
  if (absl::IsNotFound(loaded.status())) return fallback();
  if (!loaded.ok()) return loaded.status();
  const mapdb::RegionGraph* region = loaded->get();
  if (region->segments().empty()) return fallback();

  // Lane matching uses the direction the actor moves in, not its body
  // heading, so a reversing actor is matched to no lane rather than the wrong
  // one.
  const double travel_heading = std::atan2(m.vy, m.vx);
  std::vector<int32_t> starts;
  {
    std::vector<int32_t> seen_lanes;
    for (int32_t n : region->Nearest(m.position, o.start_candidates, travel_heading,
                                     o.max_start_heading_diff_rad)) {
      if (region->DistanceTo(n, m.position) > o.max_start_distance_m) break;  // Nearest first.
      const int32_t lane = region->segments()[n].lane;
      if (std::find(seen_lanes.begin(), seen_lanes.end(), lane) != seen_lanes.end()) continue;
      seen_lanes.push_back(lane);
      starts.push_back(n);
    }
  }
  if (starts.empty()) return fallback();

  std::vector<Point2> past;  // Valid past positions before the present.
  double past_length = 0.0;
  {
    const input::GridState* prev = nullptr;
    for (int i = 0; i < m.present_index; ++i) {
      const input::GridState& s = track.steps[i];
      if (!model::IsObserved(s)) continue;
      past.push_back({s.x, s.y});
      if (prev != nullptr) past_length += std::hypot(s.x - prev->x, s.y - prev->y);
      prev = &s;
    }
    if (prev != nullptr) past_length += std::hypot(m.position.x - prev->x, m.position.y - prev->y);
  }

  const double decay_s = o.offset_decay_s > 0.0 ? o.offset_decay_s : horizon_s;
  const double min_length = reach + o.path_margin_m;
  std::vector<ScoredMode> modes;
  int budget = o.max_paths;
  for (int32_t start : starts) {
    if (budget <= 0) break;
    std::vector<internal::LanePath> paths = internal::EnumerateLanePaths(
        *region, start, min_length, std::min(budget, o.max_paths_per_start));
    budget -= static_cast<int>(paths.size());
    if (paths.empty()) continue;
    const double past_term =
        o.past_weight > 0.0
            ? internal::MeanDistanceBehind(*region, start, past, past_length + 5.0)
            : 0.0;
    for (const internal::LanePath& path : paths) {
      // Project onto the start node and the pieces just around it only: a
      // path that loops back (a roundabout) must not capture the actor later.
      const internal::PathLine::Projection proj =
          path.line.Project(m.position, path.start_node_end_s + 1.0);
      const double heading_diff =
          mapdb::AngleDifference(path.line.HeadingAt(proj.s), travel_heading);
      const double ahead_s = proj.s + m.speed * o.yaw_horizon_s;
      const double path_turn =
          model::WrapAngle(path.line.HeadingAt(ahead_s) - path.line.HeadingAt(proj.s));
      const double yaw_term = std::abs(path_turn - m.yaw_rate * o.yaw_horizon_s);
      ScoredMode sm;
      sm.score = o.lateral_weight * std::abs(proj.lateral) + o.heading_weight * heading_diff +
                 o.past_weight * past_term + o.yaw_weight * yaw_term;
      const double lateral_speed =
          m.speed * std::sin(model::WrapAngle(travel_heading - path.line.HeadingAt(proj.s)));
      sm.trajectory = RollAlong(path.line, proj.s, proj.lateral, lateral_speed,
                                o.lateral_velocity_tau_s, m.speed, decay_s, steps, dt);
      modes.push_back(std::move(sm));
    }
  }
  if (modes.empty()) return fallback();

  std::stable_sort(modes.begin(), modes.end(),
                   [](const ScoredMode& a, const ScoredMode& b) { return a.score < b.score; });
  std::vector<const ScoredMode*> kept;
  for (const ScoredMode& sm : modes) {
    if (static_cast<int>(kept.size()) >= context.num_modes) break;
    const Point2 end = sm.trajectory.back();
    const bool duplicate = std::any_of(kept.begin(), kept.end(), [&](const ScoredMode* k) {
      const Point2 e = k->trajectory.back();
      return std::hypot(e.x - end.x, e.y - end.y) < o.duplicate_end_distance_m;
    });
    if (!duplicate) kept.push_back(&sm);
  }
  // Softmax relative to the best score, so exp never overflows.
  const double temperature = o.temperature > 0.0 ? o.temperature : 1.0;
  MultiModalPrediction out;
  double total = 0.0;
  for (const ScoredMode* k : kept) {
    const double w = std::exp(-(k->score - kept.front()->score) / temperature);
    out.modes.push_back(k->trajectory);
    out.probabilities.push_back(w);
    total += w;
  }
  for (double& p : out.probabilities) p /= total;
  return out;
}

}  // namespace

absl::StatusOr<std::vector<MultiModalPrediction>> LaneFollowingPredictor::Predict(
    const input::Window& window, const PredictionContext& context) {
  return ForEachTarget(window, context, [&](const input::WindowTrack& track) {
    return LaneFollowOne(options_, window, track, context);
  });
}

// ---- Factory ------------------------------------------------------------------

std::vector<std::string> BaselineNames() {
  return {"constant_velocity", "ctrv", "lane_following", "kinematic_multimodal"};
}

absl::StatusOr<std::unique_ptr<Predictor>> MakeBaseline(std::string_view name) {
  if (name == "constant_velocity") return std::make_unique<ConstantVelocityPredictor>();
  if (name == "ctrv") return std::make_unique<CtrvPredictor>();
  if (name == "lane_following") return std::make_unique<LaneFollowingPredictor>();
  if (name == "kinematic_multimodal") return std::make_unique<KinematicMultiModalPredictor>();
  return absl::InvalidArgumentError(absl::StrFormat("unknown baseline \"%s\" (known: %s)", name,
                                                    absl::StrJoin(BaselineNames(), ", ")));
}

}  // namespace lanercnn::eval
