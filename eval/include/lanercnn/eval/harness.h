// The evaluation harness: recorded data -> windows -> a predictor -> metrics.
//
// Evaluate() walks the recordings of the chosen sources in a data folder laid
// out like shared/data, keeps those of the chosen split, cuts them into
// windows, optionally keeps a fixed-seed sample of at most `max_windows`
// windows (or an explicit window list), asks the predictor for each window
// (showing it only the past: PastOnly), and accumulates the metrics per
// source and overall. It can write every prediction as one JSON line so
// anyone can recompute the metrics (docs/evaluation.md: predictions format).
// Maps are ingested into `map_store` on demand for predictors that use maps
// (and re-ingested when the map file's SHA-256 changed).
#ifndef LANERCNN_EVAL_HARNESS_H_
#define LANERCNN_EVAL_HARNESS_H_

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <ostream>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/eval/metrics.h"
#include "lanercnn/eval/predictor.h"
#include "lanercnn/scenes/dataset.h"
#include "lanercnn/scenes/scene.h"
#include "lanercnn/scenes/splits.h"
#include "lanercnn/scenes/windows.h"

namespace lanercnn::eval {

struct EvaluationProgress {
  int64_t windows_done = 0;
  int64_t windows_total = 0;  // Known only when sampling (max_windows); else 0.
  double seconds = 0.0;
};

struct EvaluationOptions {
  std::filesystem::path data_dir;
  std::vector<scenes::Source> sources;
  scenes::Split split = scenes::Split::kVal;
  std::filesystem::path splits_dir;  // Empty: the built-in committed split.
  scenes::WindowOptions windows;
  // When set, only these window ids are evaluated (all others are skipped).
  std::optional<std::set<std::string>> window_ids;
  int64_t max_windows = 0;  // 0: all. Else a sample chosen by `seed`.
  uint64_t seed = 0;
  int num_modes = 6;
  MetricsOptions metrics;
  // Store holding the maps; created and filled on demand. Empty: no store
  // (map-free predictors only).
  std::filesystem::path map_store;
  std::ostream* predictions_out = nullptr;  // JSON lines, one per target.
  std::function<void(const EvaluationProgress&)> progress;
  // Called for every evaluated window with its predictions (e.g. to render).
  std::function<void(const input::Window&, const std::vector<MultiModalPrediction>&)> on_window;
};

struct EvaluationResult {
  MetricsAccumulator metrics;
  scenes::ReadReport reads;
  int64_t recordings = 0;            // Recordings of the split that were read.
  int64_t recordings_unlisted = 0;   // Recordings absent from the split files.
  int64_t windows = 0;
  int64_t targets = 0;
  double seconds = 0.0;
  // The same targets by the manoeuvre of their ground truth (manoeuvre.h;
  // rows named by ManoeuvreName; its "all" row equals `metrics`' "all" row).
  MetricsAccumulator by_manoeuvre;
  // The same targets by actor type (rows named by input::ActorTypeName).
  MetricsAccumulator by_actor_type;
};

absl::StatusOr<EvaluationResult> Evaluate(Predictor& predictor, const EvaluationOptions& options);

// One predictions line (docs/evaluation.md): window, source, actor, modes
// (K x T x [x, y], best first), probs (K), gt (T x [x, y]), and stages
// (K x {anchor, goal, proposal_end}) when the predictor gives them.
std::string PredictionJsonLine(const input::Window& window, const input::WindowTrack& target,
                               const MultiModalPrediction& prediction);

// The ground-truth future of `target` and its final heading/speed.
Trajectory GroundTruth(const input::Window& window, const input::WindowTrack& target);
FinalState GroundTruthFinalState(const input::Window& window, const input::WindowTrack& target);

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_HARNESS_H_
