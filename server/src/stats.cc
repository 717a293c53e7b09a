#include "stats.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "errors.h"

namespace lanercnn::server {

void MethodStats::Record(int code, double seconds) {
  if (code < 0 || code > 16) code = 2;
  by_code_[code].fetch_add(1, std::memory_order_relaxed);
  size_t b = 0;
  while (b < kLatencyBuckets.size() && seconds > kLatencyBuckets[b]) ++b;
  buckets_[b].fetch_add(1, std::memory_order_relaxed);
  sum_micros_.fetch_add(static_cast<int64_t>(std::llround(seconds * 1e6)),
                        std::memory_order_relaxed);
}

int64_t MethodStats::total() const {
  int64_t n = 0;
  for (const auto& c : by_code_) n += c.load(std::memory_order_relaxed);
  return n;
}

std::vector<int64_t> MethodStats::CumulativeBuckets() const {
  std::vector<int64_t> out;
  int64_t acc = 0;
  for (const auto& b : buckets_) {
    acc += b.load(std::memory_order_relaxed);
    out.push_back(acc);
  }
  return out;
}

std::vector<int64_t> MethodStats::Buckets() const {
  std::vector<int64_t> out;
  for (const auto& b : buckets_) out.push_back(b.load(std::memory_order_relaxed));
  return out;
}

double MethodStats::sum_seconds() const {
  return 1e-6 * static_cast<double>(sum_micros_.load(std::memory_order_relaxed));
}

double MethodStats::Quantile(double q) const {
  const std::vector<int64_t> c = CumulativeBuckets();
  if (c.back() == 0) return 0.0;
  const double want = q * static_cast<double>(c.back());
  for (size_t i = 0; i < c.size(); ++i) {
    if (static_cast<double>(c[i]) >= want) {
      return i < kLatencyBuckets.size() ? kLatencyBuckets[i] : INFINITY;
    }
  }
  return INFINITY;
}

Stats::Stats() {
  for (const char* m :
       {"Predict", "PredictStream", "PredictStreamTick", "PredictBatch", "PredictBatchItem",
        "IngestMap", "ListMaps", "ListMapVersions", "GetMap",
        "DeleteMap", "QueryLanes", "ReloadModel", "GetServerStatus", "Other"}) {
    methods_[m] = std::make_unique<MethodStats>();
  }
}

MethodStats& Stats::Method(const std::string& method) {
  auto it = methods_.find(method);
  return it != methods_.end() ? *it->second : *methods_.at("Other");
}

std::vector<std::pair<std::string, const MethodStats*>> Stats::Methods() const {
  std::vector<std::pair<std::string, const MethodStats*>> out;
  for (const auto& [name, m] : methods_) out.emplace_back(name, m.get());
  return out;
}

void Stats::AddGauge(Gauge gauge) { gauges_.push_back(std::move(gauge)); }

void Stats::RecordStages(int64_t queue_us, int64_t region_us, int64_t laneroi_us,
                         int64_t features_us, int64_t network_us, int64_t decode_us) {
  const int64_t v[6] = {queue_us, region_us, laneroi_us, features_us, network_us, decode_us};
  for (int i = 0; i < 6; ++i) stage_us_[i].fetch_add(v[i], std::memory_order_relaxed);
  stage_count_.fetch_add(1, std::memory_order_relaxed);
}

std::string Stats::RenderPrometheus() const {
  std::string out;
  out += "# HELP lanercnn_rpc_requests_total RPCs finished, by method and status code.\n";
  out += "# TYPE lanercnn_rpc_requests_total counter\n";
  for (const auto& [name, m] : methods_) {
    for (int code = 0; code <= 16; ++code) {
      const int64_t n = m->calls(code);
      if (n == 0) continue;
      out += absl::StrFormat("lanercnn_rpc_requests_total{method=\"%s\",code=\"%s\"} %d\n", name,
                             StatusCodeName(code), n);
    }
  }
  out += "# HELP lanercnn_rpc_latency_seconds Time from receipt to answer, by method.\n";
  out += "# TYPE lanercnn_rpc_latency_seconds histogram\n";
  for (const auto& [name, m] : methods_) {
    if (m->total() == 0) continue;
    const std::vector<int64_t> c = m->CumulativeBuckets();
    for (size_t i = 0; i < c.size(); ++i) {
      const std::string le = i < kLatencyBuckets.size() ? absl::StrFormat("%g", kLatencyBuckets[i])
                                                        : std::string("+Inf");
      out += absl::StrFormat("lanercnn_rpc_latency_seconds_bucket{method=\"%s\",le=\"%s\"} %d\n",
                             name, le, c[i]);
    }
    out += absl::StrFormat("lanercnn_rpc_latency_seconds_sum{method=\"%s\"} %.6f\n", name,
                           m->sum_seconds());
    out +=
        absl::StrFormat("lanercnn_rpc_latency_seconds_count{method=\"%s\"} %d\n", name, c.back());
  }
  static const char* const kStages[6] = {"queue",    "region_load", "lane_roi",
                                         "features", "network",     "decode"};
  out +=
      "# HELP lanercnn_predict_stage_seconds_total Time spent per pipeline stage, successful "
      "predictions.\n";
  out += "# TYPE lanercnn_predict_stage_seconds_total counter\n";
  for (int i = 0; i < 6; ++i) {
    out += absl::StrFormat("lanercnn_predict_stage_seconds_total{stage=\"%s\"} %.6f\n", kStages[i],
                           1e-6 * static_cast<double>(stage_us_[i].load()));
  }
  out += "# HELP lanercnn_predict_stage_count_total Successful predictions the stage sums cover.\n";
  out += "# TYPE lanercnn_predict_stage_count_total counter\n";
  out += absl::StrFormat("lanercnn_predict_stage_count_total %d\n", stage_count_.load());
  for (const Gauge& g : gauges_) {
    out += absl::StrFormat("# HELP %s %s\n# TYPE %s %s\n%s %.17g\n", g.name, g.help, g.name,
                           g.counter ? "counter" : "gauge", g.name, g.read());
  }
  return out;
}

}  // namespace lanercnn::server
