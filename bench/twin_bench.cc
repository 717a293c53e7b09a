// The Eigen engine's forward pass against its libtorch twin's, on the same
// encoded real scene with the same weights (built only with the trainer,
// -DLANERCNN_BUILD_TRAINER=ON; skipped when the shared data is absent):
//   BM_EigenForward/actors:A/threads:T  model::NetworkForward on T OpenMP
//                        threads (omp_set_num_threads)
//   BM_TorchForward/actors:A/threads:T  train::TorchNetwork::Forward under
//                        torch::NoGradGuard on T intra-op threads
//                        (torch::set_num_threads; one inter-op thread, as the
//                        trainer sets it); the scene's tensors are stacked
//                        once, outside the timed loop
// The scene is bench/real_track_scenes.h's Scene(A) (A real vehicle tracks of
// DR_USA_Intersection_MA) encoded by model::EncodeScene on its region; the
// weights are the engine's (models/lanercnn_interaction.safetensors when
// present, else seeded random ones), copied into the twin by
// TorchNetwork::FromWeights. Counters: stacked nodes, the network's GFLOP
// (model::NetworkFlops, the same count for both) and the GFLOP/s achieved.
// Run: build-train/bench/twin_bench [--benchmark_filter=...] [--benchmark_repetitions=3]
#include <benchmark/benchmark.h>
#include <omp.h>
#include <torch/torch.h>

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "bench/real_track_scenes.h"
#include "lanercnn/model/network.h"
#include "lanercnn/model/scene_input.h"
#include "lanercnn/train/scene_tensors.h"
#include "lanercnn/train/torch_network.h"

namespace lanercnn::train {
namespace {

using bench::FirstTracks;
using bench::RealTrackScenes;

// The encoded Scene(actors), built on first use and kept for the process.
absl::StatusOr<const model::SceneInput*> EncodedScene(const RealTrackScenes& real_scenes,
                                                      int actors) {
  static std::mutex mutex;
  static std::map<int, std::unique_ptr<model::SceneInput>> encoded;
  std::lock_guard<std::mutex> lock(mutex);
  std::unique_ptr<model::SceneInput>& input = encoded[actors];
  if (!input) {
    const input::Window window = real_scenes.Scene(actors);
    auto region = real_scenes.LoadRegion(window);
    if (!region.ok()) return region.status();
    auto in =
        model::EncodeScene(*region, window, FirstTracks(actors), real_scenes.engine().config());
    if (!in.ok()) return in.status();
    input = std::make_unique<model::SceneInput>(*std::move(in));
  }
  return input.get();
}

// Inter-op threads can be set once per process, before any parallel work
// (train/src/trainer.cc does the same); the forward pass does not use them.
void UseOneInteropThread() {
  try {
    at::set_num_interop_threads(1);
  } catch (const c10::Error&) {
    // Parallel work already started: keep the default.
  }
}

// The twin holding a copy of the engine's weights, built on first use.
absl::StatusOr<const TorchNetwork*> TwinNetwork(const RealTrackScenes& real_scenes) {
  static const auto* net = [&real_scenes] {
    UseOneInteropThread();
    return new absl::StatusOr<TorchNetwork>(
        TorchNetwork::FromWeights(real_scenes.engine().weights()));
  }();
  if (!net->ok()) return net->status();
  return &**net;
}

// Looks up the scene for state.range(0) actors; false (benchmark skipped)
// when it cannot be had.
bool PrepareScene(benchmark::State& state, const model::SceneInput** input) {
  const int actors = static_cast<int>(state.range(0));
  const RealTrackScenes& real_scenes = RealTrackScenes::Get();
  if (!real_scenes.SkipUnlessReady(state, actors)) return false;
  auto in = EncodedScene(real_scenes, actors);
  if (!in.ok()) {
    state.SkipWithError(std::string(in.status().message()).c_str());
    return false;
  }
  *input = *in;
  return true;
}

void ReportCounters(benchmark::State& state, const model::SceneInput& input) {
  const RealTrackScenes& real_scenes = RealTrackScenes::Get();
  const double flops =
      static_cast<double>(model::NetworkFlops(real_scenes.engine().config(), input));
  state.counters["nodes"] = input.num_nodes();
  state.counters["net_GFLOP"] = flops / 1e9;
  state.counters["GFLOPs"] =
      benchmark::Counter(flops / 1e9, benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel(real_scenes.weights_label() + " weights");
}

void BM_EigenForward(benchmark::State& state) {
  const model::SceneInput* input = nullptr;
  if (!PrepareScene(state, &input)) return;
  const model::NetworkWeights& weights = RealTrackScenes::Get().engine().weights();
  omp_set_num_threads(static_cast<int>(state.range(1)));
  for (auto _ : state) {
    auto out = model::NetworkForward(weights, *input);
    if (!out.ok()) {
      state.SkipWithError(std::string(out.status().message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(out->goal_logits.data());
  }
  ReportCounters(state, *input);
}

void BM_TorchForward(benchmark::State& state) {
  const model::SceneInput* input = nullptr;
  if (!PrepareScene(state, &input)) return;
  auto net = TwinNetwork(RealTrackScenes::Get());
  if (!net.ok()) {
    state.SkipWithError(std::string(net.status().message()).c_str());
    return;
  }
  const model::SceneInput* inputs[] = {input};
  auto tensors = StackScenes(inputs);
  if (!tensors.ok()) {
    state.SkipWithError(std::string(tensors.status().message()).c_str());
    return;
  }
  torch::set_num_threads(static_cast<int>(state.range(1)));
  torch::NoGradGuard no_grad;
  for (auto _ : state) {
    auto out = (*net)->Forward(*tensors);
    if (!out.ok()) {
      state.SkipWithError(std::string(out.status().message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(out->goal_logits.data_ptr());
  }
  ReportCounters(state, *input);
}

BENCHMARK(BM_EigenForward)
    ->ArgsProduct({{1, 8, 32}, {1, 2}})
    ->ArgNames({"actors", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_TorchForward)
    ->ArgsProduct({{1, 8, 32}, {1, 2}})
    ->ArgNames({"actors", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace lanercnn::train

BENCHMARK_MAIN();
