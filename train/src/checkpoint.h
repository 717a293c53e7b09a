// Checkpoints of the libtorch twin: its parameters and Adam's moments in the
// checkpoint format of backend.h (native_backend.h's WriteCheckpoint /
// ReadCheckpoint), so a torch checkpoint resumes natively and the reverse.
#ifndef LANERCNN_TRAIN_SRC_CHECKPOINT_H_
#define LANERCNN_TRAIN_SRC_CHECKPOINT_H_

#include <string>

#include "absl/status/status.h"
#include "adam.h"
#include "lanercnn/train/torch_network.h"
#include "trainer_state.h"

namespace lanercnn::train {

absl::Status SaveCheckpoint(const std::string& path, const TorchNetwork& network, Adam& adam,
                            const TrainerState& state);
// Into an existing network / optimiser of the same config. InvalidArgument,
// with nothing changed, when the checkpoint's model config or tensors differ.
absl::Status LoadCheckpoint(const std::string& path, TorchNetwork& network, Adam& adam,
                            TrainerState& state);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_CHECKPOINT_H_
