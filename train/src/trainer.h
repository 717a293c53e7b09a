// The training loop: samples -> a backend's step (backend.h: the loss, its
// gradient and Adam) -> periodic validation, checkpoints, resume and export.
// The backend is config.backend: "native" always, "torch" when the caller
// passes RunOptions::torch_backend (builds with -DLANERCNN_BUILD_TRAINER=ON).
//
// Promises:
//  * Repeatable: the data order of epoch e is a permutation drawn from
//    (seed, e); the OHEM draw of step s from (seed, s); the initial weights
//    from seed. Two runs with the same config, data and thread count take the
//    same steps; a resumed run continues exactly as the uninterrupted one.
//  * Checkpoints (backend.h's format) at <out_dir>/checkpoint.safetensors every
//    checkpoint_minutes, at every epoch end and when the run stops; each
//    replaces the previous one atomically.
//  * Validation (validation.h) every val_every_steps steps and at every epoch
//    end; the weights with the lowest minFDE_6 so far are exported to
//    <out_dir>/best.safetensors, the last ones to <out_dir>/final.safetensors
//    (both Engine::Load-able, atomically written). Each result is a JSON line
//    in <out_dir>/val.jsonl.
//  * A progress line every log_every_steps steps: windows/s, each loss term,
//    learning rate, ETA to the last epoch's end.
// A stop request (RequestStop, e.g. from SIGINT / SIGTERM) ends the run after
// the current step with a checkpoint.
#ifndef LANERCNN_TRAIN_SRC_TRAINER_H_
#define LANERCNN_TRAIN_SRC_TRAINER_H_

#include <functional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "backend.h"
#include "dataset.h"
#include "train_config.h"

namespace lanercnn::train {

struct RunOptions {
  bool resume = false;        // Continue from <out_dir>/checkpoint.safetensors when present.
  int64_t max_steps = 0;      // Stop (with a checkpoint) after this many steps in total; 0: none.
  std::function<void(const std::string&)> log;  // One line per call.
  BackendFactory torch_backend;  // Empty: a "torch" config is FailedPrecondition.
};

// config.backend's backend, seeded with config.seed, on config.threads.
absl::StatusOr<std::unique_ptr<TrainingBackend>> MakeBackend(const TrainConfig& config,
                                                             const BackendFactory& torch_backend);

absl::Status RunTraining(const TrainConfig& config, const RunOptions& options);

// Asks a running RunTraining to stop after its current step (signal-safe).
void RequestStop();

// The train and val sets a config describes: train windows of the train
// split (TrainSamples), val windows of the val split with every track as
// context (ValSamples, the val_windows sample). The data folder is
// config.data_dir, else base::DataRoot() ($LANERCNN_DATA, else
// ../shared/data). InvalidArgument for an unknown source name.
absl::StatusOr<DatasetSpec> TrainSetSpec(const TrainConfig& config);
absl::StatusOr<DatasetSpec> ValSetSpec(const TrainConfig& config);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_TRAINER_H_
