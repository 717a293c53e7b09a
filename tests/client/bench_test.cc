// Bench helpers: nearest-rank percentiles and the report formats (the load
// generator itself runs against a real server in tests/e2e).
#include "bench.h"

#include <nlohmann/json.hpp>

#include "gtest/gtest.h"

namespace lanercnn::client {
namespace {

TEST(Bench, Percentiles) {
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) v.push_back(i);
  EXPECT_DOUBLE_EQ(Percentile(v, 0.5), 50);
  EXPECT_DOUBLE_EQ(Percentile(v, 0.9), 90);
  EXPECT_DOUBLE_EQ(Percentile(v, 0.99), 99);
  EXPECT_DOUBLE_EQ(Percentile(v, 1.0), 100);
  EXPECT_DOUBLE_EQ(Percentile(v, 0.0), 1);
  EXPECT_DOUBLE_EQ(Percentile({}, 0.5), 0);
  EXPECT_DOUBLE_EQ(Percentile({7}, 0.99), 7);
}

TEST(Bench, Reports) {
  BenchOptions o;
  o.concurrency = 3;
  o.scenes.resize(2);
  BenchResult r;
  r.requests = 10;
  r.seconds = 2;
  r.qps = 5;
  r.p50_ms = 1.5;
  r.by_code = {{"OK", 9}, {"RESOURCE_EXHAUSTED", 1}};
  const std::string text = FormatBenchResult(o, r);
  EXPECT_NE(text.find("QPS 5.0"), std::string::npos) << text;
  EXPECT_NE(text.find("RESOURCE_EXHAUSTED=1"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(BenchResultJson(o, r));
  EXPECT_EQ(j["concurrency"], 3);
  EXPECT_EQ(j["codes"]["OK"], 9);
  EXPECT_DOUBLE_EQ(j["latency_ms"]["p50"].get<double>(), 1.5);
  EXPECT_EQ(text.find("engine p50"), std::string::npos) << "no OK answers, no server timings";
  r.engine_p50_ms = 1.0;
  r.server_total_p50_ms = 1.2;
  for (const char* stage :
       {"validation", "queue", "region_load", "lane_roi", "features", "network", "decode"}) {
    r.stage_mean_ms[stage] = 0.1;
  }
  EXPECT_NE(FormatBenchResult(o, r).find("client p50 / engine p50 1.50"), std::string::npos)
      << FormatBenchResult(o, r);
  const nlohmann::json with_server = nlohmann::json::parse(BenchResultJson(o, r));
  EXPECT_DOUBLE_EQ(with_server["server_ms"]["engine_p50"].get<double>(), 1.0);
  // No scenes: nothing is sent.
  EXPECT_EQ(RunBench(ClientOptions{}, BenchOptions{}).requests, 0);
}

}  // namespace
}  // namespace lanercnn::client
