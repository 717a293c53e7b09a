// Server: lanercnn-server as an object — the gRPC listener with the
// Forecaster, MapService and Admin services, the standard health service
// (grpc.health.v1; service "" and "lanercnn.v1.Forecaster") and reflection,
// plus the optional Prometheus endpoint.
//
// Start() listens at once (health NOT_SERVING, GetServerStatus answering
// STARTING), then loads — in the caller's thread, or in the background with
// StartOptions::load_in_background, so that health transitions are
// observable — and turns health SERVING when the store is open and the model
// loaded and warm. Drain() is the graceful shutdown (SIGTERM): health
// NOT_SERVING, new calls refused with UNAVAILABLE, open streams finish after
// answering what they read, running calls finish (up to
// drain_timeout_seconds), then the listener stops.
#ifndef LANERCNN_SERVER_SRC_SERVER_H_
#define LANERCNN_SERVER_SRC_SERVER_H_

#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "grpcpp/server.h"
#include "config.h"
#include "metrics_http.h"
#include "server_core.h"
#include "services.h"

namespace lanercnn::server {

struct StartOptions {
  bool load_in_background = false;
  // Runs (in the loading thread) before loading starts; tests use it to hold
  // the server in STARTING.
  std::function<void()> before_load;
};

class Server {
 public:
  static absl::StatusOr<std::unique_ptr<Server>> Start(ServerConfig config,
                                                       StartOptions options = {});
  ~Server();

  int port() const { return port_; }
  // "127.0.0.1:<port>" as a client would dial it.
  std::string address() const;
  int metrics_port() const { return metrics_ ? metrics_->port() : 0; }

  // Blocks until loading finished; its result.
  absl::Status WaitLoaded();

  // Graceful shutdown; idempotent. Returns when the listener has stopped.
  void Drain();
  // Blocks until Drain() completed (from another thread or a signal).
  void Wait();

  // The SIGHUP path: reload the model (highest version / the weights file).
  ModelRegistry::ReloadOutcome Reload();

  ServerCore& core() { return *core_; }

 private:
  Server() = default;
  void SetHealth(bool serving);

  std::unique_ptr<ServerCore> core_;
  std::unique_ptr<ForecasterService> forecaster_;
  std::unique_ptr<MapServiceImpl> maps_;
  std::unique_ptr<AdminService> admin_;
  std::unique_ptr<grpc::Server> grpc_;
  std::unique_ptr<MetricsHttpServer> metrics_;
  std::string host_;
  int port_ = 0;

  std::thread loader_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::optional<absl::Status> load_status_;
  bool drained_ = false;
  bool draining_ = false;
};

// Splits "host:port" (IPv6 as "[::1]:port").
bool SplitHostPort(const std::string& listen, std::string& host, int& port);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_SERVER_H_
