// Validation through the engine's own path: the twin's weights exported to
// NetworkWeights, NetworkForward and Decode (decode.h) exactly as
// Engine::Predict runs them, on cached val samples (whose SceneInputs are
// EncodeScene of every track, as the engine encodes), scored against the
// ground truth of each window's targets.
//
// Metrics (Argoverse definitions, as eval/metrics.h states them): for K in
// {1, 6}, over the first min(K, #modes) modes in the engine's order: the
// best mode is the one with the smallest final error (ties: the earlier);
// minFDE_K its final error, minADE_K its average error (not the minimum ADE),
// MR_K the fraction of targets with minFDE_K > 2 m. Targets without a LaneRoI
// get the engine's constant-velocity fallback and are scored like the rest,
// as lanercnn-eval scores them. This is a small local copy of those
// definitions (the trainer may not link eval/); lanercnn-eval remains the
// reference for reported numbers.
#ifndef LANERCNN_TRAIN_VALIDATION_H_
#define LANERCNN_TRAIN_VALIDATION_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "lanercnn/model/network.h"
#include "lanercnn/train/dataset.h"

namespace lanercnn::train {

struct ValMetrics {
  int64_t windows = 0;
  int64_t targets = 0;
  int64_t fallback_targets = 0;  // Without a LaneRoI (kinematic).
  double min_ade1 = 0, min_fde1 = 0, mr1 = 0;
  double min_ade6 = 0, min_fde6 = 0, mr6 = 0;
  double seconds = 0;
  std::string ToJson() const;
  std::string Summary() const;
};

absl::StatusOr<ValMetrics> Validate(const model::NetworkWeights& weights, const SampleSet& val);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_VALIDATION_H_
