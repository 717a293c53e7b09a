// MetricsHttpServer: a minimal HTTP/1.1 endpoint (Boost.Beast) serving the
// Prometheus text format at GET /metrics, and "ok" at GET /healthz (the
// process is up; readiness is the gRPC health service).
//
// One thread runs the asio loop; every connection is handled asynchronously
// with a 10 s timeout, one request per connection.
#ifndef LANERCNN_SERVER_SRC_METRICS_HTTP_H_
#define LANERCNN_SERVER_SRC_METRICS_HTTP_H_

#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace lanercnn::server {

class MetricsHttpServer {
 public:
  using Render = std::function<std::string()>;
  // `listen` is "host:port" (port 0 picks a free one).
  static absl::StatusOr<std::unique_ptr<MetricsHttpServer>> Start(const std::string& listen,
                                                                  Render render);
  ~MetricsHttpServer();
  int port() const;
  void Stop();

 private:
  struct Impl;
  explicit MetricsHttpServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_METRICS_HTTP_H_
