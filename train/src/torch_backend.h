// The libtorch training backend (backend.h): the twin network (torch_network.h),
// objective.h's loss through autograd and the twin's Adam. It stays as the
// oracle the native backend is checked against; built only with
// -DLANERCNN_BUILD_TRAINER=ON.
#ifndef LANERCNN_TRAIN_SRC_TORCH_BACKEND_H_
#define LANERCNN_TRAIN_SRC_TORCH_BACKEND_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "backend.h"

namespace lanercnn::train {

absl::StatusOr<std::unique_ptr<TrainingBackend>> MakeTorchBackend(
    const model::ModelConfig& config, uint64_t seed, int threads);

// Sets libtorch (intra-op) and OpenMP threads, and reports the BLAS library
// libtorch's libblas.so.3 resolves to; a warning line when it is not OpenBLAS.
std::string ConfigureTorchThreads(int threads);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_TORCH_BACKEND_H_
