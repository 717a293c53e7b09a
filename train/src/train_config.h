// TrainConfig: everything a training run needs, read from one JSON file
// (docs/training.md lists every key with its default). Strict: unknown keys
// and wrong types are InvalidArgument naming the key; missing keys keep the
// defaults below. Relative paths are resolved against the current directory.
#ifndef LANERCNN_TRAIN_SRC_TRAIN_CONFIG_H_
#define LANERCNN_TRAIN_SRC_TRAIN_CONFIG_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/model/model_config.h"
#include "lanercnn/scenes/windows.h"
#include "lanercnn/train/loss.h"
#include "lanercnn/train/sample.h"

namespace lanercnn::train {

struct TrainConfig {
  // Data.
  std::string data_dir;                 // Empty: $LANERCNN_DATA, else ../shared/data.
  std::vector<std::string> sources = {"interaction"};
  std::string splits_dir;               // Empty: the built-in committed split.
  std::string map_store = "out/train/maps.db";  // Filled on demand from the map files.
  std::string cache_dir = "out/train/cache";
  int window_stride_steps = 10;         // Train windows' presents this far apart.
  int64_t max_train_windows = 0;        // 0: all; else a seeded sample.
  int64_t val_windows = 400;            // Periodic validation on a seeded sample (0: none).

  // Which actors a train window supervises / encodes (sample.h).
  int max_supervised_actors = 0;
  double context_radius_m = 0.0;
  // Random history truncation of train windows (sample.h): the share of
  // tracks that keep only their last L in [history_min_steps, past) steps.
  double history_truncation_probability = 0.0;
  int history_min_steps = 2;
  // Each source's share of an epoch ∝ samples^exponent (epoch_order.h):
  // 1 in proportion to size, 0 equal shares.
  double source_weight_exponent = 1.0;

  // Optimisation.
  uint64_t seed = 1;
  // The seed of what the samples are (the max_train_windows sample, history
  // truncation, the max_supervised_actors draw, the val sample) when it
  // should differ from `seed`'s initialisation and order: a second-seed
  // control sets seed 2, data_seed 1 and trains on the first run's cached
  // samples. -1: `seed`.
  int64_t data_seed = -1;
  uint64_t DataSeed() const { return data_seed < 0 ? seed : static_cast<uint64_t>(data_seed); }
  int epochs = 30;
  int batch_windows = 4;
  double learning_rate = 1e-3;
  std::vector<int> lr_decay_epochs = {20};  // The learning rate is x lr_decay_factor at each.
  double lr_decay_factor = 0.1;
  double grad_clip_norm = 0.0;          // 0: no clipping.
  LossOptions loss;
  int threads = 2;
  // "native": the engine's own kernels (native_backend.h); "torch": the
  // libtorch twin (only in builds with -DLANERCNN_BUILD_TRAINER=ON).
  std::string backend = "native";
  // The native step's matrix products: "fp32", or "bf16" (bf16 operands, fp32
  // accumulation and master weights; where the CPU has AVX-512 BF16, else
  // the run logs it and stays fp32). Checkpoints are fp32 either way.
  std::string matmul_precision = "fp32";

  // Output.
  std::string out_dir = "out/train/run";  // checkpoint.safetensors, best.safetensors, log.
  double checkpoint_minutes = 10.0;
  int64_t val_every_steps = 1000;       // And at the end of every epoch.
  int log_every_steps = 20;
  std::string init_weights;             // Optional .safetensors to start from (fine-tuning).
  bool keep_validated_weights = false;  // Also val-step-<step>.safetensors at every validation.

  model::ModelConfig model;             // The "model" object: ModelConfig::FromJson keys.

  static absl::StatusOr<TrainConfig> FromJson(std::string_view json);
  std::string ToJson() const;

  scenes::WindowOptions TrainWindows() const;
  scenes::WindowOptions ValWindows() const;
  SampleOptions TrainSamples() const;
  SampleOptions ValSamples() const;  // Every track is context, every target supervised.
  double LearningRateAt(int epoch) const;
};

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_TRAIN_CONFIG_H_
