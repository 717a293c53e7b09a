// Validation through the engine's own path: the twin's weights exported to
// NetworkWeights, NetworkForward and Decode (decode.h) exactly as
// Engine::Predict runs them, on cached val samples (whose SceneInputs are
// EncodeScene of every track, as the engine encodes), scored against the
// ground truth of each window's targets.
//
// Metrics: eval's own (eval/metrics.h, the definitions lanercnn-eval reports):
// for K in {1, 6} minADE_K, minFDE_K and MR_K, and at K = 6 brier-minFDE and
// the INTERACTION miss rate, over all targets and per source. Targets
// without a LaneRoI get the engine's constant-velocity fallback and are
// scored like the rest, as lanercnn-eval scores them.
#ifndef LANERCNN_TRAIN_SRC_VALIDATION_H_
#define LANERCNN_TRAIN_SRC_VALIDATION_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/eval/metrics.h"
#include "lanercnn/model/network.h"
#include "dataset.h"

namespace lanercnn::train {

struct ValMetrics {
  int64_t windows = 0;
  int64_t targets = 0;
  int64_t fallback_targets = 0;  // Without a LaneRoI (kinematic).
  // The "all" row of `rows`.
  double min_ade1 = 0, min_fde1 = 0, mr1 = 0;
  double min_ade6 = 0, min_fde6 = 0, mr6 = 0;
  double brier_min_fde6 = 0, interaction_mr6 = 0;
  std::vector<eval::MetricsRow> rows;  // One per source, then "all".
  double seconds = 0;
  // Flat metrics of the "all" row, then "sources": {name: {metric: value}}.
  std::string ToJson() const;
  std::string Summary() const;
};

absl::StatusOr<ValMetrics> Validate(const model::NetworkWeights& weights, const SampleSet& val);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_VALIDATION_H_
