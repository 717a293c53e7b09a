// A training backend: the network's weights, their optimiser and one step's
// arithmetic, behind the interface the training loop (trainer.h) drives.
// `native` (native_backend.h) runs the engine's own forward and backward
// kernels; `torch` (torch_backend.h, built with -DLANERCNN_BUILD_TRAINER=ON)
// runs the libtorch twin. Both compute objective.h's loss with the same
// target selection, update with Adam, and read and write the same checkpoint
// format, so a run started on one resumes on the other.
//
// Checkpoint format: a .safetensors file with tensors "param/<name>",
// "adam_m/<name>", "adam_v/<name>" (F32, PyTorch layout, ExpectedTensors
// names); metadata "lanercnn_config" (the model config), "trainer_state"
// (TrainerState JSON) and "adam_steps". Written atomically, so a crash leaves
// the previous checkpoint whole.
#ifndef LANERCNN_TRAIN_SRC_BACKEND_H_
#define LANERCNN_TRAIN_SRC_BACKEND_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/model/network.h"
#include "lanercnn/train/loss.h"
#include "lanercnn/train/sample.h"
#include "trainer_state.h"

namespace lanercnn::train {

struct StepOptions {
  LossOptions loss;
  uint64_t seed = 0;          // The OHEM draw.
  double learning_rate = 1e-3;
  double grad_clip_norm = 0;  // <= 0: no clipping.
};

struct StepStats {
  LossValues loss;      // The batch's terms.
  BatchCounts counts;   // What the batch supervised.
  int64_t nodes = 0;    // RoI nodes of the batch.
  bool updated = false;  // False when the loss was not finite: the weights are unchanged.
};

class TrainingBackend {
 public:
  virtual ~TrainingBackend() = default;

  // One line for the log: the backend, its threads and libraries.
  virtual std::string Describe() const = 0;
  virtual const model::ModelConfig& config() const = 0;
  virtual int64_t NumParameters() const = 0;

  // The batch's loss and, when it is finite, one Adam update.
  virtual absl::StatusOr<StepStats> Step(std::span<const TrainingSample* const> batch,
                                         const StepOptions& options) = 0;

  // The current weights (a copy the engine can serve).
  virtual model::NetworkWeights Weights() const = 0;
  // Replaces the weights (fine-tuning); the optimiser's moments stay.
  virtual absl::Status SetWeights(const model::NetworkWeights& weights) = 0;

  virtual absl::Status SaveCheckpoint(const std::string& path, const TrainerState& state) = 0;
  // InvalidArgument, with nothing changed, when the file is not a checkpoint
  // of this model config.
  virtual absl::Status LoadCheckpoint(const std::string& path, TrainerState& state) = 0;
};

// Makes the backend a run asks for: (model config, seed, threads).
using BackendFactory = std::function<absl::StatusOr<std::unique_ptr<TrainingBackend>>(
    const model::ModelConfig& config, uint64_t seed, int threads)>;

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_BACKEND_H_
