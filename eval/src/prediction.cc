// Validation of predictor output before any metric touches it: the metrics
// assume finite, equally long modes and non-negative scores, so a bad
// prediction is rejected with a message rather than turned into NaN means.
#include "lanercnn/eval/prediction.h"

#include <cmath>

#include "absl/strings/str_format.h"

namespace lanercnn::eval {
namespace {

bool Finite(const mapdb::Point2& p) { return std::isfinite(p.x) && std::isfinite(p.y); }

}  // namespace

absl::Status ValidateTrajectory(const Trajectory& trajectory, const char* what) {
  if (trajectory.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s is empty", what));
  }
  for (size_t t = 0; t < trajectory.size(); ++t) {
    if (!Finite(trajectory[t])) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s step %d is not finite (%g, %g)", what, t, trajectory[t].x, trajectory[t].y));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidatePrediction(const MultiModalPrediction& prediction, size_t horizon) {
  if (horizon == 0) {
    return absl::InvalidArgumentError("prediction horizon must be at least 1 step");
  }
  if (prediction.modes.empty()) {
    return absl::InvalidArgumentError("prediction has no modes");
  }
  if (prediction.probabilities.size() != prediction.modes.size()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("prediction has %d probabilities for %d modes (need one per mode)",
                        prediction.probabilities.size(), prediction.modes.size()));
  }
  for (size_t m = 0; m < prediction.modes.size(); ++m) {
    const Trajectory& mode = prediction.modes[m];
    if (mode.size() != horizon) {
      return absl::InvalidArgumentError(
          absl::StrFormat("prediction mode %d has %d steps, expected %d (the ground-truth horizon)",
                          m, mode.size(), horizon));
    }
    for (size_t t = 0; t < mode.size(); ++t) {
      if (!Finite(mode[t])) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "prediction mode %d step %d is not finite (%g, %g)", m, t, mode[t].x, mode[t].y));
      }
    }
    const double p = prediction.probabilities[m];
    if (!std::isfinite(p)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("prediction probability %d is not finite (%g)", m, p));
    }
    if (p < 0.0) {
      return absl::InvalidArgumentError(
          absl::StrFormat("prediction probability %d is %g; probabilities must be >= 0", m, p));
    }
  }
  return absl::OkStatus();
}

}  // namespace lanercnn::eval
