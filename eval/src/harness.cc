#include "lanercnn/eval/harness.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <optional>
#include <random>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "manoeuvre.h"
#include "lanercnn/mapdb/file_ingest.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/mapdb/region_source.h"
#include "lanercnn/scenes/selection.h"

namespace lanercnn::eval {

namespace {

using Clock = std::chrono::steady_clock;

// Makes sure the store holds `recording`'s map as it is on disk, once per map.
absl::Status EnsureMap(mapdb::MapStore& store, const scenes::Recording& recording,
                       std::set<std::string>& checked) {
  if (!checked.insert(recording.map_id).second) return absl::OkStatus();
  return mapdb::EnsureMapFile(store, recording.map_id, recording.map_path);
}

}  // namespace

Trajectory GroundTruth(const input::Window& window, const input::WindowTrack& target) {
  Trajectory gt;
  gt.reserve(window.future_steps);
  for (int i = window.past_steps; i < window.past_steps + window.future_steps; ++i) {
    gt.push_back({target.steps[i].x, target.steps[i].y});
  }
  return gt;
}

FinalState GroundTruthFinalState(const input::Window& window, const input::WindowTrack& target) {
  const input::GridState& last = target.steps.back();
  if (last.heading.has_value() && last.vx.has_value()) {
    return {*last.heading, std::hypot(*last.vx, *last.vy)};
  }
  const Trajectory gt = GroundTruth(window, target);
  auto estimated = EstimateFinalState(gt, window.dt, 0.1, last.heading.value_or(0.0));
  return estimated.ok() ? *estimated : FinalState{last.heading.value_or(0.0), 0.0};
}

std::string PredictionJsonLine(const input::Window& window, const input::WindowTrack& target,
                               const MultiModalPrediction& prediction) {
  nlohmann::json modes = nlohmann::json::array();
  for (const Trajectory& mode : prediction.modes) {
    nlohmann::json m = nlohmann::json::array();
    for (const mapdb::Point2& p : mode) m.push_back({p.x, p.y});
    modes.push_back(std::move(m));
  }
  nlohmann::json gt = nlohmann::json::array();
  for (const mapdb::Point2& p : GroundTruth(window, target)) gt.push_back({p.x, p.y});
  nlohmann::json line = {{"window", window.id},     {"source", window.source},
                         {"actor", target.id},      {"modes", modes},
                         {"probs", prediction.probabilities}, {"gt", gt}};
  if (!prediction.stages.empty()) {
    nlohmann::json stages = nlohmann::json::array();
    for (const GoalStages& g : prediction.stages) {
      stages.push_back({{"anchor", {g.anchor.x, g.anchor.y}},
                        {"goal", {g.goal.x, g.goal.y}},
                        {"proposal_end", {g.proposal_end.x, g.proposal_end.y}}});
    }
    line["stages"] = std::move(stages);
  }
  return line.dump();
}

absl::StatusOr<EvaluationResult> Evaluate(Predictor& predictor, const EvaluationOptions& options) {
  const auto start = Clock::now();
  if (auto s = ValidateMetricsOptions(options.metrics); !s.ok()) return s;
  auto splits = scenes::SplitTable::LoadOrBuiltin(options.splits_dir);
  if (!splits.ok()) return splits.status();
  std::unique_ptr<mapdb::MapStore> store;
  if (!options.map_store.empty() && predictor.uses_map()) {
    auto opened = mapdb::MapStore::Open(options.map_store.string());
    if (!opened.ok()) return opened.status();
    store = std::move(*opened);
  }

  EvaluationResult result{MetricsAccumulator(options.metrics.ks), {}, 0, 0, 0, 0, 0.0,
                          MetricsAccumulator(options.metrics.ks),
                          MetricsAccumulator(options.metrics.ks)};
  // Pass 1: the recordings of the split and the ids of their windows.
  auto listed = scenes::ListSplitRecordings(options.data_dir, options.sources, options.split,
                                            *splits);
  if (!listed.ok()) return listed.status();
  result.recordings_unlisted = listed->unlisted;
  const std::vector<scenes::Recording>& recordings = listed->recordings;
  // Pass 1, only to draw a sample: the ids of every window, ranked by a
  // seeded hash. Without a cap every (listed) window is kept and the
  // recordings are read once.
  const bool sampled = options.max_windows > 0;
  std::set<std::string> sample;
  if (sampled) {
    std::vector<std::pair<uint64_t, std::string>> candidates;
    for (const scenes::Recording& r : recordings) {
      auto read = scenes::LoadRecording(r);
      if (!read.ok()) return read.status();
      for (const input::Window& w : scenes::MakeWindows(read->scene, options.windows)) {
        if (options.window_ids && !options.window_ids->count(w.id)) continue;
        candidates.emplace_back(scenes::WindowSampleRank(w.id, options.seed), w.id);
      }
    }
    if (static_cast<int64_t>(candidates.size()) > options.max_windows) {
      std::sort(candidates.begin(), candidates.end());
      candidates.resize(options.max_windows);
    }
    for (auto& c : candidates) sample.insert(std::move(c.second));
  }
  auto chosen = [&](const std::string& id) {
    if (sampled) return sample.count(id) > 0;
    return !options.window_ids || options.window_ids->count(id) > 0;
  };

  // Pass 2: predict and score the chosen windows.
  std::optional<mapdb::StoreRegionSource> regions;
  if (store) regions.emplace(*store);
  PredictionContext context{regions ? &*regions : nullptr, options.num_modes};
  std::set<std::string> maps_checked;
  EvaluationProgress progress{0, sampled ? static_cast<int64_t>(sample.size()) : 0, 0.0};
  auto last_report = Clock::now();
  for (const scenes::Recording& r : recordings) {
    auto read = scenes::LoadRecording(r);
    if (!read.ok()) return read.status();
    std::vector<input::Window> windows = scenes::MakeWindows(read->scene, options.windows);
    std::erase_if(windows, [&](const input::Window& w) { return !chosen(w.id); });
    if (windows.empty()) continue;
    ++result.recordings;
    result.reads.Merge(read->report);
    if (store) {
      if (auto s = EnsureMap(*store, r, maps_checked); !s.ok()) return s;
    }
    for (const input::Window& window : windows) {
      auto predictions = predictor.Predict(PastOnly(window), context);
      if (!predictions.ok()) {
        return absl::Status(predictions.status().code(),
                            absl::StrFormat("%s on window %s: %s", predictor.name(), window.id,
                                            predictions.status().message()));
      }
      if (predictions->size() != window.target_indices.size()) {
        return absl::InternalError(absl::StrFormat(
            "%s returned %d predictions for %d targets in window %s", predictor.name(),
            predictions->size(), window.target_indices.size(), window.id));
      }
      for (size_t k = 0; k < window.target_indices.size(); ++k) {
        const input::WindowTrack& target = window.tracks[window.target_indices[k]];
        const MultiModalPrediction& prediction = (*predictions)[k];
        if (auto s = ValidatePrediction(prediction, window.future_steps); !s.ok()) {
          return absl::InternalError(absl::StrFormat("%s: window %s actor %s: %s",
                                                     predictor.name(), window.id, target.id,
                                                     s.message()));
        }
        auto metrics = ComputeTargetMetrics(prediction, GroundTruth(window, target),
                                            GroundTruthFinalState(window, target), options.metrics);
        if (!metrics.ok()) return metrics.status();
        if (auto s = result.metrics.Add(window.source, window.id, *metrics); !s.ok()) return s;
        if (auto s = result.by_manoeuvre.Add(ManoeuvreName(ClassifyManoeuvre(window, target)),
                                             window.id, *metrics);
            !s.ok()) {
          return s;
        }
        if (auto s = result.by_actor_type.Add(std::string(input::ActorTypeName(target.type)),
                                              window.id, *metrics);
            !s.ok()) {
          return s;
        }
        if (options.predictions_out != nullptr) {
          *options.predictions_out << PredictionJsonLine(window, target, prediction) << "\n";
        }
        ++result.targets;
      }
      if (options.on_window) options.on_window(window, *predictions);
      ++result.windows;
      ++progress.windows_done;
      if (options.progress && Clock::now() - last_report > std::chrono::seconds(2)) {
        progress.seconds = std::chrono::duration<double>(Clock::now() - start).count();
        options.progress(progress);
        last_report = Clock::now();
      }
    }
  }
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  if (options.progress) {
    progress.seconds = result.seconds;
    options.progress(progress);
  }
  return result;
}

}  // namespace lanercnn::eval
