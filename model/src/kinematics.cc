#include "lanercnn/model/kinematics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <utility>

#include "absl/strings/str_format.h"
#include "lanercnn/model/geometry.h"

namespace lanercnn::model {
namespace {

using mapdb::Point2;

bool Finite(double v) { return std::isfinite(v); }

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
BlockFit FitBlock(const input::WindowTrack& track, const std::vector<int>& idx, size_t first,
                  size_t n, double dt) {
  std::vector<std::pair<double, double>> tx, ty;
  BlockFit f;
  for (size_t k = first; k < first + n; ++k) {
    const input::GridState& s = track.steps[idx[k]];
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

bool IsObserved(const input::GridState& s) { return s.valid && Finite(s.x) && Finite(s.y); }

absl::StatusOr<MotionState> EstimateMotion(const input::WindowTrack& track, int past_steps,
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
    if (IsObserved(track.steps[i])) valid.push_back(i);
  }
  if (valid.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("track %s has no valid past step", track.id));
  }
  MotionState m;
  m.present_index = valid.front();
  const input::GridState& now = track.steps[m.present_index];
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

std::vector<Point2> ConstantVelocityRollout(const MotionState& m, int steps, double dt) {
  std::vector<Point2> out(static_cast<size_t>(std::max(steps, 0)));
  for (int k = 0; k < steps; ++k) {
    const double t = (k + 1) * dt;
    out[k] = {m.position.x + m.vx * t, m.position.y + m.vy * t};
  }
  return out;
}

// Exact CTRV: the chord of the circle from 0 to t has length v t sinc(w t / 2)
// and points along the heading at t / 2.
std::vector<Point2> CtrvRollout(const MotionState& m, int steps, double dt) {
  std::vector<Point2> out(static_cast<size_t>(std::max(steps, 0)));
  for (int k = 0; k < steps; ++k) {
    const double t = (k + 1) * dt;
    const double half = 0.5 * m.yaw_rate * t;
    const double chord = m.speed_along_heading * t * Sinc(half);
    out[k] = {m.position.x + chord * std::cos(m.heading + half),
              m.position.y + chord * std::sin(m.heading + half)};
  }
  return out;
}

// ---- Multi-modal kinematic forecaster ------------------------------------------

namespace {

constexpr double Deg(double degrees) { return degrees * std::numbers::pi / 180.0; }

// Fitted on the train split of SinD and the Argoverse 2 samples (every fully
// observed target, 2 s past, 3 s future): from a grid of (heading offset,
// speed scale, start speed) modes, constant velocity plus the five that
// greedy selection and then single swaps find to minimise the mean min-FDE6
// over the group's train targets; probability = how often the mode is the
// best of the six there (add-one smoothed), and the rows are sorted by it.
// Written by (eval/src/kinematic_fit.h; the fit's numbers are in
// docs/evaluation.md, "Multi-modal kinematic"):
//   lanercnn-eval fit-kinematic --sources sind,argoverse2
// Each row: {heading offset, speed scale, start speed m/s, probability}.
constexpr std::array<KinematicMode, 6> kPedestrianMovingModes = {{
    {Deg(0), 1, 0, 0.302336},
    {Deg(-5), 1, 0, 0.234329},
    {Deg(5), 1, 0, 0.229302},
    {Deg(15), 1, 0, 0.100532},
    {Deg(-15), 1, 0, 0.093732},
    {Deg(0), 0.5, 0, 0.039769},
}};
constexpr std::array<KinematicMode, 6> kPedestrianStationaryModes = {{
    {Deg(0), 1, 0, 0.788045},
    {Deg(0), 0, 0, 0.134087},
    {Deg(0), 1, 0.25, 0.028756},
    {Deg(-60), 1, 0.25, 0.019709},
    {Deg(0), 0, 1, 0.018417},
    {Deg(90), 0, 0.5, 0.010985},
}};
constexpr std::array<KinematicMode, 6> kCyclistMovingModes = {{
    {Deg(0), 1, 0, 0.278319},
    {Deg(-5), 1, 0, 0.251844},
    {Deg(5), 1, 0, 0.183351},
    {Deg(-20), 1, 0, 0.108008},
    {Deg(15), 1, 0, 0.100764},
    {Deg(0), 1.2, 0, 0.077713},
}};
constexpr std::array<KinematicMode, 6> kCyclistStationaryModes = {{
    {Deg(0), 1, 0, 0.513158},
    {Deg(0), 0, 0, 0.303043},
    {Deg(0), 1, 0.75, 0.066201},
    {Deg(0), 1, 1.25, 0.049342},
    {Deg(0), 0, 2, 0.046053},
    {Deg(0), 0, 3, 0.022204},
}};
constexpr std::array<KinematicMode, 6> kOtherMovingModes = {{
    {Deg(0), 1, 0, 0.378143},
    {Deg(0), 1.2, 0, 0.187839},
    {Deg(25), 1.1, 0, 0.128841},
    {Deg(-25), 1, 0, 0.123747},
    {Deg(0), 0.7, 0, 0.119392},
    {Deg(0), 1.75, 0, 0.062038},
}};
constexpr std::array<KinematicMode, 6> kOtherStationaryModes = {{
    {Deg(0), 1, 0, 0.843346},
    {Deg(0), 0, 0, 0.126306},
    {Deg(0), 1, 0.5, 0.012854},
    {Deg(0), 1, 1, 0.007836},
    {Deg(0), 1, 1.5, 0.007183},
    {Deg(0), 0, 3, 0.002475},
}};

}  // namespace

const KinematicModeSet& KinematicModeTable::For(input::ActorType type) const {
  switch (type) {
    case input::ActorType::kPedestrian:
      return pedestrian;
    case input::ActorType::kCyclist:
      return cyclist;
    default:
      return other;
  }
}

const KinematicModeTable& FittedKinematicModes() {
  static const KinematicModeTable table{
      {kPedestrianMovingModes, kPedestrianStationaryModes},
      {kCyclistMovingModes, kCyclistStationaryModes},
      {kOtherMovingModes, kOtherStationaryModes}};
  return table;
}

Point2 KinematicModeVelocity(const MotionState& m, const KinematicMode& mode) {
  const double bx = mode.speed_scale * m.vx + mode.start_speed_mps * std::cos(m.heading);
  const double by = mode.speed_scale * m.vy + mode.start_speed_mps * std::sin(m.heading);
  const double c = std::cos(mode.heading_offset_rad);
  const double s = std::sin(mode.heading_offset_rad);
  return {c * bx - s * by, s * bx + c * by};
}

std::vector<Point2> KinematicModeRollout(const MotionState& m, const KinematicMode& mode,
                                         int steps, double dt) {
  const Point2 v = KinematicModeVelocity(m, mode);
  std::vector<Point2> out(static_cast<size_t>(std::max(steps, 0)));
  for (int k = 0; k < steps; ++k) {
    const double t = (k + 1) * dt;
    out[k] = {m.position.x + v.x * t, m.position.y + v.y * t};
  }
  return out;
}

std::vector<KinematicForecastMode> MultiModalKinematicRollout(const MotionState& m,
                                                              const KinematicModeSet& set,
                                                              int num_modes, int steps,
                                                              double dt) {
  const std::span<const KinematicMode> modes = m.stationary ? set.stationary : set.moving;
  const size_t n = std::min(modes.size(), static_cast<size_t>(std::max(num_modes, 0)));
  double total = 0.0;
  for (size_t i = 0; i < n; ++i) total += std::max(modes[i].probability, 0.0);
  std::vector<KinematicForecastMode> out(n);
  for (size_t i = 0; i < n; ++i) {
    out[i].positions = KinematicModeRollout(m, modes[i], steps, dt);
    out[i].probability = total > 0.0 ? std::max(modes[i].probability, 0.0) / total
                                     : 1.0 / static_cast<double>(n);
  }
  return out;
}

}  // namespace lanercnn::model
