// BM_EigenGemm: the machine's GEMM ceiling for the network's shape (rows x
// (R+1)C times (R+1)C x C, LaneConv's fused product), in the same run as the
// benchmarks that compare against it (engine_bench, train_bench).
#ifndef LANERCNN_BENCH_GEMM_BENCH_H_
#define LANERCNN_BENCH_GEMM_BENCH_H_

#include <benchmark/benchmark.h>

#include "lanercnn/model/lane_conv.h"
#include "lanercnn/model/model_config.h"

namespace lanercnn::model {

inline void BM_EigenGemm(benchmark::State& state) {
  const ModelConfig c;
  const Eigen::Index rows = state.range(0);
  const int threads = static_cast<int>(state.range(1));
  const Eigen::Index depth = static_cast<Eigen::Index>(c.num_relations() + 1) * c.channels;
  RowMatrix a = RowMatrix::Random(rows, depth);
  RowMatrix b = RowMatrix::Random(depth, c.channels);
  RowMatrix y(rows, c.channels);
  for (auto _ : state) {
    // Eigen's own threading is off in this build: split the rows by hand,
    // one contiguous block per thread (the best case for a row split).
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int t = 0; t < threads; ++t) {
      const Eigen::Index begin = rows * t / threads, end = rows * (t + 1) / threads;
      y.middleRows(begin, end - begin).noalias() = a.middleRows(begin, end - begin) * b;
    }
    benchmark::DoNotOptimize(y.data());
  }
  const double flops = 2.0 * static_cast<double>(rows) * depth * c.channels;
  state.counters["GFLOPs"] =
      benchmark::Counter(flops / 1e9, benchmark::Counter::kIsIterationInvariantRate);
}

// Registers BM_EigenGemm over `rows` at 1 and 2 threads.
#define LANERCNN_REGISTER_GEMM_BENCH(...)                \
  BENCHMARK(::lanercnn::model::BM_EigenGemm)             \
      ->ArgsProduct({{__VA_ARGS__}, {1, 2}})             \
      ->ArgNames({"rows", "threads"})                    \
      ->Unit(benchmark::kMillisecond)                    \
      ->UseRealTime()

}  // namespace lanercnn::model

#endif  // LANERCNN_BENCH_GEMM_BENCH_H_
