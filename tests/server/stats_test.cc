// Stats: per-method counts by code, cumulative histogram, quantiles and the
// Prometheus text format.
#include "stats.h"

#include "gtest/gtest.h"

namespace lanercnn::server {
namespace {

TEST(Stats, CountsByCodeAndHistogram) {
  MethodStats m;
  m.Record(0, 0.0015);
  m.Record(0, 0.004);
  m.Record(3, 0.3);
  EXPECT_EQ(m.calls(0), 2);
  EXPECT_EQ(m.calls(3), 1);
  EXPECT_EQ(m.total(), 3);
  const auto c = m.CumulativeBuckets();
  EXPECT_EQ(c.front(), 0);  // le 0.001
  EXPECT_EQ(c[1], 1);       // le 0.002
  EXPECT_EQ(c[2], 2);       // le 0.005
  EXPECT_EQ(c.back(), 3);
  EXPECT_DOUBLE_EQ(m.Quantile(0.5), 0.005);
  EXPECT_DOUBLE_EQ(m.Quantile(1.0), 0.5);
  EXPECT_NEAR(m.sum_seconds(), 0.3055, 1e-6);
}

TEST(Stats, PrometheusText) {
  Stats s;
  s.Method("Predict").Record(0, 0.01);
  s.Method("Predict").Record(8, 0.001);
  s.Method("NoSuchMethod").Record(0, 0.01);  // Lands in "Other".
  s.AddGauge({"lanercnn_test_gauge", "A test.", [] { return 4.0; }});
  s.RecordStages(1, 2, 3, 4, 5, 6);
  const std::string text = s.RenderPrometheus();
  EXPECT_NE(text.find("lanercnn_rpc_requests_total{method=\"Predict\",code=\"OK\"} 1"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("code=\"RESOURCE_EXHAUSTED\"} 1"), std::string::npos);
  EXPECT_NE(text.find("lanercnn_rpc_latency_seconds_bucket{method=\"Predict\",le=\"+Inf\"} 2"),
            std::string::npos);
  EXPECT_NE(text.find("lanercnn_rpc_latency_seconds_count{method=\"Predict\"} 2"),
            std::string::npos);
  EXPECT_NE(text.find("method=\"Other\""), std::string::npos);
  EXPECT_NE(text.find("# TYPE lanercnn_test_gauge gauge\nlanercnn_test_gauge 4"),
            std::string::npos);
  EXPECT_NE(text.find("lanercnn_predict_stage_seconds_total{stage=\"network\"} 0.000005"),
            std::string::npos);
}

}  // namespace
}  // namespace lanercnn::server
