// lanercnn-train: trains LaneRCNN (docs/training.md) on the engine's own
// kernels, or on the libtorch twin in builds that have it (config "backend").
//
//   lanercnn-train run --config FILE [--resume] [--max-steps N]
//   lanercnn-train prepare --config FILE          (fill the sample cache only)
//   lanercnn-train validate --config FILE --weights FILE
//   lanercnn-train export --checkpoint FILE --out FILE.safetensors
//
// Progress goes to stderr and is appended to <out_dir>/train.log.
#include <omp.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>

#include "CLI/CLI.hpp"
#include "absl/strings/str_format.h"
#include "lanercnn/model/network.h"
#include "lanercnn/train/native_step.h"
#include "dataset.h"
#include "train_config.h"
#include "trainer.h"
#include "validation.h"
#ifdef LANERCNN_HAVE_TORCH_BACKEND
#include "torch_backend.h"
#endif

namespace {

using namespace lanercnn;

int Fail(const absl::Status& s) {
  std::cerr << "lanercnn-train: error: " << s << "\n";
  return 1;
}

absl::StatusOr<train::TrainConfig> ReadConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError("cannot read config " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  auto c = train::TrainConfig::FromJson(ss.str());
  if (!c.ok()) return absl::InvalidArgumentError(absl::StrFormat("%s: %s", path, c.status().message()));
  return c;
}

// Timestamped lines to stderr and to <out_dir>/train.log.
std::function<void(const std::string&)> MakeLogger(const std::string& out_dir) {
  std::filesystem::create_directories(out_dir);
  auto file = std::make_shared<std::ofstream>(std::filesystem::path(out_dir) / "train.log",
                                              std::ios::app);
  auto mu = std::make_shared<std::mutex>();
  return [file, mu](const std::string& line) {
    const std::time_t now = std::time(nullptr);
    char stamp[32];
    std::strftime(stamp, sizeof(stamp), "%Y-%m-%d %H:%M:%S", std::localtime(&now));
    std::lock_guard<std::mutex> lock(*mu);
    std::fprintf(stderr, "%s %s\n", stamp, line.c_str());
    *file << stamp << " " << line << "\n" << std::flush;
  };
}

void OnSignal(int) { train::RequestStop(); }

}  // namespace

int main(int argc, char** argv) {
  // Idle OpenMP threads must sleep, not spin: the engine (and libtorch and
  // OpenBLAS, with the torch backend) run OpenMP regions, and on 2 shared
  // cores a spinning waiter steals the core the working thread needs
  // (measured: 2-6x slower). libgomp reads the policy once at start-up, so
  // set it and start again.
  if (std::getenv("OMP_WAIT_POLICY") == nullptr) {
    setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
    execv("/proc/self/exe", argv);  // Only returns on failure: carry on as we are.
  }
  train::KeepFreedMemoryInHeap();
  CLI::App app{"lanercnn-train: train LaneRCNN on the engine's own kernels"};
  app.require_subcommand(1);
  std::string config_path, weights, checkpoint, out;
  bool resume = false;
  int64_t max_steps = 0;

  auto* run = app.add_subcommand("run", "Train (or continue with --resume)");
  run->add_option("--config", config_path, "Train config JSON (docs/training.md)")->required();
  run->add_flag("--resume", resume, "Continue from <out_dir>/checkpoint.safetensors");
  run->add_option("--max-steps", max_steps, "Stop with a checkpoint after this many steps in total");
  int threads = 0;
  run->add_option("--threads", threads, "Override the config's threads");

  auto* prepare = app.add_subcommand("prepare", "Fill the sample cache (train and val) and exit");
  prepare->add_option("--config", config_path, "Train config JSON")->required();

  auto* validate = app.add_subcommand("validate", "Val metrics of a weights file on the config's val windows");
  validate->add_option("--config", config_path, "Train config JSON")->required();
  validate->add_option("--weights", weights, ".safetensors weights")->required();

  auto* exp = app.add_subcommand("export", "Export a checkpoint's parameters as Engine weights");
  exp->add_option("--checkpoint", checkpoint, "checkpoint.safetensors")->required();
  exp->add_option("--out", out, "Output .safetensors")->required();

  CLI11_PARSE(app, argc, argv);

  if (exp->parsed()) {
    auto file = model::SafetensorsFile::Load(checkpoint);
    if (!file.ok()) return Fail(file.status());
    auto json = file->ConfigJson();
    if (!json.ok()) return Fail(json.status());
    auto config = model::ModelConfig::FromJson(*json);
    if (!config.ok()) return Fail(config.status());
    model::NetworkWeights w = model::NetworkWeights::Allocate(*config);
    for (model::ParamRef& p : w.Parameters()) {
      auto v = file->ReadFloats("param/" + p.name, p.torch_shape);
      if (!v.ok()) return Fail(v.status());
      model::ReadTorchLayout(p, *v);
    }
    model::SafetensorsWriter writer;
    if (auto s = w.AddTo(writer); !s.ok()) return Fail(s);
    const auto state = file->metadata().find("trainer_state");
    if (state != file->metadata().end()) writer.SetMetadata("trainer_state", state->second);
    if (auto s = writer.Write(out); !s.ok()) return Fail(s);
    std::printf("wrote %s (%lld parameters)\n", out.c_str(),
                static_cast<long long>(w.NumParameters()));
    return 0;
  }

  auto config = ReadConfig(config_path);
  if (!config.ok()) return Fail(config.status());
  if (threads > 0) config->threads = threads;
  auto log = MakeLogger(config->out_dir);

  if (run->parsed()) {
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    std::ostringstream cmd;
    for (int i = 0; i < argc; ++i) cmd << (i ? " " : "") << argv[i];
    log("command: " + cmd.str());
    train::RunOptions options;
    options.resume = resume;
    options.max_steps = max_steps;
    options.log = log;
#ifdef LANERCNN_HAVE_TORCH_BACKEND
    options.torch_backend = train::MakeTorchBackend;
#endif
    if (auto s = train::RunTraining(*config, options); !s.ok()) {
      log("error: " + s.ToString());
      return 1;
    }
    return 0;
  }

  // prepare / validate: build (or open) the cached sets.
  omp_set_num_threads(config->threads);
  auto spec = train::TrainSetSpec(*config);
  if (!spec.ok()) return Fail(spec.status());
  auto val_spec = train::ValSetSpec(*config);
  if (!val_spec.ok()) return Fail(val_spec.status());

  if (prepare->parsed()) {
    auto train_set = train::SampleSet::Prepare(*spec, log);
    if (!train_set.ok()) return Fail(train_set.status());
    log(absl::StrFormat("train: %d samples, %.0f MB", train_set->size(), train_set->cache_bytes() / 1e6));
    if (config->val_windows == 0) return 0;
    auto val_set = train::SampleSet::Prepare(*val_spec, log);
    if (!val_set.ok()) return Fail(val_set.status());
    log(absl::StrFormat("val: %d windows, %.0f MB", val_set->size(), val_set->cache_bytes() / 1e6));
    return 0;
  }

  // validate
  auto w = model::NetworkWeights::Load(weights);
  if (!w.ok()) return Fail(w.status());
  auto val_set = train::SampleSet::Prepare(*val_spec, log);
  if (!val_set.ok()) return Fail(val_set.status());
  auto m = train::Validate(*w, *val_set);
  if (!m.ok()) return Fail(m.status());
  log(absl::StrFormat("%s: %s", weights, m->Summary()));
  std::printf("%s\n", m->ToJson().c_str());
  return 0;
}
