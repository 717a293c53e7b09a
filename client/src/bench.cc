#include "bench.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "absl/strings/str_format.h"

namespace lanercnn::client {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kStages[] = {"validation", "queue",   "region_load", "lane_roi",
                                   "features",   "network", "decode"};

// The stages of one response in kStages order, ms.
std::array<double, 7> StagesMs(const v1::StageTimings& t) {
  return {t.validation_us() / 1e3, t.queue_us() / 1e3,    t.region_load_us() / 1e3,
          t.lane_roi_us() / 1e3,   t.features_us() / 1e3, t.network_us() / 1e3,
          t.decode_us() / 1e3};
}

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
  const auto measure_from =
      start + std::chrono::microseconds(static_cast<int64_t>(options.warmup_seconds * 1e6));
  const auto stop = measure_from +
                    std::chrono::microseconds(static_cast<int64_t>(options.duration_seconds * 1e6));
  std::mutex mutex;
  std::vector<double> latencies, server_totals, engine_times;
  std::array<double, 7> stage_sums{};
  std::atomic<int64_t> claimed{0};  // Measured scenes sent (max_scenes).
  std::vector<std::thread> threads;
  for (int t = 0; t < options.concurrency; ++t) {
    threads.emplace_back([&, t] {
      std::shared_ptr<Client> client =
          options.channel_per_thread ? std::make_shared<Client>(client_options) : shared;
      std::vector<double> mine, my_totals, my_engine;
      std::array<double, 7> my_stages{};
      std::map<std::string, int64_t> codes;
      int64_t forecasts = 0;
      int64_t my_scenes = 0;
      size_t next = static_cast<size_t>(t) % options.scenes.size();
      const int batch = std::max(1, options.batch);
      // Adds one OK response's numbers.
      auto count_ok = [&](const v1::PredictResponse& response) {
        forecasts += response.forecasts_size();
        const std::array<double, 7> st = StagesMs(response.timings());
        for (size_t i = 0; i < st.size(); ++i) my_stages[i] += st[i];
        my_totals.push_back(response.timings().total_us() / 1e3);
        my_engine.push_back(st[3] + st[4] + st[5] + st[6]);
      };
      while (true) {
        const auto t0 = Clock::now();
        if (t0 >= stop) break;
        const bool measured = t0 >= measure_from;
        int n = batch;
        if (measured && options.max_scenes > 0) {
          const int64_t before = claimed.fetch_add(batch);
          if (before >= options.max_scenes) break;
          n = static_cast<int>(std::min<int64_t>(batch, options.max_scenes - before));
        }
        if (options.batch <= 1) {
          auto r = client->Predict(options.scenes[next]);
          const auto t1 = Clock::now();
          next = (next + 1) % options.scenes.size();
          if (!measured) continue;
          mine.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
          ++my_scenes;
          ++codes[StatusCodeName(r.error.code)];
          if (r.ok()) count_ok(r.value);
          continue;
        }
        std::vector<v1::PredictRequest> items;
        items.reserve(static_cast<size_t>(n));
        for (int i = 0; i < n; ++i) {
          items.push_back(options.scenes[next]);
          next = (next + 1) % options.scenes.size();
        }
        auto r = client->PredictBatch(items);
        const auto t1 = Clock::now();
        if (!measured) continue;
        mine.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        my_scenes += n;
        if (!r.ok()) {
          codes[StatusCodeName(r.error.code)] += n;
          continue;
        }
        for (const v1::PredictBatchItem& item : r.value.items()) {
          const auto code = static_cast<grpc::StatusCode>(item.status().code());
          ++codes[StatusCodeName(code)];
          if (code == grpc::StatusCode::OK) count_ok(item.response());
        }
      }
      std::lock_guard<std::mutex> lock(mutex);
      latencies.insert(latencies.end(), mine.begin(), mine.end());
      server_totals.insert(server_totals.end(), my_totals.begin(), my_totals.end());
      engine_times.insert(engine_times.end(), my_engine.begin(), my_engine.end());
      for (size_t i = 0; i < stage_sums.size(); ++i) stage_sums[i] += my_stages[i];
      for (const auto& [k, v] : codes) result.by_code[k] += v;
      result.forecasts += forecasts;
      result.requests += my_scenes;
    });
  }
  for (std::thread& t : threads) t.join();
  const auto end = Clock::now();
  result.seconds = std::chrono::duration<double>(end - std::max(measure_from, start)).count();
  std::sort(latencies.begin(), latencies.end());
  result.calls = static_cast<int64_t>(latencies.size());
  result.qps = result.seconds > 0 ? static_cast<double>(result.requests) / result.seconds : 0;
  result.p50_ms = Percentile(latencies, 0.50);
  result.p90_ms = Percentile(latencies, 0.90);
  result.p99_ms = Percentile(latencies, 0.99);
  result.max_ms = latencies.empty() ? 0 : latencies.back();
  double sum = 0;
  for (double l : latencies) sum += l;
  result.mean_ms = latencies.empty() ? 0 : sum / static_cast<double>(latencies.size());
  std::sort(server_totals.begin(), server_totals.end());
  std::sort(engine_times.begin(), engine_times.end());
  result.server_total_p50_ms = Percentile(server_totals, 0.50);
  result.engine_p50_ms = Percentile(engine_times, 0.50);
  if (!engine_times.empty()) {
    for (size_t i = 0; i < stage_sums.size(); ++i) {
      result.stage_mean_ms[kStages[i]] = stage_sums[i] / static_cast<double>(engine_times.size());
    }
  }
  return result;
}

std::string FormatBenchResult(const BenchOptions& options, const BenchResult& r) {
  std::string out = absl::StrFormat(
      "bench: %d scenes, concurrency %d, batch %d, %.1f s measured (after %.1f s warm-up)\n",
      options.scenes.size(), options.concurrency, std::max(1, options.batch), r.seconds,
      options.warmup_seconds);
  out += absl::StrFormat("requests %d (calls %d)   QPS %.1f   forecasts/s %.1f\n", r.requests,
                         r.calls, r.qps,
                         r.seconds > 0 ? static_cast<double>(r.forecasts) / r.seconds : 0.0);
  out += absl::StrFormat("latency ms: p50 %.2f  p90 %.2f  p99 %.2f  max %.2f  mean %.2f\n",
                         r.p50_ms, r.p90_ms, r.p99_ms, r.max_ms, r.mean_ms);
  out += "codes:";
  for (const auto& [code, n] : r.by_code) out += absl::StrFormat(" %s=%d", code, n);
  out += "\n";
  if (!r.stage_mean_ms.empty()) {
    out += absl::StrFormat(
        "server ms: total p50 %.2f  engine p50 %.2f  (client p50 / engine p50 %.2f)\n",
        r.server_total_p50_ms, r.engine_p50_ms,
        r.engine_p50_ms > 0 ? r.p50_ms / r.engine_p50_ms : 0.0);
    out += "stage means ms:";
    for (const char* stage : kStages) {
      out += absl::StrFormat(" %s %.2f", stage, r.stage_mean_ms.at(stage));
    }
    out += "\n";
  }
  return out;
}

std::string BenchResultJson(const BenchOptions& options, const BenchResult& r) {
  nlohmann::json j = {{"scenes", options.scenes.size()},
                      {"concurrency", options.concurrency},
                      {"batch", std::max(1, options.batch)},
                      {"calls", r.calls},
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
                      {"codes", r.by_code},
                      {"server_ms",
                       {{"total_p50", r.server_total_p50_ms},
                        {"engine_p50", r.engine_p50_ms},
                        {"stage_means", r.stage_mean_ms}}}};
  return j.dump(2) + "\n";
}

}  // namespace lanercnn::client
