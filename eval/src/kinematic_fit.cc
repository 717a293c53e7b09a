#include "kinematic_fit.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "absl/strings/str_format.h"
#include "lanercnn/eval/metrics.h"

namespace lanercnn::eval {
namespace {

using model::KinematicMode;

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
// Each pass makes the best single swap; a set of 6 settles in a handful.
constexpr int kMaxSwapPasses = 100;

bool IsConstantVelocity(const KinematicMode& m) {
  return m.heading_offset_rad == 0.0 && m.speed_scale == 1.0 && m.start_speed_mps == 0.0;
}

bool StaysPut(const KinematicMode& m) { return m.speed_scale == 0.0 && m.start_speed_mps == 0.0; }

}  // namespace

KinematicCandidateGrid DefaultMovingGrid() {
  KinematicCandidateGrid g;
  g.heading_offsets_deg = {0.0};
  for (double d : {5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 75.0, 90.0}) {
    g.heading_offsets_deg.push_back(d);
    g.heading_offsets_deg.push_back(-d);
  }
  g.heading_offsets_deg.push_back(180.0);
  g.speed_scales = {0.0, 0.25, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.5, 1.75, 2.0};
  g.start_speeds_mps = {0.0};
  return g;
}

KinematicCandidateGrid DefaultStationaryGrid() {
  KinematicCandidateGrid g;
  g.heading_offsets_deg = {0.0};
  for (double d : {30.0, 60.0, 90.0, 120.0, 150.0}) {
    g.heading_offsets_deg.push_back(d);
    g.heading_offsets_deg.push_back(-d);
  }
  g.heading_offsets_deg.push_back(180.0);
  g.speed_scales = {0.0, 1.0};
  g.start_speeds_mps = {0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0};
  return g;
}

std::vector<KinematicMode> CandidateModes(const KinematicCandidateGrid& grid) {
  std::vector<KinematicMode> out = {{0.0, 1.0, 0.0, 0.0}};
  bool have_stay = false;
  for (double deg : grid.heading_offsets_deg) {
    for (double scale : grid.speed_scales) {
      for (double start : grid.start_speeds_mps) {
        const KinematicMode m{deg / kDegPerRad, scale, start, 0.0};
        if (IsConstantVelocity(m)) continue;
        if (StaysPut(m)) {
          if (have_stay) continue;
          have_stay = true;
          out.push_back({0.0, 0.0, 0.0, 0.0});
          continue;
        }
        out.push_back(m);
      }
    }
  }
  return out;
}

double ModeFde(const KinematicFitSample& sample, const KinematicMode& mode, double horizon_s) {
  const mapdb::Point2 v = model::KinematicModeVelocity(sample.motion, mode);
  return std::hypot(sample.motion.position.x + v.x * horizon_s - sample.final_truth.x,
                    sample.motion.position.y + v.y * horizon_s - sample.final_truth.y);
}

KinematicSetScore ScoreModes(std::span<const KinematicFitSample> samples,
                             std::span<const KinematicMode> modes, size_t k, double horizon_s) {
  KinematicSetScore score;
  if (samples.empty()) return {NAN, NAN};
  const size_t n = std::min(k, modes.size());
  double sum = 0.0;
  size_t misses = 0;
  for (const KinematicFitSample& s : samples) {
    double best = INFINITY;
    for (size_t m = 0; m < n; ++m) best = std::min(best, ModeFde(s, modes[m], horizon_s));
    sum += best;
    misses += best > kArgoverseMissThresholdM;
  }
  score.mean_min_fde = sum / static_cast<double>(samples.size());
  score.miss_rate = static_cast<double>(misses) / static_cast<double>(samples.size());
  return score;
}

absl::StatusOr<KinematicFit> FitKinematicModes(std::span<const KinematicFitSample> samples,
                                               std::span<const KinematicMode> candidates,
                                               size_t num_modes, double horizon_s) {
  if (samples.empty()) return absl::InvalidArgumentError("no samples to fit the modes to");
  if (num_modes < 1) return absl::InvalidArgumentError("num_modes must be at least 1");
  if (!(horizon_s > 0.0) || !std::isfinite(horizon_s)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("horizon is %g s, need a positive finite time", horizon_s));
  }
  if (candidates.empty() || !IsConstantVelocity(candidates[0])) {
    return absl::InvalidArgumentError("the first candidate must be constant velocity (0, 1, 0)");
  }
  const size_t n = samples.size();
  const size_t c_count = candidates.size();
  const size_t k = std::min(num_modes, c_count);
  // fde[c * n + i]: candidate c's error on sample i, computed once.
  std::vector<double> fde(c_count * n);
  for (size_t c = 0; c < c_count; ++c) {
    for (size_t i = 0; i < n; ++i) fde[c * n + i] = ModeFde(samples[i], candidates[c], horizon_s);
  }
  auto error = [&](size_t c, size_t i) { return fde[c * n + i]; };

  // Greedy: add the candidate that most lowers the summed min-FDE.
  std::vector<double> current(n);  // Smallest FDE among the chosen modes, per sample.
  for (size_t i = 0; i < n; ++i) current[i] = error(0, i);
  std::vector<size_t> chosen = {0};
  std::vector<bool> taken(c_count, false);
  taken[0] = true;
  while (chosen.size() < k) {
    size_t best = c_count;
    double best_sum = INFINITY;
    for (size_t c = 0; c < c_count; ++c) {
      if (taken[c]) continue;
      double sum = 0.0;
      for (size_t i = 0; i < n; ++i) sum += std::min(current[i], error(c, i));
      if (sum < best_sum) {  // Strict: ties keep the lower index.
        best_sum = sum;
        best = c;
      }
    }
    taken[best] = true;
    chosen.push_back(best);
    for (size_t i = 0; i < n; ++i) current[i] = std::min(current[i], error(best, i));
  }

  // Swaps: replace a chosen mode other than constant velocity by the
  // candidate that lowers the sum most, while one does (greedy alone can
  // keep an early pick that a later one makes redundant).
  auto summed = [&](const std::vector<size_t>& set) {
    double sum = 0.0;
    for (size_t i = 0; i < n; ++i) {
      double best = INFINITY;
      for (size_t c : set) best = std::min(best, error(c, i));
      sum += best;
    }
    return sum;
  };
  double total = summed(chosen);
  for (int pass = 0; pass < kMaxSwapPasses; ++pass) {
    size_t best_slot = 0, best_candidate = c_count;
    double best_sum = total;
    std::vector<double> without(n);
    for (size_t slot = 1; slot < chosen.size(); ++slot) {
      for (size_t i = 0; i < n; ++i) {
        double best = INFINITY;
        for (size_t j = 0; j < chosen.size(); ++j) {
          if (j != slot) best = std::min(best, error(chosen[j], i));
        }
        without[i] = best;
      }
      for (size_t c = 0; c < c_count; ++c) {
        if (taken[c]) continue;
        double sum = 0.0;
        for (size_t i = 0; i < n; ++i) sum += std::min(without[i], error(c, i));
        // A swap must gain more than rounding, or two sets could trade places forever.
        if (sum < best_sum - 1e-9 * std::max(1.0, total)) {
          best_sum = sum;
          best_slot = slot;
          best_candidate = c;
        }
      }
    }
    if (best_candidate == c_count) break;
    taken[chosen[best_slot]] = false;
    taken[best_candidate] = true;
    chosen[best_slot] = best_candidate;
    total = best_sum;
  }

  // How often each chosen mode is the best (strict scan: ties to the earlier chosen).
  std::vector<size_t> wins(chosen.size(), 0);
  for (size_t i = 0; i < n; ++i) {
    size_t arg = 0;
    double best = INFINITY;
    for (size_t m = 0; m < chosen.size(); ++m) {
      const double e = error(chosen[m], i);
      if (e < best) {
        best = e;
        arg = m;
      }
    }
    ++wins[arg];
  }
  KinematicFit fit;
  fit.samples = n;
  const double denominator = static_cast<double>(n + chosen.size());
  for (size_t m = 0; m < chosen.size(); ++m) {
    KinematicMode mode = candidates[chosen[m]];
    mode.probability = static_cast<double>(wins[m] + 1) / denominator;
    fit.chosen_order.push_back(mode);
  }
  fit.modes = fit.chosen_order;
  std::stable_sort(fit.modes.begin(), fit.modes.end(),
                   [](const KinematicMode& a, const KinematicMode& b) {
                     return a.probability > b.probability;
                   });
  fit.constant_velocity = ScoreModes(samples, candidates.first(1), 1, horizon_s);
  fit.set = ScoreModes(samples, fit.modes, fit.modes.size(), horizon_s);
  fit.most_probable = ScoreModes(samples, fit.modes, 1, horizon_s);
  return fit;
}

std::string KinematicModesCpp(std::string_view name, std::span<const KinematicMode> modes) {
  std::string out = absl::StrFormat("constexpr std::array<KinematicMode, %d> %s = {{\n",
                                    modes.size(), name);
  for (const KinematicMode& m : modes) {
    // Grid offsets are whole degrees; print them so.
    out += absl::StrFormat("    {Deg(%g), %g, %g, %.6f},\n", m.heading_offset_rad * kDegPerRad,
                           m.speed_scale, m.start_speed_mps, m.probability);
  }
  out += "}};\n";
  return out;
}

}  // namespace lanercnn::eval
