// The native training step (train/native_step.h: taped forward, loss,
// backward, on the engine's kernels) on windows of real recorded traffic,
// at 1 and 2 threads and with fp32 or bf16 matrix products (bf16:1, skipped
// where the CPU lacks AVX-512 BF16), beside the same run's GEMM ceiling
// (BM_EigenGemm); BM_PackBf16Products is what a bf16 step adds after Adam.
//
//   build/bench/train_bench --benchmark_counters_tabular=true
//   build/bench/train_bench --benchmark_filter=BM_NativeStep --benchmark_repetitions=3
//       --benchmark_enable_random_interleaving=true --benchmark_report_aggregates_only=true
//
// Counters: windows/s and supervised actors/s; GFLOPs counts a step as
// 3x the forward's operations (NetworkFlops), the usual forward + backward
// estimate, so it compares with BM_EigenGemm's rate.
// The batch is 4 windows of 8-14 real tracks each (every track a target).
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "bench/gemm_bench.h"
#include "bench/real_track_scenes.h"
#include "lanercnn/model/bf16_products.h"
#include "lanercnn/model/network.h"
#include "lanercnn/train/native_step.h"
#include "lanercnn/train/sample.h"

namespace lanercnn::train {
namespace {

using bench::RealTrackScenes;

struct Batch {
  std::vector<std::unique_ptr<TrainingSample>> samples;
  std::vector<const TrainingSample*> view;
  int64_t actors = 0;
  double forward_flops = 0;
};

const Batch& GetBatch(const model::ModelConfig& config) {
  static const Batch batch = [&] {
    Batch b;
    const RealTrackScenes& scenes = RealTrackScenes::Get();
    for (int actors : {8, 10, 12, 14}) {
      const input::Window w = scenes.Scene(actors);
      auto region = scenes.LoadRegion(w);
      if (!region.ok()) continue;
      auto s = BuildSample(*region, w, config, {});
      if (!s.ok()) continue;
      b.actors += static_cast<int64_t>(s->labels.size());
      b.forward_flops += static_cast<double>(model::NetworkFlops(config, s->input));
      b.samples.push_back(std::make_unique<TrainingSample>(*std::move(s)));
      b.view.push_back(b.samples.back().get());
    }
    return b;
  }();
  return batch;
}

void BM_NativeStep(benchmark::State& state) {
  const RealTrackScenes& scenes = RealTrackScenes::Get();
  if (!scenes.SkipUnlessReady(state, 14)) return;
  const model::ModelConfig config;
  const Batch& batch = GetBatch(config);
  if (batch.view.empty()) {
    state.SkipWithError("no training sample could be built from the scenes");
    return;
  }
  const int threads = static_cast<int>(state.range(0));
  model::NetworkWeights w = model::NetworkWeights::Random(config, 1);
  if (state.range(1) != 0 && !model::PackBf16Products(w)) {
    state.SkipWithError("bf16: this CPU has no AVX-512 BF16 (avx512_bf16)");
    return;
  }
  model::NetworkWeights grad = model::ZerosLike(w);
  for (auto _ : state) {
    auto r = NativeLossAndGradient(w, batch.view, {}, 1, threads, grad);
    if (!r.ok()) {
      state.SkipWithError(std::string(r.status().message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(grad.input_fc1.weight.data());
  }
  const auto windows = static_cast<double>(batch.view.size());
  state.counters["windows/s"] =
      benchmark::Counter(windows, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["actors/s"] = benchmark::Counter(static_cast<double>(batch.actors),
                                                  benchmark::Counter::kIsIterationInvariantRate);
  // The refinement head (one proposal per actor) is left out of the count,
  // so the rate slightly understates the work done.
  const double flops = 3.0 * batch.forward_flops;
  state.counters["GFLOPs"] =
      benchmark::Counter(flops / 1e9, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_NativeStep)
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->ArgNames({"threads", "bf16"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Making the bf16 copies of every weight matrix, once per bf16 step.
void BM_PackBf16Products(benchmark::State& state) {
  model::NetworkWeights w = model::NetworkWeights::Random(model::ModelConfig{}, 1);
  if (!model::Bf16ProductsSupported()) {
    state.SkipWithError("this CPU has no AVX-512 BF16 (avx512_bf16)");
    return;
  }
  for (auto _ : state) {
    model::PackBf16Products(w);
    benchmark::DoNotOptimize(w.input_fc1.bf16.get());
  }
}
BENCHMARK(BM_PackBf16Products)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace lanercnn::train

namespace lanercnn::model {
namespace {
LANERCNN_REGISTER_GEMM_BENCH(8000);
}  // namespace
}  // namespace lanercnn::model

// The trainer's own heap settings, so the step is timed as lanercnn-train runs it.
int main(int argc, char** argv) {
  lanercnn::train::KeepFreedMemoryInHeap();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
