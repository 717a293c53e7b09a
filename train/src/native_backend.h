// The native training backend: the engine's taped forward and backward
// (native_step.h), data parallel over `threads` workers, and NativeAdam. The
// weights start from InitialWeights(config, seed). Same seed, batches and
// thread count give bit-identical weights (in either precision).
//
// With MatmulPrecision::kBf16 on a CPU that has AVX-512 BF16, the step's
// matrix products run in bf16 (model/bf16_products.h): the fp32 weights stay
// the master copy that Adam updates and checkpoints hold, and their bf16
// copies are made again after every change (each update, SetWeights, a
// loaded checkpoint). Elsewhere kBf16 runs fp32, so a run resumes on any
// host and may switch precision on resume. Weights() hands out fp32 weights
// without copies: validation and serving run fp32.
#ifndef LANERCNN_TRAIN_SRC_NATIVE_BACKEND_H_
#define LANERCNN_TRAIN_SRC_NATIVE_BACKEND_H_

#include <memory>

#include "absl/status/statusor.h"
#include "backend.h"

namespace lanercnn::train {

// The precision of the step's matrix products (TrainConfig::matmul_precision).
enum class MatmulPrecision { kFp32, kBf16 };

absl::StatusOr<std::unique_ptr<TrainingBackend>> MakeNativeBackend(
    const model::ModelConfig& config, uint64_t seed, int threads,
    MatmulPrecision precision = MatmulPrecision::kFp32);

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
