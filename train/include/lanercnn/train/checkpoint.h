// Checkpoints: everything needed to continue a run exactly where it stopped —
// every parameter, Adam's step count and both moment estimates, and the
// trainer's position (epoch, samples consumed in it, steps, best validation).
// The data order and every random draw are functions of (seed, epoch, step),
// so no generator state needs saving: resuming gives the same continuation.
//
// Format: a .safetensors file (the same strict reader and atomic writer as
// the weights): tensors "param/<name>", "adam_m/<name>", "adam_v/<name>" (F32,
// PyTorch layout); metadata "lanercnn_config" (the model config) and
// "trainer_state" (TrainerState as JSON). Written atomically (temporary file,
// fsync, rename), so a crash leaves the previous checkpoint intact.
#ifndef LANERCNN_TRAIN_CHECKPOINT_H_
#define LANERCNN_TRAIN_CHECKPOINT_H_

#include <cstdint>
#include <limits>
#include <string>

#include "absl/status/status.h"
#include "lanercnn/train/adam.h"
#include "lanercnn/train/torch_network.h"

namespace lanercnn::train {

struct TrainerState {
  int64_t step = 0;          // Optimiser steps done.
  int32_t epoch = 0;         // The epoch in progress.
  int64_t position = 0;      // Samples of that epoch already consumed.
  double best_val = std::numeric_limits<double>::infinity();  // Lower is better.
  int64_t best_step = -1;
  double train_seconds = 0.0;  // Wall time spent training (all sessions).
  int64_t windows_seen = 0;

  std::string ToJson() const;
  static absl::StatusOr<TrainerState> FromJson(std::string_view json);
};

absl::Status SaveCheckpoint(const std::string& path, const TorchNetwork& network, Adam& adam,
                            const TrainerState& state);
// Into an existing network / optimiser of the same config. InvalidArgument when
// the checkpoint's model config or tensors differ.
absl::Status LoadCheckpoint(const std::string& path, TorchNetwork& network, Adam& adam,
                            TrainerState& state);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_CHECKPOINT_H_
