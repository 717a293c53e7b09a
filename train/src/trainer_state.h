// Where a training run stands: steps done, the epoch in progress and how far
// into it, the best validation so far and the time spent. A checkpoint stores
// it as JSON metadata ("trainer_state"); the data order and every random draw
// are functions of (seed, epoch, step), so this is all a resumed run needs
// besides the weights and the optimiser's moments.
#ifndef LANERCNN_TRAIN_SRC_TRAINER_STATE_H_
#define LANERCNN_TRAIN_SRC_TRAINER_STATE_H_

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace lanercnn::train {

struct TrainerState {
  int64_t step = 0;          // Optimiser steps done.
  int32_t epoch = 0;         // The epoch in progress.
  int64_t position = 0;      // Samples of that epoch already consumed.
  double best_val = std::numeric_limits<double>::infinity();  // Lower is better.
  int64_t best_step = -1;
  double train_seconds = 0.0;  // Wall time spent training, over every resume.
  int64_t windows_seen = 0;

  std::string ToJson() const;
  // DataLoss naming the field when the text is not a state.
  static absl::StatusOr<TrainerState> FromJson(std::string_view json);
};

// The checkpoint's metadata keys.
inline constexpr char kTrainerStateKey[] = "trainer_state";
inline constexpr char kAdamStepsKey[] = "adam_steps";

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_TRAINER_STATE_H_
