// Trajectory-forecasting metrics for one target actor, and their aggregation
// per data source and overall. docs/evaluation.md ("Metrics") states every
// definition with its formula; this header states the contract.
//
// For each K in MetricsOptions::ks (default {1, 6}), over the first
// min(K, #modes) modes in the predictor's order (never re-sorted, never padded):
//   * best mode b: the mode with the smallest final-step L2 error (FDE); ties
//     go to the lower index (the higher-ranked mode), as in Argoverse's
//     `fde < curr_min_fde` scan;
//   * minFDE_K = FDE(b);
//   * minADE_K = ADE(b): Argoverse's definition, the ADE of the best-FDE mode,
//     NOT the minimum ADE over the modes;
//   * miss_K (Argoverse MR) = minFDE_K > 2.0 m (strictly; exactly 2.0 is a hit);
//   * brier-minFDE_K = minFDE_K + (1 - p_b)^2, p_b = b's probability divided by
//     the sum over the same min(K, #modes) modes (uniform when that sum is 0);
//   * INTERACTION miss_K: every one of those modes misses under the
//     INTERACTION rule (InteractionModeMisses) in the ground-truth frame at the
//     last step.
//
// Promises: ComputeTargetMetrics either returns InvalidArgument (bad
// prediction, ground truth, final state or options) or finite metrics; it is a
// single pass over the modes (O(modes_used * horizon)), and never throws.
// MetricsAccumulator output is deterministic: sources sorted by name, "all"
// last.
#ifndef LANERCNN_EVAL_METRICS_H_
#define LANERCNN_EVAL_METRICS_H_

#include <cstddef>
#include <functional>
#include <map>
#include <string>
#include <string_view>
#include <unordered_set>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/eval/prediction.h"
#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::eval {

// Argoverse's miss threshold on minFDE (compute_forecasting_metrics, 2.0 m).
inline constexpr double kArgoverseMissThresholdM = 2.0;

// The INTERACTION benchmark's miss rule, in the ground-truth frame at the last
// step: a mode misses when |lateral error| > 1 m, or |longitudinal error| >
// threshold(v), threshold 1 m below 1.4 m/s, 2 m above 11 m/s, linear between.
inline constexpr double kInteractionLateralThresholdM = 1.0;
inline constexpr double kInteractionLowSpeedMps = 1.4;
inline constexpr double kInteractionHighSpeedMps = 11.0;
inline constexpr double kInteractionLowLongitudinalM = 1.0;
inline constexpr double kInteractionHighLongitudinalM = 2.0;

// The ground truth's heading and speed at its last step: what the INTERACTION
// rule rotates and scales by. Take them from the recording's state where it
// has them (INTERACTION's psi_rad, vx, vy), else EstimateFinalState().
struct FinalState {
  double heading_rad = 0.0;  // Direction of travel, counter-clockwise from +x.
  double speed_mps = 0.0;    // >= 0.
};

// Estimates FinalState from the ground truth itself, `dt_s` apart:
//   speed = |gt[n-1] - gt[n-2]| / dt;
//   heading = direction from gt[i] to gt[n-1] for the latest i whose distance
//   from gt[n-1] is at least `min_heading_displacement_m` (so a crawling or
//   stopped actor's heading is not GPS jitter); `fallback_heading_rad` when no
//   point is that far.
// InvalidArgument when gt has fewer than 2 points, a non-finite point, or
// dt_s is not a positive finite number.
absl::StatusOr<FinalState> EstimateFinalState(const Trajectory& gt, double dt_s,
                                              double min_heading_displacement_m = 0.1,
                                              double fallback_heading_rad = 0.0);

// 1 m below 1.4 m/s, 2 m above 11 m/s, 1 + (v - 1.4) / (11 - 1.4) between.
double InteractionLongitudinalThreshold(double speed_mps);

// The error (predicted - ground truth) at the last step, in the ground-truth
// frame: longitudinal along the heading, lateral 90 degrees to its left.
struct FrameError {
  double longitudinal_m = 0.0;
  double lateral_m = 0.0;
};
FrameError ErrorInHeadingFrame(const mapdb::Point2& predicted, const mapdb::Point2& truth,
                               double heading_rad);

// True when one mode's final point misses under the INTERACTION rule (both
// comparisons strict: an error exactly at the threshold is a hit).
bool InteractionModeMisses(const mapdb::Point2& predicted_final, const mapdb::Point2& gt_final,
                           const FinalState& final_state);

struct MetricsOptions {
  // The K values to evaluate: non-empty, each >= 1, strictly increasing.
  std::vector<size_t> ks = {1, 6};
};

// One target's metrics at one K.
struct MetricsAtK {
  size_t k = 0;
  size_t modes_used = 0;  // min(k, number of modes given).
  size_t best_mode = 0;   // Index (predictor order) of the best-FDE mode.
  double min_ade = 0.0;   // ADE of best_mode (Argoverse), not min over ADEs.
  double min_fde = 0.0;
  bool miss = false;               // min_fde > kArgoverseMissThresholdM.
  double best_probability = 0.0;   // best_mode's normalised probability.
  double brier_min_fde = 0.0;      // min_fde + (1 - best_probability)^2.
  bool interaction_miss = false;   // All modes_used modes miss (INTERACTION rule).
  // An INTERACTION miss with some used mode within the lateral threshold: the
  // right path at the wrong distance along it. The other misses are lateral
  // (no mode on the path).
  bool interaction_longitudinal_miss = false;
  bool fewer_modes_than_k = false; // modes_used < k.
};

struct TargetMetrics {
  size_t num_modes = 0;         // Modes the predictor gave.
  std::vector<MetricsAtK> by_k;  // One per MetricsOptions::ks, same order.

  // The entry for `k`, or nullptr when `k` was not evaluated.
  const MetricsAtK* At(size_t k) const;
};

// InvalidArgument unless options.ks is non-empty, every K >= 1, strictly
// increasing.
absl::Status ValidateMetricsOptions(const MetricsOptions& options);

// Validates everything (ValidatePrediction against gt.size(), ground truth,
// final state, options), then computes the metrics above.
absl::StatusOr<TargetMetrics> ComputeTargetMetrics(const MultiModalPrediction& prediction,
                                                   const Trajectory& gt,
                                                   const FinalState& final_state,
                                                   const MetricsOptions& options = {});

// Means over target actors (not over windows) of one row's metrics at one K.
// NaN when the row has no targets (rendered "-" in Markdown, null in JSON).
struct MeanMetricsAtK {
  size_t k = 0;
  double min_ade = 0.0;
  double min_fde = 0.0;
  double miss_rate = 0.0;              // Mean of miss (0/1).
  double brier_min_fde = 0.0;
  double interaction_miss_rate = 0.0;  // Mean of interaction_miss (0/1).
  // Means of interaction_longitudinal_miss and of the rest of the misses;
  // they sum to interaction_miss_rate.
  double interaction_longitudinal_miss_rate = 0.0;
  double interaction_lateral_miss_rate = 0.0;
  size_t targets_with_fewer_modes = 0; // Count, not a mean.
};

struct MetricsRow {
  std::string name;    // A source name, or "all".
  size_t windows = 0;  // Distinct window ids (per source; "all" sums sources).
  size_t targets = 0;  // Target actors added.
  std::vector<MeanMetricsAtK> by_k;
};

// Aggregates TargetMetrics per source and overall. Sums are Neumaier-
// compensated doubles, so a mean over millions of targets does not drift with
// the order they arrive in beyond the last bit or so.
class MetricsAccumulator {
 public:
  // `ks` must equal the MetricsOptions::ks the TargetMetrics were computed with.
  explicit MetricsAccumulator(std::vector<size_t> ks = {1, 6});

  // InvalidArgument when `source` is empty or "all" (the overall row's name),
  // or `metrics` was computed for other K values; nothing is added then.
  // A window id counts once per source however many targets it brings; the
  // same id under two sources is two windows.
  absl::Status Add(std::string_view source, std::string_view window_id,
                   const TargetMetrics& metrics);

  // Sources sorted by name, then "all" (always present, possibly empty).
  std::vector<MetricsRow> Rows() const;

  // A GitHub-flavoured Markdown table, 3 decimals; columns (docs/evaluation.md):
  //   <row_label> | windows | targets | then for each K: minADE<K> | minFDE<K> |
  //   MR<K>; then for the largest K: brier-minFDE<K> | INTERACTION MR<K>.
  // With the default ks this is exactly: minADE1, minFDE1, MR1, minADE6,
  // minFDE6, MR6, brier-minFDE6, INTERACTION MR6. When any target had fewer
  // modes than a K, one note line per such K follows the table.
  std::string ToMarkdown(std::string_view row_label = "source") const;

  // The INTERACTION misses at the largest K split into lateral (no mode on
  // the path) and longitudinal (a mode on the path, none at the right
  // distance), as rates over all targets and as the longitudinal share:
  //   <row_label> | targets | INTERACTION MR<K> | lateral | longitudinal |
  //   longitudinal share
  std::string MissSplitMarkdown(std::string_view row_label = "source") const;

  // The same rows as JSON (2-space indent), doubles at full round-trip
  // precision; see docs/evaluation.md for the schema.
  std::string ToJson() const;

 private:
  struct Sum {  // Neumaier compensated sum.
    double sum = 0.0;
    double compensation = 0.0;
    void Add(double x);
    double Value() const { return sum + compensation; }
  };
  struct KSums {
    Sum min_ade, min_fde, miss, brier_min_fde, interaction_miss, interaction_longitudinal_miss;
    size_t fewer_modes = 0;
  };
  struct Group {
    std::unordered_set<std::string> windows;
    size_t window_count = 0;  // For "all": the sum over sources.
    size_t targets = 0;
    std::vector<KSums> by_k;
  };
  void AddTo(Group& group, const TargetMetrics& metrics) const;
  MetricsRow RowOf(const std::string& name, const Group& group) const;

  std::vector<size_t> ks_;
  std::map<std::string, Group, std::less<>> sources_;
  Group all_;
};

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_METRICS_H_
