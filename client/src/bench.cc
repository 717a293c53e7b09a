#include "lanercnn/client/bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"

namespace lanercnn::client {
namespace {

using Clock = std::chrono::steady_clock;

}  // namespace

double Percentile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0.0;
  const auto rank = static_cast<size_t>(std::ceil(q * static_cast<double>(sorted.size())));
  return sorted[std::min(sorted.size() - 1, rank == 0 ? 0 : rank - 1)];
}

BenchResult RunBench(const ClientOptions& client_options, const BenchOptions& options) {
  BenchResult result;
  if (options.scenes.empty() || options.concurrency < 1) return result;
  auto shared = std::make_shared<Client>(client_options);
  const auto start = Clock::now();
  const auto measure_from = start + std::chrono::microseconds(
                                        static_cast<int64_t>(options.warmup_seconds * 1e6));
  const auto stop = measure_from + std::chrono::microseconds(
                                       static_cast<int64_t>(options.duration_seconds * 1e6));
  std::mutex mutex;
  std::vector<double> latencies;
  std::vector<std::thread> threads;
  for (int t = 0; t < options.concurrency; ++t) {
    threads.emplace_back([&, t] {
      std::shared_ptr<Client> client =
          options.channel_per_thread ? std::make_shared<Client>(client_options) : shared;
      std::vector<double> mine;
      std::map<std::string, int64_t> codes;
      int64_t forecasts = 0;
      size_t next = static_cast<size_t>(t) % options.scenes.size();
      while (true) {
        const auto t0 = Clock::now();
        if (t0 >= stop) break;
        auto r = client->Predict(options.scenes[next]);
        const auto t1 = Clock::now();
        next = (next + 1) % options.scenes.size();
        if (t0 < measure_from) continue;
        mine.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        ++codes[StatusCodeName(r.error.code)];
        if (r.ok()) forecasts += r.value.forecasts_size();
      }
      std::lock_guard<std::mutex> lock(mutex);
      latencies.insert(latencies.end(), mine.begin(), mine.end());
      for (const auto& [k, v] : codes) result.by_code[k] += v;
      result.forecasts += forecasts;
    });
  }
  for (std::thread& t : threads) t.join();
  const auto end = Clock::now();
  result.seconds = std::chrono::duration<double>(end - std::max(measure_from, start)).count();
  std::sort(latencies.begin(), latencies.end());
  result.requests = static_cast<int64_t>(latencies.size());
  result.qps = result.seconds > 0 ? static_cast<double>(result.requests) / result.seconds : 0;
  result.p50_ms = Percentile(latencies, 0.50);
  result.p90_ms = Percentile(latencies, 0.90);
  result.p99_ms = Percentile(latencies, 0.99);
  result.max_ms = latencies.empty() ? 0 : latencies.back();
  double sum = 0;
  for (double l : latencies) sum += l;
  result.mean_ms = latencies.empty() ? 0 : sum / static_cast<double>(latencies.size());
  return result;
}

std::string FormatBenchResult(const BenchOptions& options, const BenchResult& r) {
  std::string out = absl::StrFormat(
      "bench: %d scenes, concurrency %d, %.1f s measured (after %.1f s warm-up)\n",
      options.scenes.size(), options.concurrency, r.seconds, options.warmup_seconds);
  out += absl::StrFormat("requests %d   QPS %.1f   forecasts/s %.1f\n", r.requests, r.qps,
                         r.seconds > 0 ? static_cast<double>(r.forecasts) / r.seconds : 0.0);
  out += absl::StrFormat("latency ms: p50 %.2f  p90 %.2f  p99 %.2f  max %.2f  mean %.2f\n",
                         r.p50_ms, r.p90_ms, r.p99_ms, r.max_ms, r.mean_ms);
  out += "codes:";
  for (const auto& [code, n] : r.by_code) out += absl::StrFormat(" %s=%d", code, n);
  out += "\n";
  return out;
}

std::string BenchResultJson(const BenchOptions& options, const BenchResult& r) {
  nlohmann::json j = {{"scenes", options.scenes.size()},
                      {"concurrency", options.concurrency},
                      {"seconds", r.seconds},
                      {"requests", r.requests},
                      {"qps", r.qps},
                      {"forecasts", r.forecasts},
                      {"latency_ms",
                       {{"p50", r.p50_ms},
                        {"p90", r.p90_ms},
                        {"p99", r.p99_ms},
                        {"max", r.max_ms},
                        {"mean", r.mean_ms}}},
                      {"codes", r.by_code}};
  return j.dump(2) + "\n";
}

}  // namespace lanercnn::client
