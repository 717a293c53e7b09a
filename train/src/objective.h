// The training objective of a batch of samples (paper 3.5, supp C):
//
//   L = L_cls + 0.5 L_reg + 0.2 L_refine
//
//  * L_cls: binary cross-entropy on the node goal logits with online hard
//    example mining. Per supervised actor: the positive node (labels.h) and
//    its negatives (nodes > 6 m from the ground-truth end); a random quarter
//    of the negatives (rounded up), then among those the `hardest_negatives`
//    (100) with the highest logits (BCE of a negative grows with its logit).
//    L_cls = mean BCE over the batch's positives + mean BCE over the batch's
//    selected negatives.
//  * L_reg: smooth-L1 (beta 1) between the positive node's 4 goal residuals
//    and their target, summed over the 4, averaged over positives.
//  * L_refine: the refinement head on one proposal per supervised actor: the
//    proposal (ProposeTrajectory, exactly as Decode builds it) to the goal
//    the network currently predicts at the actor's positive node (detached:
//    no gradient flows through the proposal geometry). Its targets are the
//    ground truth in the proposal's Frenet frame (FrenetResiduals), made on
//    the fly. Smooth-L1 summed over (ds, dd), averaged over waypoints and
//    proposals. Skipped without use_refinement.
// Randomness (the negative subsample) comes only from `seed`, so a step is
// reproducible.
#ifndef LANERCNN_TRAIN_SRC_OBJECTIVE_H_
#define LANERCNN_TRAIN_SRC_OBJECTIVE_H_

#include <cstdint>
#include <random>
#include <span>
#include <vector>

#include <torch/types.h>

#include "absl/status/statusor.h"
#include "lanercnn/train/loss.h"
#include "lanercnn/train/sample.h"
#include "lanercnn/train/torch_network.h"

namespace lanercnn::train {

struct LossTerms {
  torch::Tensor total;  // Scalar, differentiable.
  double cls = 0.0, reg = 0.0, refine = 0.0;  // Unweighted values.
  int64_t positives = 0;
  int64_t negatives = 0;      // Selected by OHEM.
  int64_t refined = 0;        // Proposals in L_refine.
  int64_t nodes = 0;          // Stacked nodes of the batch.
};

// FailedPrecondition when the batch has no supervised actor.
absl::StatusOr<LossTerms> ComputeLoss(const TorchNetwork& network,
                                      std::span<const TrainingSample* const> batch,
                                      const LossOptions& options, uint64_t seed);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_OBJECTIVE_H_
