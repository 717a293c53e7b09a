// The baselines: motion-state estimation from past steps, constant velocity,
// CTRV, lane following at constant speed, and the name -> baseline factory.
#include "lanercnn/eval/baselines.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "lane_paths.h"
#include "lanercnn/mapdb/segmentation.h"

namespace lanercnn::eval {
namespace {

using mapdb::Point2;

bool Finite(double v) { return std::isfinite(v); }

// Wraps to (-pi, pi].
double WrapAngle(double a) {
  a = std::remainder(a, 2.0 * std::numbers::pi);
  return a <= -std::numbers::pi ? a + 2.0 * std::numbers::pi : a;
}

// sin(u) / u, without the cancellation near 0.
double Sinc(double u) { return std::abs(u) < 1e-4 ? 1.0 - u * u / 6.0 : std::sin(u) / u; }

// Least-squares slope of y over t (at least two distinct t).
double Slope(const std::vector<std::pair<double, double>>& ty) {
  double mt = 0.0, my = 0.0;
  for (const auto& [t, y] : ty) {
    mt += t;
    my += y;
  }
  mt /= static_cast<double>(ty.size());
  my /= static_cast<double>(ty.size());
  double stt = 0.0, sty = 0.0;
  for (const auto& [t, y] : ty) {
    stt += (t - mt) * (t - mt);
    sty += (t - mt) * (y - my);
  }
  return stt > 0.0 ? sty / stt : 0.0;
}

bool ValidStep(const scenes::GridState& s) { return s.valid && Finite(s.x) && Finite(s.y); }

absl::Status ValidateInputs(const scenes::Window& window, const PredictionContext& context) {
  if (window.past_steps < 1) {
    return absl::InvalidArgumentError(
        absl::StrFormat("window %s: past_steps is %d, need >= 1", window.id, window.past_steps));
  }
  if (window.future_steps < 1) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "window %s: future_steps is %d, need >= 1", window.id, window.future_steps));
  }
  if (!(window.dt > 0.0) || !Finite(window.dt)) {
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

Trajectory ConstantVelocityTrajectory(const MotionState& m, int steps, double dt) {
  Trajectory out(static_cast<size_t>(steps));
  for (int k = 0; k < steps; ++k) {
    const double t = (k + 1) * dt;
    out[k] = {m.position.x + m.vx * t, m.position.y + m.vy * t};
  }
  return out;
}

Trajectory StationaryTrajectory(const MotionState& m, int steps) {
  return Trajectory(static_cast<size_t>(steps), m.position);
}

// Exact CTRV: the chord of the circle from 0 to t has length v t sinc(w t / 2)
// and points along the heading at t / 2.
Trajectory CtrvTrajectory(Point2 p0, double heading, double speed, double yaw_rate, int steps,
                          double dt) {
  Trajectory out(static_cast<size_t>(steps));
  for (int k = 0; k < steps; ++k) {
    const double t = (k + 1) * dt;
    const double half = 0.5 * yaw_rate * t;
    const double chord = speed * t * Sinc(half);
    out[k] = {p0.x + chord * std::cos(heading + half), p0.y + chord * std::sin(heading + half)};
  }
  return out;
}

// Runs `one` on every target and collects the predictions.
template <typename Fn>
absl::StatusOr<std::vector<MultiModalPrediction>> ForEachTarget(const scenes::Window& window,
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

namespace {

// Least-squares velocity through track steps idx[first .. first + n - 1]
// (latest first): the slope of position over time, which on a circle points
// exactly along the tangent at the mean time (the radial part is even in
// time and drops out).
struct BlockFit {
  double vx = 0.0;
  double vy = 0.0;
  double t_mean = 0.0;
  std::vector<double> tau;  // Sample times minus t_mean.
};
BlockFit FitBlock(const scenes::WindowTrack& track, const std::vector<int>& idx, size_t first,
                  size_t n, double dt) {
  std::vector<std::pair<double, double>> tx, ty;
  BlockFit f;
  for (size_t k = first; k < first + n; ++k) {
    const scenes::GridState& s = track.steps[idx[k]];
    tx.emplace_back(idx[k] * dt, s.x);
    ty.emplace_back(idx[k] * dt, s.y);
    f.t_mean += idx[k] * dt;
  }
  f.t_mean /= static_cast<double>(n);
  for (size_t k = first; k < first + n; ++k) f.tau.push_back(idx[k] * dt - f.t_mean);
  f.vx = Slope(tx);
  f.vy = Slope(ty);
  return f;
}

// On a circle at yaw rate w the fitted speed is the true one times
// sum(tau^2 sinc(w tau)) / sum(tau^2); for two samples that is the chord
// factor sinc(w dt / 2).
double ArcSpeedFactor(const std::vector<double>& tau, double w) {
  double num = 0.0, den = 0.0;
  for (double t : tau) {
    num += t * t * Sinc(w * t);
    den += t * t;
  }
  return den > 0.0 && num > 0.0 ? num / den : 1.0;
}

}  // namespace

absl::StatusOr<MotionState> EstimateMotion(const scenes::WindowTrack& track, int past_steps,
                                           double dt, const MotionEstimateOptions& options) {
  if (past_steps < 1 || track.steps.size() < static_cast<size_t>(past_steps)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "track %s has %d steps, fewer than past_steps %d", track.id, track.steps.size(),
        past_steps));
  }
  if (!(dt > 0.0) || !Finite(dt)) {
    return absl::InvalidArgumentError(absl::StrFormat("dt is %g, need a positive finite step", dt));
  }
  std::vector<int> valid;  // Valid past step indices, latest first.
  for (int i = past_steps - 1; i >= 0; --i) {
    if (ValidStep(track.steps[i])) valid.push_back(i);
  }
  if (valid.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("track %s has no valid past step", track.id));
  }
  MotionState m;
  m.present_index = valid.front();
  const scenes::GridState& now = track.steps[m.present_index];
  m.position = {now.x, now.y};
  const double t_now = m.present_index * dt;

  // Positions-only velocity: the fit through the latest `block` valid steps.
  const size_t block =
      std::min(valid.size(), static_cast<size_t>(std::max(2, options.velocity_fit_steps)));
  std::optional<BlockFit> latest;
  if (block >= 2) latest = FitBlock(track, valid, 0, block, dt);

  if (options.use_given_velocity && now.vx && now.vy && Finite(*now.vx) && Finite(*now.vy)) {
    m.vx = *now.vx;
    m.vy = *now.vy;
    m.velocity_given = true;
  } else if (latest) {
    m.vx = latest->vx;
    m.vy = latest->vy;
  }
  m.speed = std::hypot(m.vx, m.vy);
  m.stationary = m.speed < options.stationary_speed_mps;

  // Heading samples (time, heading), latest first: the given headings, or
  // the directions of the block fits sliding back one valid step at a time.
  std::vector<std::pair<double, double>> headings;
  const bool given_heading = options.use_given_heading && now.heading && Finite(*now.heading);
  const size_t want = static_cast<size_t>(
      std::max(2, given_heading ? options.yaw_fit_steps : options.yaw_fit_blocks));
  if (given_heading) {
    for (int i : valid) {
      const auto& h = track.steps[i].heading;
      if (h && Finite(*h)) headings.emplace_back(i * dt, *h);
      if (headings.size() == want) break;
    }
  } else if (block >= 2) {
    for (size_t k = 0; k + block <= valid.size() && headings.size() < want; ++k) {
      const BlockFit f = k == 0 ? *latest : FitBlock(track, valid, k, block, dt);
      // A slow block's direction is tracking jitter.
      if (std::hypot(f.vx, f.vy) < options.min_heading_speed_mps) continue;
      headings.emplace_back(f.t_mean, std::atan2(f.vy, f.vx));
    }
  }
  if (headings.size() >= 2 && !m.stationary) {
    // Unwrap oldest to latest so a track crossing +-pi has a continuous heading.
    std::vector<std::pair<double, double>> unwrapped(headings.rbegin(), headings.rend());
    for (size_t k = 1; k < unwrapped.size(); ++k) {
      unwrapped[k].second =
          unwrapped[k - 1].second + WrapAngle(unwrapped[k].second - unwrapped[k - 1].second);
    }
    m.yaw_rate = std::clamp(Slope(unwrapped), -options.max_yaw_rate, options.max_yaw_rate);
  }

  if (given_heading) {
    m.heading = WrapAngle(*now.heading);
    m.heading_known = true;
  } else if (m.velocity_given && m.speed > 0.0) {
    m.heading = std::atan2(m.vy, m.vx);
    m.heading_known = true;
  } else if (!headings.empty()) {
    // A fitted direction belongs to the middle of its block.
    m.heading = WrapAngle(headings.front().second + m.yaw_rate * (t_now - headings.front().first));
    m.heading_known = true;
  } else if (m.speed > 0.0) {
    m.heading = std::atan2(m.vy, m.vx);
    m.heading_known = true;
  }

  // Speed along the heading, for CTRV: negative when reversing.
  const double c = std::cos(m.heading);
  const double sn = std::sin(m.heading);
  m.speed_along_heading = m.speed;
  if (!m.velocity_given && latest) {
    m.speed_along_heading = m.speed / ArcSpeedFactor(latest->tau, m.yaw_rate);
  }
  if (m.vx * c + m.vy * sn < 0.0) m.speed_along_heading = -m.speed_along_heading;
  return m;
}

// ---- Constant velocity --------------------------------------------------------

absl::StatusOr<std::vector<MultiModalPrediction>> ConstantVelocityPredictor::Predict(
    const scenes::Window& window, const PredictionContext& context) {
  return ForEachTarget(window, context,
                       [&](const scenes::WindowTrack& track) -> absl::StatusOr<MultiModalPrediction> {
                         absl::StatusOr<MotionState> m =
                             EstimateMotion(track, window.past_steps, window.dt, options_);
                         if (!m.ok()) return m.status();
                         return OneMode(ConstantVelocityTrajectory(*m, window.future_steps, window.dt));
                       });
}

// ---- CTRV ---------------------------------------------------------------------

absl::StatusOr<std::vector<MultiModalPrediction>> CtrvPredictor::Predict(
    const scenes::Window& window, const PredictionContext& context) {
  return ForEachTarget(window, context,
                       [&](const scenes::WindowTrack& track) -> absl::StatusOr<MultiModalPrediction> {
                         absl::StatusOr<MotionState> m =
                             EstimateMotion(track, window.past_steps, window.dt, options_);
                         if (!m.ok()) return m.status();
                         return OneMode(CtrvTrajectory(m->position, m->heading,
                                                       m->speed_along_heading, m->yaw_rate,
                                                       window.future_steps, window.dt));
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
                                                   const scenes::Window& window,
                                                   const scenes::WindowTrack& track,
                                                   const PredictionContext& context) {
  absl::StatusOr<MotionState> est = EstimateMotion(track, window.past_steps, window.dt, o.motion);
  if (!est.ok()) return est.status();
  const MotionState& m = *est;
  const int steps = window.future_steps;
  const double dt = window.dt;
  if (m.stationary) return OneMode(StationaryTrajectory(m, steps));
  auto fallback = [&] { return OneMode(ConstantVelocityTrajectory(m, steps, dt)); };
  if (context.store == nullptr || window.map_id.empty()) return fallback();

  const double horizon_s = steps * dt;
  const double reach = m.speed * horizon_s;
  mapdb::RegionOptions region_options;
  region_options.whole_lanes = true;  // A path needs each lane whole, not clipped at the box.
  absl::StatusOr<mapdb::RegionGraph> region = context.store->LoadRegion(
      window.map_id, mapdb::Box2::Around(m.position, reach + o.region_margin_m), region_options);
  if (absl::IsNotFound(region.status())) return fallback();
  if (!region.ok()) return region.status();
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
    const scenes::GridState* prev = nullptr;
    for (int i = 0; i < m.present_index; ++i) {
      const scenes::GridState& s = track.steps[i];
      if (!ValidStep(s)) continue;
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
          WrapAngle(path.line.HeadingAt(ahead_s) - path.line.HeadingAt(proj.s));
      const double yaw_term = std::abs(path_turn - m.yaw_rate * o.yaw_horizon_s);
      ScoredMode sm;
      sm.score = o.lateral_weight * std::abs(proj.lateral) + o.heading_weight * heading_diff +
                 o.past_weight * past_term + o.yaw_weight * yaw_term;
      const double lateral_speed =
          m.speed * std::sin(WrapAngle(travel_heading - path.line.HeadingAt(proj.s)));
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
    const scenes::Window& window, const PredictionContext& context) {
  return ForEachTarget(window, context, [&](const scenes::WindowTrack& track) {
    return LaneFollowOne(options_, window, track, context);
  });
}

// ---- Factory ------------------------------------------------------------------

std::vector<std::string> BaselineNames() { return {"constant_velocity", "ctrv", "lane_following"}; }

absl::StatusOr<std::unique_ptr<Predictor>> MakeBaseline(std::string_view name) {
  if (name == "constant_velocity") return std::make_unique<ConstantVelocityPredictor>();
  if (name == "ctrv") return std::make_unique<CtrvPredictor>();
  if (name == "lane_following") return std::make_unique<LaneFollowingPredictor>();
  return absl::InvalidArgumentError(absl::StrFormat("unknown baseline \"%s\" (known: %s)", name,
                                                    absl::StrJoin(BaselineNames(), ", ")));
}

}  // namespace lanercnn::eval
