// One training step's arithmetic on the engine's own kernels: the batch's
// loss (loss.h, exactly objective.h's) and its gradient with respect to
// every weight, by the taped forward and the backward written beside each
// layer in model/. No tensor library.
//
// Data parallel: min(threads, windows) workers, each with single-threaded
// kernels (so the work is not oversubscribed), take the batch's windows
// largest first as they become free; each window's gradient goes into its
// own holder and the holders are summed in window order. So the same batch
// and seed give bit-identical gradients at any thread count. Activations are
// kept per window, for the windows of the step, until their backward has run.
#ifndef LANERCNN_TRAIN_NATIVE_STEP_H_
#define LANERCNN_TRAIN_NATIVE_STEP_H_

#include <cstdint>
#include <span>

#include "absl/status/statusor.h"
#include "lanercnn/model/network.h"
#include "lanercnn/train/loss.h"
#include "lanercnn/train/sample.h"

namespace lanercnn::train {

struct NativeStepResult {
  LossValues loss;  // The batch's terms (total = cls + w_reg reg + w_ref refine).
  BatchCounts counts;
  int64_t nodes = 0;  // RoI nodes of the batch.
};

// Adds the gradient of the batch's total loss into `grad` (shaped like `w`:
// model::ZerosLike). FailedPrecondition when the batch supervises no actor;
// the network's own errors otherwise.
absl::StatusOr<NativeStepResult> NativeLossAndGradient(
    const model::NetworkWeights& w, std::span<const TrainingSample* const> batch,
    const LossOptions& options, uint64_t seed, int threads, model::NetworkWeights& grad);

// Adds every tensor of `from` into `into` (same shapes), in Parameters() order.
void AddGradients(model::NetworkWeights& from, model::NetworkWeights& into);

// Makes the C heap keep freed memory for reuse instead of returning it to the
// kernel. A step allocates and frees the same large activation buffers every
// time; glibc's defaults trim the heap top and unmap large blocks on free, so
// every step page-faults them in again (measured: the native step 1.2-1.6x
// slower, docs/training.md). Call once at process start, before any thread.
void KeepFreedMemoryInHeap();

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_NATIVE_STEP_H_
