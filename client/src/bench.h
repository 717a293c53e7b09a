// Bench: a closed-loop load generator for Forecaster.Predict.
//
// `concurrency` threads each send one request at a time (cycling through the
// scene set, each thread starting at a different scene) for `duration`
// seconds, sharing one channel (or one channel per thread). Reported: requests
// completed, QPS, latency p50/p90/p99/max (client-side, whole call) and the
// count per status code. From the OK responses' StageTimings also the
// server's own view: p50 of its total time and of the engine's part
// (LaneRoI + features + network + decode), and the mean of every stage, so
// one run gives the serving overhead (client p50 / engine p50).
//
// With `batch` > 1 every call is one Forecaster.PredictBatch of `batch`
// consecutive scenes: requests, QPS, codes, forecasts and stages then count
// scenes (batch items), latencies are per call. `max_scenes` > 0 ends the run
// once that many scenes were sent after the warm-up (or at `duration`,
// whichever comes first), so single and batched runs can do the same work.
#ifndef LANERCNN_CLIENT_SRC_BENCH_H_
#define LANERCNN_CLIENT_SRC_BENCH_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "lanercnn/client/client.h"

namespace lanercnn::client {

struct BenchOptions {
  int concurrency = 4;
  double duration_seconds = 10.0;
  double warmup_seconds = 1.0;  // Requests in this first period are not counted.
  bool channel_per_thread = false;
  int batch = 1;           // Scenes per call; > 1: PredictBatch.
  int64_t max_scenes = 0;  // Measured scenes to send; 0: until `duration`.
  std::vector<v1::PredictRequest> scenes;
};

struct BenchResult {
  int64_t requests = 0;  // Scenes counted (after warm-up), any outcome.
  int64_t calls = 0;     // RPCs counted (== requests unless batching).
  double seconds = 0.0;  // Measured period.
  double qps = 0.0;      // Scenes per second.
  double p50_ms = 0, p90_ms = 0, p99_ms = 0, max_ms = 0, mean_ms = 0;
  std::map<std::string, int64_t> by_code;  // "OK", "RESOURCE_EXHAUSTED", ...
  int64_t forecasts = 0;                   // Actors forecast in OK responses.
  // Server-reported, OK responses only (ms).
  double server_total_p50_ms = 0, engine_p50_ms = 0;
  std::map<std::string, double> stage_mean_ms;  // "queue", "region_load", ..., "decode".
};

BenchResult RunBench(const ClientOptions& client_options, const BenchOptions& options);

// Quantile of sorted latencies (nearest rank).
double Percentile(const std::vector<double>& sorted, double q);

std::string FormatBenchResult(const BenchOptions& options, const BenchResult& result);
std::string BenchResultJson(const BenchOptions& options, const BenchResult& result);

}  // namespace lanercnn::client

#endif  // LANERCNN_CLIENT_SRC_BENCH_H_
