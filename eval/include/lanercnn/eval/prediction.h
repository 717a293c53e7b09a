// What a predictor hands the evaluation harness for one target actor.
//
// A MultiModalPrediction is K' >= 1 candidate futures ("modes") for one actor,
// each a Trajectory of future positions in the scene's metric frame (10 Hz; 30
// steps for the usual 3 s horizon, though any horizon >= 1 step works as long
// as it matches the ground truth), plus one score per mode.
//
// Conventions the metrics rely on (docs/evaluation.md, "Metrics"):
//   * modes are ordered best first (highest probability first); the metrics
//     take the first K modes in this order and never re-sort;
//   * probabilities need not sum to 1 (metrics normalise over the top K);
//   * a predictor may return fewer modes than the K being evaluated.
//
// Promises: after ValidatePrediction() returns OK there is at least one mode,
// every mode has exactly `horizon` points, every coordinate and probability is
// finite, every probability is >= 0 and there is one probability per mode.
#ifndef LANERCNN_EVAL_PREDICTION_H_
#define LANERCNN_EVAL_PREDICTION_H_

#include <cstddef>
#include <vector>

#include "absl/status/status.h"
#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::eval {

// Future positions, one per 0.1 s step, the first one step after the last
// observation.
using Trajectory = std::vector<mapdb::Point2>;

// Where a goal-based predictor made one mode's end point (LaneRCNN): its goal
// node, the goal after the residual, the proposal's end before refinement.
// The mode's last point is the end after refinement.
struct GoalStages {
  mapdb::Point2 anchor;
  mapdb::Point2 goal;
  mapdb::Point2 proposal_end;
};

struct MultiModalPrediction {
  std::vector<Trajectory> modes;     // Best first.
  std::vector<double> probabilities;  // One per mode; >= 0, any positive sum.
  // Empty, or one per mode (the metrics ignore it; --predictions writes it).
  std::vector<GoalStages> stages = {};
};

// InvalidArgument (naming the offending mode, step or probability) unless the
// prediction keeps the promises above for a ground truth of `horizon` steps.
absl::Status ValidatePrediction(const MultiModalPrediction& prediction, size_t horizon);

// InvalidArgument unless `trajectory` is non-empty and every point is finite;
// `what` names it in the message ("ground truth").
absl::Status ValidateTrajectory(const Trajectory& trajectory, const char* what);

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_PREDICTION_H_
