#include "trainer.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>

#include <omp.h>

#include "absl/strings/str_format.h"
#include "lanercnn/base/data_path.h"
#include "lanercnn/model/bf16_products.h"
#include "dataset.h"
#include "epoch_order.h"
#include "native_backend.h"
#include "validation.h"

namespace lanercnn::train {
namespace {

using Clock = std::chrono::steady_clock;

std::atomic<bool> stop_requested{false};

std::string Duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const auto s = static_cast<int64_t>(seconds);
  return absl::StrFormat("%dh%02dm", s / 3600, (s / 60) % 60);
}

// Running means of the loss terms between two progress lines.
struct Meter {
  double total = 0, cls = 0, reg = 0, refine = 0;
  int64_t steps = 0, windows = 0, actors = 0, nodes = 0;
  Clock::time_point since = Clock::now();
  void Add(const StepStats& t, int64_t batch_windows) {
    total += t.loss.total;
    cls += t.loss.cls, reg += t.loss.reg, refine += t.loss.refine;
    ++steps, windows += batch_windows, actors += t.counts.positives, nodes += t.nodes;
  }
};

}  // namespace

void RequestStop() { stop_requested = true; }

absl::StatusOr<DatasetSpec> TrainSetSpec(const TrainConfig& c) {
  DatasetSpec spec;
  for (const std::string& name : c.sources) {
    auto s = scenes::ParseSource(name);
    if (!s.ok()) return s.status();
    spec.sources.push_back(*s);
  }
  spec.data_dir = c.data_dir.empty() ? base::DataRoot() : std::filesystem::path(c.data_dir);
  spec.splits_dir = c.splits_dir;
  spec.map_store = c.map_store;
  spec.cache_dir = c.cache_dir;
  spec.split = scenes::Split::kTrain;
  spec.windows = c.TrainWindows();
  spec.samples = c.TrainSamples();
  spec.model = c.model;
  spec.max_windows = c.max_train_windows;
  spec.seed = c.DataSeed();
  spec.threads = c.threads;
  return spec;
}

absl::StatusOr<DatasetSpec> ValSetSpec(const TrainConfig& c) {
  auto spec = TrainSetSpec(c);
  if (!spec.ok()) return spec.status();
  spec->split = scenes::Split::kVal;
  spec->windows = c.ValWindows();
  spec->samples = c.ValSamples();
  spec->require_labels = false;
  spec->max_windows = c.val_windows;
  return spec;
}

absl::StatusOr<std::unique_ptr<TrainingBackend>> MakeBackend(const TrainConfig& config,
                                                             const BackendFactory& torch_backend) {
  if (config.backend == "native") {
    return MakeNativeBackend(config.model, config.seed, config.threads,
                             config.matmul_precision == "bf16" ? MatmulPrecision::kBf16
                                                               : MatmulPrecision::kFp32);
  }
  if (config.backend == "torch") {
    if (!torch_backend) {
      return absl::FailedPreconditionError(
          "backend \"torch\" is not in this build (configure with -DLANERCNN_BUILD_TRAINER=ON); "
          "\"native\" needs no tensor library");
    }
    return torch_backend(config.model, config.seed, config.threads);
  }
  return absl::InvalidArgumentError(
      absl::StrFormat("unknown backend \"%s\" (native or torch)", config.backend));
}

absl::Status RunTraining(const TrainConfig& config, const RunOptions& options) {
  stop_requested = false;
  auto log = [&](const std::string& line) {
    if (options.log) options.log(line);
  };
  auto backend = MakeBackend(config, options.torch_backend);
  if (!backend.ok()) return backend.status();
  TrainingBackend& net = **backend;
  log(net.Describe());
  if (config.matmul_precision == "bf16" &&
      (config.backend != "native" || !model::Bf16ProductsSupported())) {
    log(config.backend != "native"
            ? "matmul_precision \"bf16\": only the native backend has bf16 products; running fp32"
            : "matmul_precision \"bf16\": this CPU has no AVX-512 BF16 (avx512_bf16); running "
              "fp32 (checkpoints are fp32 either way)");
  }
  // The engine's own loops during validation (the step sets its workers' own).
  omp_set_num_threads(config.threads);
  auto train_spec = TrainSetSpec(config);
  if (!train_spec.ok()) return train_spec.status();
  std::error_code ec;
  std::filesystem::create_directories(config.out_dir, ec);
  if (ec) return absl::InternalError(absl::StrFormat("%s: %s", config.out_dir, ec.message()));
  {
    std::ofstream(std::filesystem::path(config.out_dir) / "config.json") << config.ToJson() << "\n";
  }
  const auto prep_start = Clock::now();
  auto train = SampleSet::Prepare(*train_spec, log);
  if (!train.ok()) return train.status();
  if (train->size() == 0) return absl::FailedPreconditionError("no training samples");
  log(absl::StrFormat("train: %d samples from %d shards (%.0f MB cache, %d recordings prepared now)",
                      train->size(), train->shards(), train->cache_bytes() / 1e6,
                      train->recordings_prepared()));
  std::vector<int32_t> source_of_sample(train->size());
  std::vector<int64_t> per_source(train->sources().size(), 0);
  for (size_t i = 0; i < train->size(); ++i) {
    source_of_sample[i] = train->source_of(i);
    ++per_source[source_of_sample[i]];
  }
  {
    const std::vector<int64_t> quota = SourceQuotas(per_source, config.source_weight_exponent);
    std::string line = absl::StrFormat("sources (samples -> draws per epoch, exponent %g):",
                                       config.source_weight_exponent);
    for (size_t s = 0; s < per_source.size(); ++s) {
      line += absl::StrFormat(" %s %d -> %d", scenes::SourceName(train->sources()[s]), per_source[s],
                              quota[s]);
    }
    log(line);
  }
  std::optional<SampleSet> val;
  if (config.val_windows != 0) {
    auto val_spec = ValSetSpec(config);
    if (!val_spec.ok()) return val_spec.status();
    auto v = SampleSet::Prepare(*val_spec, log);
    if (!v.ok()) return v.status();
    log(absl::StrFormat("val: %d windows (lanercnn-eval --max-windows %d --seed %d picks the same)",
                        v->size(), config.val_windows, config.DataSeed()));
    val.emplace(*std::move(v));
  }
  log(absl::StrFormat("data ready in %.0f s",
                      std::chrono::duration<double>(Clock::now() - prep_start).count()));

  if (!config.init_weights.empty()) {
    auto w = model::NetworkWeights::Load(config.init_weights);
    if (!w.ok()) return w.status();
    if (absl::Status s = net.SetWeights(*w); !s.ok()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("init_weights %s: %s", config.init_weights, s.message()));
    }
    log("initial weights from " + config.init_weights);
  }
  TrainerState state;
  const std::filesystem::path out_dir(config.out_dir);
  const std::string checkpoint = (out_dir / "checkpoint.safetensors").string();
  if (options.resume && std::filesystem::exists(checkpoint)) {
    if (absl::Status s = net.LoadCheckpoint(checkpoint, state); !s.ok()) return s;
    log(absl::StrFormat("resumed from %s: step %d, epoch %d, position %d, best minFDE6 %.3f",
                        checkpoint, state.step, state.epoch, state.position, state.best_val));
  } else if (std::filesystem::exists(checkpoint) && !options.resume) {
    log("note: " + checkpoint + " exists and will be overwritten (use --resume to continue it)");
  }
  log(absl::StrFormat("network: %d parameters; %d epochs of %d samples, batch %d windows",
                      net.NumParameters(), config.epochs, train->size(),
                      config.batch_windows));

  const size_t n = train->size();
  const auto batch = static_cast<size_t>(config.batch_windows);
  const int64_t steps_per_epoch = static_cast<int64_t>((n + batch - 1) / batch);
  const int64_t total_steps = steps_per_epoch * config.epochs;
  auto last_checkpoint = Clock::now();
  const auto session_start = Clock::now();
  const double seconds_before = state.train_seconds;
  const int64_t steps_before = state.step;
  std::ofstream val_log(out_dir / "val.jsonl", std::ios::app);

  auto save = [&]() -> absl::Status {
    state.train_seconds =
        seconds_before + std::chrono::duration<double>(Clock::now() - session_start).count();
    last_checkpoint = Clock::now();
    return net.SaveCheckpoint(checkpoint, state);
  };
  int64_t last_validated_step = -1;
  auto validate = [&]() -> absl::Status {
    if (!val || last_validated_step == state.step) return absl::OkStatus();
    last_validated_step = state.step;
    const model::NetworkWeights weights = net.Weights();
    auto m = Validate(weights, *val);
    if (!m.ok()) return m.status();
    const bool best = m->min_fde6 < state.best_val;
    log(absl::StrFormat("val @ step %d epoch %d: %s%s", state.step, state.epoch, m->Summary(),
                        best ? "  (best)" : ""));
    val_log << absl::StrFormat("{\"step\": %d, \"epoch\": %d, \"windows_seen\": %d, \"metrics\": %s}\n",
                               state.step, state.epoch, state.windows_seen, m->ToJson())
            << std::flush;
    auto write_weights = [&](const std::string& name) -> absl::Status {
      model::SafetensorsWriter writer;
      model::NetworkWeights copy = weights;
      if (absl::Status s = copy.AddTo(writer); !s.ok()) return s;
      writer.SetMetadata("trainer_step", std::to_string(state.step));
      writer.SetMetadata("val_metrics", m->ToJson());
      return writer.Write((out_dir / name).string());
    };
    if (best) {
      state.best_val = m->min_fde6;
      state.best_step = state.step;
      if (absl::Status s = write_weights("best.safetensors"); !s.ok()) return s;
    }
    // The final choice may weigh every metric on the whole val split
    // (lanercnn-eval), so each validated step's weights can be kept.
    if (config.keep_validated_weights) {
      if (absl::Status s = write_weights(absl::StrFormat("val-step-%08d.safetensors", state.step));
          !s.ok()) {
        return s;
      }
    }
    return absl::OkStatus();
  };

  Meter meter;
  Meter session_meter;
  bool stopped = false;
  int nonfinite_in_a_row = 0;
  while (state.epoch < config.epochs && !stopped) {
    const std::vector<size_t> order =
        EpochOrder(source_of_sample, config.seed, state.epoch, config.source_weight_exponent);
    const double lr = config.LearningRateAt(state.epoch);
    while (static_cast<size_t>(state.position) < n) {
      if (stop_requested || (options.max_steps > 0 && state.step >= options.max_steps)) {
        stopped = true;
        break;
      }
      std::vector<TrainingSample> samples;
      const size_t begin = static_cast<size_t>(state.position);
      const size_t end = std::min(n, begin + batch);
      for (size_t i = begin; i < end; ++i) {
        auto s = train->Get(order[i]);
        if (!s.ok()) return s.status();
        samples.push_back(*std::move(s));
      }
      std::vector<const TrainingSample*> ptrs;
      for (const TrainingSample& s : samples) ptrs.push_back(&s);
      StepOptions step;
      step.loss = config.loss;
      step.seed = MixSeeds(config.seed, state.step);
      step.learning_rate = lr;
      step.grad_clip_norm = config.grad_clip_norm;
      auto stats = net.Step(ptrs, step);
      if (!stats.ok()) {
        return absl::Status(stats.status().code(),
                            absl::StrFormat("step %d: %s", state.step, stats.status().message()));
      }
      // A non-finite loss skips the update (the batch is logged); many in a
      // row mean the run has diverged.
      if (!stats->updated) {
        log(absl::StrFormat("step %d: non-finite loss (cls %g reg %g refine %g), update skipped",
                            state.step, stats->loss.cls, stats->loss.reg, stats->loss.refine));
        if (++nonfinite_in_a_row >= 20) {
          return absl::InternalError("20 non-finite losses in a row: diverged; last checkpoint kept");
        }
      } else {
        nonfinite_in_a_row = 0;
        meter.Add(*stats, static_cast<int64_t>(end - begin));
        session_meter.Add(*stats, static_cast<int64_t>(end - begin));
      }
      ++state.step;
      state.position = static_cast<int64_t>(end);
      state.windows_seen += static_cast<int64_t>(end - begin);

      if (state.step % config.log_every_steps == 0) {
        const double dt = std::chrono::duration<double>(Clock::now() - meter.since).count();
        const double session = std::chrono::duration<double>(Clock::now() - session_start).count();
        const double steps_per_s = (state.step - steps_before) / std::max(session, 1e-9);
        const double k = static_cast<double>(std::max<int64_t>(meter.steps, 1));
        log(absl::StrFormat(
            "step %d epoch %d [%d/%d] %.2f windows/s (%.0f actors/s, %.0f nodes/window) | loss "
            "%.4f = cls %.4f + 0.5 reg %.4f + 0.2 refine %.4f | lr %.1e | ETA %s",
            state.step, state.epoch, state.position, n, meter.windows / dt, meter.actors / dt,
            static_cast<double>(meter.nodes) / std::max<int64_t>(meter.windows, 1),
            meter.total / k, meter.cls / k, meter.reg / k, meter.refine / k, lr,
            Duration((total_steps - state.step) / std::max(steps_per_s, 1e-9))));
        meter = Meter();
      }
      if (config.val_every_steps > 0 && state.step % config.val_every_steps == 0) {
        if (absl::Status s = validate(); !s.ok()) return s;
      }
      if (config.checkpoint_minutes > 0 &&
          std::chrono::duration<double>(Clock::now() - last_checkpoint).count() >
              60.0 * config.checkpoint_minutes) {
        if (absl::Status s = save(); !s.ok()) return s;
        log(absl::StrFormat("checkpoint: step %d -> %s", state.step, checkpoint));
      }
    }
    if (stopped) break;
    // Validated under the epoch it ends (once, when the periodic validation
    // fell on this step too).
    log(absl::StrFormat("epoch %d done (step %d)", state.epoch, state.step));
    if (absl::Status s = validate(); !s.ok()) return s;
    ++state.epoch;
    state.position = 0;
    if (absl::Status s = save(); !s.ok()) return s;
  }
  {
    const double dt = std::chrono::duration<double>(Clock::now() - session_meter.since).count();
    log(absl::StrFormat("this run: %d steps, %d windows, %d supervised actors in %.0f s: "
                        "%.2f windows/s, %.1f supervised actors/s, %.0f nodes/window",
                        session_meter.steps, session_meter.windows, session_meter.actors, dt,
                        session_meter.windows / std::max(dt, 1e-9),
                        session_meter.actors / std::max(dt, 1e-9),
                        static_cast<double>(session_meter.nodes) /
                            std::max<int64_t>(session_meter.windows, 1)));
  }
  if (absl::Status s = save(); !s.ok()) return s;
  {
    model::SafetensorsWriter writer;
    model::NetworkWeights final_weights = net.Weights();
    if (absl::Status s = final_weights.AddTo(writer); !s.ok()) return s;
    writer.SetMetadata(kTrainerStateKey, state.ToJson());
    if (absl::Status s = writer.Write((out_dir / "final.safetensors").string()); !s.ok()) return s;
  }
  log(absl::StrFormat("%s at step %d (epoch %d, position %d); checkpoint %s, final weights %s",
                      stopped ? "stopped" : "finished", state.step, state.epoch, state.position,
                      checkpoint, (out_dir / "final.safetensors").string()));
  return absl::OkStatus();
}

}  // namespace lanercnn::train
