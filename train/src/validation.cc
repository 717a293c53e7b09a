#include "validation.h"

#include <chrono>
#include <cmath>

#include "absl/strings/str_format.h"
#include "lanercnn/eval/harness.h"
#include "lanercnn/model/decode.h"
#include "nlohmann/json.hpp"

namespace lanercnn::train {

namespace {

nlohmann::json RowMetrics(const eval::MetricsRow& row) {
  nlohmann::json out = {{"windows", row.windows}, {"targets", row.targets}};
  for (const eval::MeanMetricsAtK& m : row.by_k) {
    out[absl::StrFormat("minADE%d", m.k)] = m.min_ade;
    out[absl::StrFormat("minFDE%d", m.k)] = m.min_fde;
    out[absl::StrFormat("MR%d", m.k)] = m.miss_rate;
  }
  if (!row.by_k.empty()) {
    const eval::MeanMetricsAtK& m = row.by_k.back();
    out[absl::StrFormat("brier_minFDE%d", m.k)] = m.brier_min_fde;
    out[absl::StrFormat("interaction_MR%d", m.k)] = m.interaction_miss_rate;
  }
  return out;
}

}  // namespace

std::string ValMetrics::ToJson() const {
  nlohmann::json sources = nlohmann::json::object();
  for (const eval::MetricsRow& row : rows) {
    if (row.name != "all") sources[row.name] = RowMetrics(row);
  }
  return nlohmann::json({{"windows", windows},
                         {"targets", targets},
                         {"fallback_targets", fallback_targets},
                         {"minADE1", min_ade1},
                         {"minFDE1", min_fde1},
                         {"MR1", mr1},
                         {"minADE6", min_ade6},
                         {"minFDE6", min_fde6},
                         {"MR6", mr6},
                         {"brier_minFDE6", brier_min_fde6},
                         {"interaction_MR6", interaction_mr6},
                         {"sources", sources},
                         {"seconds", seconds}})
      .dump();
}

std::string ValMetrics::Summary() const {
  std::string out = absl::StrFormat(
      "%d windows, %d targets: K=1 minADE %.3f minFDE %.3f MR %.3f | K=6 minADE %.3f minFDE "
      "%.3f MR %.3f brier %.3f INTERACTION MR %.3f (%.0f s)",
      windows, targets, min_ade1, min_fde1, mr1, min_ade6, min_fde6, mr6, brier_min_fde6,
      interaction_mr6, seconds);
  for (const eval::MetricsRow& row : rows) {
    if (row.name == "all" || row.by_k.size() < 2) continue;
    out += absl::StrFormat("; %s %d: minFDE1 %.3f minFDE6 %.3f", row.name, row.targets,
                           row.by_k.front().min_fde, row.by_k.back().min_fde);
  }
  return out;
}

absl::StatusOr<ValMetrics> Validate(const model::NetworkWeights& weights, const SampleSet& val) {
  const auto start = std::chrono::steady_clock::now();
  ValMetrics m;
  eval::MetricsAccumulator accumulator({1, 6});
  const int modes = 6;
  for (size_t i = 0; i < val.size(); ++i) {
    auto sample = val.Get(i);
    if (!sample.ok()) return sample.status();
    const input::Window& w = sample->window;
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
      const input::WindowTrack& track = w.tracks[targets[k]];
      const model::ActorForecast& f = (*decoded)[k];
      if (!f.status.ok()) ++m.fallback_targets;
      ++m.targets;
      eval::MultiModalPrediction prediction;
      for (const auto& mode : f.modes) {
        eval::Trajectory t;
        t.reserve(mode.positions.size());
        for (const auto& p : mode.positions) t.push_back({p.x(), p.y()});
        prediction.modes.push_back(std::move(t));
        prediction.probabilities.push_back(mode.probability);
      }
      auto metrics = eval::ComputeTargetMetrics(prediction, eval::GroundTruth(w, track),
                                                eval::GroundTruthFinalState(w, track));
      if (!metrics.ok()) {
        return absl::Status(metrics.status().code(),
                            absl::StrFormat("window %s actor %s: %s", w.id, track.id,
                                            metrics.status().message()));
      }
      if (auto s = accumulator.Add(w.source, w.id, *metrics); !s.ok()) return s;
    }
  }
  m.rows = accumulator.Rows();
  const eval::MetricsRow& all = m.rows.back();
  if (all.targets > 0) {
    m.min_ade1 = all.by_k[0].min_ade, m.min_fde1 = all.by_k[0].min_fde, m.mr1 = all.by_k[0].miss_rate;
    m.min_ade6 = all.by_k[1].min_ade, m.min_fde6 = all.by_k[1].min_fde, m.mr6 = all.by_k[1].miss_rate;
    m.brier_min_fde6 = all.by_k[1].brier_min_fde;
    m.interaction_mr6 = all.by_k[1].interaction_miss_rate;
  }
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return m;
}

}  // namespace lanercnn::train
