// The training objective's arithmetic without a tensor library: which nodes
// and proposals a batch supervises, and the loss and its gradients with
// respect to the network's outputs (the goal logits, the goal residuals and
// the refinement residuals). objective.h states the objective; this file
// computes exactly it, window by window, so the native trainer can run each
// window's backward on its own and the libtorch objective can share the
// selection.
//
// Selection (ChooseWindowTargets) reads the window's detached outputs:
// OHEM's negatives by their logits, the refinement proposal from the goal
// the network currently predicts at the positive node (and, with
// refine_goal_radius_m, from each goal the decoder selects near the end).
// Random draws come from `rng` in label order, as ComputeLoss draws them, so
// one seed chooses the same targets in both.
//
// The batch means (over positives, negatives, proposal waypoints) make each
// window's gradient depend on the batch's totals: BatchCounts first, then
// WindowLoss per window with those counts. Summing WindowLoss::terms over
// the windows gives the batch's loss terms.
#ifndef LANERCNN_TRAIN_LOSS_H_
#define LANERCNN_TRAIN_LOSS_H_

#include <array>
#include <cstdint>
#include <random>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "lanercnn/model/lane_conv.h"
#include "lanercnn/model/layers.h"
#include "lanercnn/model/model_config.h"
#include "lanercnn/train/sample.h"

namespace lanercnn::train {

struct LossOptions {
  double negative_radius_m = 6.0;
  double negative_fraction = 0.25;
  int hardest_negatives = 100;
  double reg_weight = 0.5;
  double refine_weight = 0.2;
  // 0: only the positive node regresses its goal (the paper). > 0: every
  // node within this distance of the ground-truth end regresses toward that
  // end too, so whichever nearby node the decoder selects places its goal
  // at the end, not at its own place along the lane.
  double reg_radius_m = 0.0;
  // 0: the refinement learns on the positive node's proposal alone, which
  // ends near the truth, so it learns to leave the end where it is. > 0:
  // also on the proposal of every goal the decoder selects (SelectGoals on
  // the detached outputs) that ends within this distance of the truth: the
  // right path at the wrong distance, so it learns to move an end that is
  // off without pulling the other paths' modes onto the truth's.
  double refine_goal_radius_m = 0.0;
};

// OHEM's selection from `candidates` (indices into `logits`): a random
// ceil(fraction * n) of them, then the `hardest` with the highest logits
// (ties: the earlier drawn). Returned in decreasing logit order.
std::vector<int64_t> SelectHardNegatives(std::span<const int64_t> candidates,
                                         std::span<const float> logits, double fraction,
                                         int hardest, std::mt19937_64& rng);

// What one window supervises. Node indices are the window's stacked RoI
// node indices (SceneInput node order).
struct WindowTargets {
  std::vector<int64_t> positive_nodes;           // One per label.
  std::vector<std::array<float, 4>> goal_targets;  // One per positive.
  // With reg_radius_m: the other nodes near each label's end, and their
  // goal targets (toward that end); L_reg averages over these and the
  // positives together.
  std::vector<int64_t> extra_reg_nodes;
  std::vector<std::array<float, 4>> extra_reg_targets;
  std::vector<int64_t> negative_nodes;           // OHEM's, label by label.
  // Refinement: one proposal (item) per label whose proposal and targets are
  // finite; `refine_pairs` pools each item's waypoint steps from the nodes.
  int32_t refine_items = 0;
  model::PoolPairs refine_pairs;
  std::vector<float> refine_targets;  // items x 2T: ds_1, dd_1, ds_2, ...
};

// `logits` (one per node) and `residuals` (nodes x 4) are the window's
// network outputs.
WindowTargets ChooseWindowTargets(const TrainingSample& sample, std::span<const float> logits,
                                  const model::RowMatrix& residuals,
                                  const model::ModelConfig& config, const LossOptions& options,
                                  std::mt19937_64& rng);

struct BatchCounts {
  int64_t positives = 0;
  int64_t extra_reg = 0;  // extra_reg_nodes over the batch.
  int64_t negatives = 0;
  int64_t refine_items = 0;
};
BatchCounts CountTargets(std::span<const WindowTargets> windows);

// Loss terms (unweighted: total = cls + reg_weight reg + refine_weight
// refine) of one window's share of the batch.
struct LossValues {
  double total = 0, cls = 0, reg = 0, refine = 0;
};

struct WindowLoss {
  LossValues values;
  Eigen::VectorXf d_logits;     // nodes
  model::RowMatrix d_residuals;  // nodes x 4
  model::RowMatrix d_refined;    // refine_items x 2T (empty without items)
};

// One window's loss share and the gradients of the batch's total loss with
// respect to its outputs. `refined` holds the refinement head's output for
// the window's items (refine_items x 2T), ignored without items.
WindowLoss ComputeWindowLoss(const WindowTargets& targets, std::span<const float> logits,
                             const model::RowMatrix& residuals, const model::RowMatrix& refined,
                             const BatchCounts& counts, int future_steps,
                             const LossOptions& options);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_LOSS_H_
