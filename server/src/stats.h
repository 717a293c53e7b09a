// Stats: the server's counters, for GetServerStatus, logs and /metrics.
//
// Per RPC method: calls by final status code and a latency histogram
// (seconds, fixed buckets); gauges for requests in flight, queue depth and
// open streams are read from their owners when rendering. Every update is a
// relaxed atomic increment: no lock on the hot path.
#ifndef LANERCNN_SERVER_SRC_STATS_H_
#define LANERCNN_SERVER_SRC_STATS_H_

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace lanercnn::server {

// Upper bounds of the latency buckets, seconds (Prometheus "le"); the last
// bucket is +Inf.
inline constexpr std::array<double, 14> kLatencyBuckets = {
    0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0};

class MethodStats {
 public:
  void Record(int code, double seconds);
  int64_t calls(int code) const { return by_code_[code].load(std::memory_order_relaxed); }
  int64_t total() const;
  // Cumulative bucket counts (as Prometheus wants them), size buckets + 1.
  std::vector<int64_t> CumulativeBuckets() const;
  double sum_seconds() const;
  // Per-bucket (not cumulative) counts, size buckets + 1.
  std::vector<int64_t> Buckets() const;
  // Approximate quantile from the histogram (upper bucket bound), seconds.
  double Quantile(double q) const;

 private:
  std::array<std::atomic<int64_t>, 17> by_code_{};
  std::array<std::atomic<int64_t>, kLatencyBuckets.size() + 1> buckets_{};
  std::atomic<int64_t> sum_micros_{0};
};

// Named gauges and counters owned elsewhere, read when rendering.
struct Gauge {
  std::string name;  // Prometheus metric name.
  std::string help;
  std::function<double()> read;
  bool counter = false;
};

class Stats {
 public:
  Stats();
  // The stats of `method` ("Predict", "IngestMap", ...); created on first use.
  MethodStats& Method(const std::string& method);
  // Every method, ordered by name.
  std::vector<std::pair<std::string, const MethodStats*>> Methods() const;
  void AddGauge(Gauge gauge);

  // Prometheus text exposition format 0.0.4.
  std::string RenderPrometheus() const;

  // Stage timings of successful predictions, microseconds (sums and count),
  // so the average cost of each stage shows in /metrics.
  void RecordStages(int64_t queue_us, int64_t region_us, int64_t laneroi_us, int64_t features_us,
                    int64_t network_us, int64_t decode_us);

 private:
  std::map<std::string, std::unique_ptr<MethodStats>> methods_;  // Fixed after construction.
  std::vector<Gauge> gauges_;
  std::array<std::atomic<int64_t>, 6> stage_us_{};
  std::atomic<int64_t> stage_count_{0};
};

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_STATS_H_
