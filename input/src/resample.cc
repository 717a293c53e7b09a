#include "lanercnn/input/resample.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace lanercnn::input {
namespace {

// Beyond this many steps from the origin a step index is not exact in a double.
constexpr double kMaxSteps = 9e15;

double LerpAngle(double a, double b, double f) {
  return a + f * std::remainder(b - a, 2 * std::numbers::pi);
}

bool HasVelocity(const TimedState& s) { return s.vx.has_value() && s.vy.has_value(); }

GridState Exactly(const TimedState& s) {
  GridState out{true, s.x, s.y, s.heading, std::nullopt, std::nullopt};
  if (HasVelocity(s)) {
    out.vx = s.vx;
    out.vy = s.vy;
  }
  return out;
}

GridState Extrapolated(std::span<const TimedState> s, double step_time) {
  const TimedState& last = s.back();
  double vx = 0.0;
  double vy = 0.0;
  if (HasVelocity(last)) {
    vx = *last.vx;
    vy = *last.vy;
  } else if (s.size() >= 2) {
    const TimedState& prev = s[s.size() - 2];
    const double dt = last.t - prev.t;
    vx = (last.x - prev.x) / dt;
    vy = (last.y - prev.y) / dt;
  }
  const double h = step_time - last.t;
  GridState out{true, last.x + vx * h, last.y + vy * h, last.heading, std::nullopt, std::nullopt};
  if (HasVelocity(last)) {
    out.vx = last.vx;
    out.vy = last.vy;
  }
  return out;
}

GridState Interpolated(const TimedState& a, const TimedState& b, double step_time) {
  double f = 0.0;
  if (b.t - a.t > 0.0) f = std::clamp((step_time - a.t) / (b.t - a.t), 0.0, 1.0);
  GridState out;
  out.valid = true;
  out.x = a.x + f * (b.x - a.x);
  out.y = a.y + f * (b.y - a.y);
  if (a.heading && b.heading) {
    out.heading = LerpAngle(*a.heading, *b.heading, f);
  } else {
    out.heading = f <= 0.5 ? a.heading : b.heading;
  }
  if (HasVelocity(a) && HasVelocity(b)) {
    out.vx = *a.vx + f * (*b.vx - *a.vx);
    out.vy = *a.vy + f * (*b.vy - *a.vy);
  }
  return out;
}

// The state of the step at `step_time` from usable states (the header's rule).
std::optional<GridState> AtStepTime(std::span<const TimedState> s, double step_time,
                                    const ResampleOptions& o) {
  const double tol = o.on_step_tolerance;
  if (step_time < s.front().t - tol) return std::nullopt;
  if (step_time > s.back().t + tol) {
    if (step_time - s.back().t > o.max_extrapolation) return std::nullopt;
    return Extrapolated(s, step_time);
  }
  // a: the last state before the step's tolerance band (else the first), b: the next.
  const auto after = std::lower_bound(s.begin(), s.end(), step_time - tol,
                                      [](const TimedState& x, double t) { return x.t < t; });
  const size_t k = after == s.begin() ? 0 : static_cast<size_t>(after - s.begin()) - 1;
  const TimedState& a = s[k];
  const TimedState& b = k + 1 < s.size() ? s[k + 1] : s[k];
  if (std::abs(step_time - a.t) <= tol) return Exactly(a);
  if (std::abs(step_time - b.t) <= tol) return Exactly(b);
  if (&a == &b) return Exactly(a);  // Rounding at the edge of the last state's band.
  if (b.t - a.t > o.max_interpolation_gap) return std::nullopt;
  return Interpolated(a, b, step_time);
}

}  // namespace

std::vector<GridStep> ResampleToGrid(std::span<const TimedState> states, double origin, double dt,
                                     int64_t first_step, int64_t last_step,
                                     const ResampleOptions& options) {
  std::vector<GridStep> out;
  if (!(dt > 0.0) || first_step > last_step) return out;
  auto steps_from_origin = [&](double t) { return (t - origin) / dt; };
  std::vector<TimedState> usable;
  usable.reserve(states.size());
  for (const TimedState& s : states) {
    const double k = steps_from_origin(s.t);
    if (!std::isfinite(k) || std::abs(k) > kMaxSteps) continue;
    if (!usable.empty() && !(s.t > usable.back().t)) continue;
    usable.push_back(s);
  }
  if (usable.empty()) return out;

  // The steps that can be valid: those within the tolerance band of a state,
  // those between two states close enough to bridge, and those within the
  // extrapolation horizon of the last state.
  std::vector<int64_t> candidates;
  auto add_span = [&](double from_t, double to_t) {
    const double lo = std::max(std::floor(steps_from_origin(from_t)), static_cast<double>(first_step));
    const double hi = std::min(std::ceil(steps_from_origin(to_t)), static_cast<double>(last_step));
    for (double k = lo; k <= hi; ++k) candidates.push_back(static_cast<int64_t>(k));
  };
  const double tol = options.on_step_tolerance;
  for (size_t i = 0; i < usable.size(); ++i) {
    add_span(usable[i].t - tol, usable[i].t + tol);
    if (i + 1 < usable.size() && usable[i + 1].t - usable[i].t <= options.max_interpolation_gap) {
      add_span(usable[i].t, usable[i + 1].t);
    }
  }
  if (options.max_extrapolation > 0.0) {
    add_span(usable.back().t, usable.back().t + options.max_extrapolation);
  }
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());

  for (int64_t k : candidates) {
    const double step_time = origin + static_cast<double>(k) * dt;
    std::optional<GridState> s = AtStepTime(usable, step_time, options);
    if (s.has_value()) out.push_back({k, *std::move(s)});
  }
  return out;
}

}  // namespace lanercnn::input
