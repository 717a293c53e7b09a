#include "lanercnn/train/validation.h"

#include <chrono>
#include <cmath>
#include <limits>

#include "absl/strings/str_format.h"
#include "lanercnn/model/decode.h"
#include "nlohmann/json.hpp"

namespace lanercnn::train {

std::string ValMetrics::ToJson() const {
  return nlohmann::json({{"windows", windows},
                         {"targets", targets},
                         {"fallback_targets", fallback_targets},
                         {"minADE1", min_ade1},
                         {"minFDE1", min_fde1},
                         {"MR1", mr1},
                         {"minADE6", min_ade6},
                         {"minFDE6", min_fde6},
                         {"MR6", mr6},
                         {"seconds", seconds}})
      .dump();
}

std::string ValMetrics::Summary() const {
  return absl::StrFormat(
      "%d windows, %d targets: K=1 minADE %.3f minFDE %.3f MR %.3f | K=6 minADE %.3f minFDE "
      "%.3f MR %.3f (%.0f s)",
      windows, targets, min_ade1, min_fde1, mr1, min_ade6, min_fde6, mr6, seconds);
}

absl::StatusOr<ValMetrics> Validate(const model::NetworkWeights& weights, const SampleSet& val) {
  const auto start = std::chrono::steady_clock::now();
  ValMetrics m;
  const int modes = 6;
  for (size_t i = 0; i < val.size(); ++i) {
    auto sample = val.Get(i);
    if (!sample.ok()) return sample.status();
    const scenes::Window& w = sample->window;
    if (w.target_indices.empty()) continue;
    model::NetworkOutput out;
    if (!sample->input.actors.empty()) {
      auto forward = model::NetworkForward(weights, sample->input);
      if (!forward.ok()) return forward.status();
      out = *std::move(forward);
    }
    const std::vector<int32_t> targets(w.target_indices.begin(), w.target_indices.end());
    auto decoded = model::Decode(weights, sample->input, out, w, targets, modes);
    if (!decoded.ok()) return decoded.status();
    ++m.windows;
    for (size_t k = 0; k < targets.size(); ++k) {
      const scenes::WindowTrack& track = w.tracks[targets[k]];
      const model::ActorForecast& f = (*decoded)[k];
      if (!f.status.ok()) ++m.fallback_targets;
      ++m.targets;
      for (int kk : {1, 6}) {
        double best_fde = std::numeric_limits<double>::infinity(), best_ade = 0.0;
        const size_t used = std::min<size_t>(kk, f.modes.size());
        for (size_t mode = 0; mode < used; ++mode) {
          const auto& pos = f.modes[mode].positions;
          double ade = 0.0, fde = 0.0;
          const int t = static_cast<int>(pos.size());
          for (int s = 0; s < t; ++s) {
            const scenes::GridState& g = track.steps[w.past_steps + s];
            const double e = std::hypot(pos[s].x() - g.x, pos[s].y() - g.y);
            ade += e;
            if (s == t - 1) fde = e;
          }
          ade /= std::max(t, 1);
          if (fde < best_fde) best_fde = fde, best_ade = ade;
        }
        if (kk == 1) {
          m.min_ade1 += best_ade, m.min_fde1 += best_fde, m.mr1 += best_fde > 2.0;
        } else {
          m.min_ade6 += best_ade, m.min_fde6 += best_fde, m.mr6 += best_fde > 2.0;
        }
      }
    }
  }
  if (m.targets > 0) {
    const double n = static_cast<double>(m.targets);
    m.min_ade1 /= n, m.min_fde1 /= n, m.mr1 /= n, m.min_ade6 /= n, m.min_fde6 /= n, m.mr6 /= n;
  }
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return m;
}

}  // namespace lanercnn::train
