#include "server.h"

#include <fstream>
#include <sstream>

#include "absl/strings/str_format.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/health_check_service_interface.h"
#include "grpcpp/security/server_credentials.h"
#include "grpcpp/server_builder.h"
#include "logging.h"

namespace lanercnn::server {
namespace {

absl::StatusOr<std::string> ReadPem(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrFormat("cannot read %s %s", what, path));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> Credentials(const TlsConfig& tls) {
  if (tls.cert_file.empty()) return grpc::InsecureServerCredentials();
  auto cert = ReadPem(tls.cert_file, "TLS certificate");
  if (!cert.ok()) return cert.status();
  auto key = ReadPem(tls.key_file, "TLS key");
  if (!key.ok()) return key.status();
  grpc::SslServerCredentialsOptions options;
  options.pem_key_cert_pairs.push_back({*key, *cert});
  if (!tls.client_ca_file.empty()) {
    auto ca = ReadPem(tls.client_ca_file, "client CA");
    if (!ca.ok()) return ca.status();
    options.pem_root_certs = *ca;
    options.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(options);
}

}  // namespace

bool SplitHostPort(const std::string& listen, std::string& host, int& port) {
  const size_t colon = listen.rfind(':');
  if (colon == std::string::npos || colon + 1 >= listen.size()) return false;
  host = listen.substr(0, colon);
  const std::string p = listen.substr(colon + 1);
  if (p.find_first_not_of("0123456789") != std::string::npos || p.size() > 5) return false;
  port = std::stoi(p);
  return port <= 65535;
}

absl::StatusOr<std::unique_ptr<Server>> Server::Start(ServerConfig config, StartOptions options) {
  if (absl::Status s = ResolveAuthToken(config); !s.ok()) return s;
  if (absl::Status s = ValidateConfig(config); !s.ok()) return s;
  std::unique_ptr<Server> server(new Server());
  int requested_port = 0;
  if (!SplitHostPort(config.listen, server->host_, requested_port)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("listen '%s': want host:port", config.listen));
  }
  // Refuse to start at all without weights: the most common mistake.
  if (config.model_repository.empty()) {
    std::ifstream probe(config.weights, std::ios::binary);
    if (!probe) {
      return absl::NotFoundError(absl::StrFormat(
          "weights file %s does not exist: train a model (see docs/model.md) or pass "
          "--weights PATH (or --model-repository DIR)",
          config.weights));
    }
  }
  auto credentials = Credentials(config.tls);
  if (!credentials.ok()) return credentials.status();

  server->core_ = std::make_unique<ServerCore>(std::move(config));
  ServerCore& core = *server->core_;
  const ServerConfig& c = core.config();
  server->forecaster_ = std::make_unique<ForecasterService>(core);
  server->maps_ = std::make_unique<MapServiceImpl>(core);
  server->admin_ = std::make_unique<AdminService>(core);

  grpc::EnableDefaultHealthCheckService(true);
  if (c.reflection) grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(c.listen, *credentials, &server->port_);
  builder.SetMaxReceiveMessageSize(static_cast<int>(c.limits.max_receive_message_bytes));
  builder.SetMaxSendMessageSize(-1);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  if (c.max_connection_age_seconds > 0) {
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_MS,
                               static_cast<int>(c.max_connection_age_seconds * 1000));
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_GRACE_MS, 30000);
  }
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);
  builder.RegisterService(server->forecaster_.get());
  builder.RegisterService(server->maps_.get());
  builder.RegisterService(server->admin_.get());
  server->grpc_ = builder.BuildAndStart();
  if (!server->grpc_ || server->port_ == 0) {
    return absl::UnavailableError(absl::StrFormat("cannot listen on %s", c.listen));
  }
  server->SetHealth(false);
  if (const std::string weak = WeakTokenWarning(c.auth_token); !weak.empty()) {
    LogEvent(LogLevel::kWarn, "weak_auth_token", LogFields().Add("warning", weak));
  }
  LogEvent(LogLevel::kInfo, "listening",
           LogFields()
               .Add("address", absl::StrFormat("%s:%d", server->host_, server->port_))
               .Add("tls", !c.tls.cert_file.empty())
               .Add("auth_required_for_writes", core.auth().token_required())
               .Add("read_only", c.read_only)
               .Add("version", ServerVersion()));

  if (!c.metrics_listen.empty()) {
    auto metrics = MetricsHttpServer::Start(c.metrics_listen,
                                            [&core] { return core.stats().RenderPrometheus(); });
    if (!metrics.ok()) {
      server->grpc_->Shutdown();
      return metrics.status();
    }
    server->metrics_ = *std::move(metrics);
    LogEvent(LogLevel::kInfo, "metrics_listening",
             LogFields().Add("port", server->metrics_->port()));
  }

  Server* raw = server.get();
  auto load = [raw, before = options.before_load] {
    if (before) before();
    absl::Status s = raw->core_->Load();
    if (s.ok() && raw->core_->state() == v1::SERVING_STATE_SERVING) raw->SetHealth(true);
    if (!s.ok())
      LogEvent(LogLevel::kError, "load_failed", LogFields().Add("error", std::string(s.message())));
    std::lock_guard<std::mutex> lock(raw->mutex_);
    raw->load_status_ = s;
    raw->cv_.notify_all();
  };
  if (options.load_in_background) {
    server->loader_ = std::thread(load);
  } else {
    load();
    if (!server->load_status_->ok()) {
      absl::Status s = *server->load_status_;
      server->Drain();
      return s;
    }
  }
  return server;
}

Server::~Server() {
  Drain();
  if (loader_.joinable()) loader_.join();
}

std::string Server::address() const {
  const std::string host =
      host_.empty() || host_ == "0.0.0.0" || host_ == "[::]" ? "127.0.0.1" : host_;
  return absl::StrFormat("%s:%d", host, port_);
}

void Server::SetHealth(bool serving) {
  if (!grpc_) return;
  grpc::HealthCheckServiceInterface* health = grpc_->GetHealthCheckService();
  if (health == nullptr) return;
  health->SetServingStatus("", serving);
  health->SetServingStatus("lanercnn.v1.Forecaster", serving);
}

absl::Status Server::WaitLoaded() {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait(lock, [this] { return load_status_.has_value(); });
  return *load_status_;
}

void Server::Drain() {
  {
    std::unique_lock<std::mutex> lock(mutex_);
    if (draining_) {
      cv_.wait(lock, [this] { return drained_; });
      return;
    }
    draining_ = true;
    if (!core_ || !grpc_) {  // Start() failed before listening.
      drained_ = true;
      cv_.notify_all();
      return;
    }
  }
  if (loader_.joinable() && std::this_thread::get_id() != loader_.get_id()) loader_.join();
  const auto started = std::chrono::steady_clock::now();
  core_->BeginDrain();
  SetHealth(false);
  LogEvent(LogLevel::kInfo, "draining",
           LogFields()
               .Add("busy_calls", core_->busy_calls.load())
               .Add("open_streams", core_->open_streams.load()));
  forecaster_->Drain();
  const auto timeout =
      std::chrono::milliseconds(static_cast<int64_t>(core_->config().drain_timeout_seconds * 1000));
  const bool idle = core_->WaitIdle(timeout);
  // Whatever still runs when the budget is spent is cancelled now, by the
  // server (and logged so), not after a grace period the budget did not give.
  if (!idle) core_->BeginForcedShutdown();
  grpc_->Shutdown(std::chrono::system_clock::now());
  core_->StopPools();
  if (metrics_) metrics_->Stop();
  LogEvent(LogLevel::kInfo, "stopped",
           LogFields()
               .Add("drained_cleanly", idle)
               .Add("drain_ms",
                    static_cast<int64_t>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                             std::chrono::steady_clock::now() - started)
                                             .count())));
  std::lock_guard<std::mutex> lock(mutex_);
  drained_ = true;
  cv_.notify_all();
}

void Server::Wait() {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait(lock, [this] { return drained_; });
}

ModelRegistry::ReloadOutcome Server::Reload() {
  if (!core_->loaded()) {
    ModelRegistry::ReloadOutcome out;
    out.error = core_->CheckAccepting();
    return out;
  }
  ModelRegistry::ReloadOutcome out = core_->models().Reload(std::nullopt);
  LogEvent(out.error.ok() ? LogLevel::kInfo : LogLevel::kError, "reload",
           LogFields()
               .Add("code", StatusCodeName(static_cast<int>(out.error.code)))
               .Add("result", out.error.ok() ? std::string("OK") : out.error.message)
               .Add("model_version", static_cast<int64_t>(out.response.model().version())));
  return out;
}

}  // namespace lanercnn::server
