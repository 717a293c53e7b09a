// The native training backend: the engine's taped forward and backward
// (native_step.h), data parallel over `threads` workers, and NativeAdam. The
// weights start from InitialWeights(config, seed). Same seed, batches and
// thread count give bit-identical weights.
#ifndef LANERCNN_TRAIN_SRC_NATIVE_BACKEND_H_
#define LANERCNN_TRAIN_SRC_NATIVE_BACKEND_H_

#include <memory>

#include "absl/status/statusor.h"
#include "backend.h"

namespace lanercnn::train {

absl::StatusOr<std::unique_ptr<TrainingBackend>> MakeNativeBackend(
    const model::ModelConfig& config, uint64_t seed, int threads);

// The checkpoint format of backend.h for float weights and Adam moments, for
// any backend that holds its tensors as NetworkWeights.
absl::Status WriteCheckpoint(const std::string& path, const model::NetworkWeights& params,
                             const model::NetworkWeights& first_moments,
                             const model::NetworkWeights& second_moments, int64_t adam_steps,
                             const TrainerState& state);
// Reads everything first and changes `params` and the moments only when the
// whole file is a checkpoint of params.config.
absl::Status ReadCheckpoint(const std::string& path, model::NetworkWeights& params,
                            model::NetworkWeights& first_moments,
                            model::NetworkWeights& second_moments, int64_t& adam_steps,
                            TrainerState& state);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_NATIVE_BACKEND_H_
