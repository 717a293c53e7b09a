#include "server_flags.h"

#include <CLI/CLI.hpp>
#include <optional>

#include "absl/strings/str_format.h"
#include "server_core.h"

namespace lanercnn::server {

CommandLine ParseServerCommandLine(int argc, const char* const* argv, const char* env_token) {
  CommandLine out;
  CLI::App app("lanercnn-server: the LaneRCNN motion-forecasting gRPC server", "lanercnn-server");
  std::string config_file;
  std::optional<std::string> listen, store, weights, repository, token_file, tls_cert, tls_key,
      tls_ca, metrics, log_level, log_format;
  std::optional<int> workers, engine_threads, max_actors, max_states, max_queue, keep_versions;
  std::optional<int64_t> cache_bytes, max_message;
  std::optional<double> drain, refresh;
  bool read_only = false, no_reflection = false, version = false;
  app.add_option("--config", config_file, "JSON config file (docs/server.md lists its keys)");
  app.add_option("--listen", listen, "host:port to listen on [127.0.0.1:50051]");
  app.add_option("--store", store, "SQLite map store [maps.db]");
  app.add_flag("--read-only", read_only, "open the store read-only and refuse writes");
  app.add_option("--weights", weights,
                 "model weights (.safetensors) [models/lanercnn_interaction.safetensors]");
  app.add_option("--model-repository", repository,
                 "directory of numbered model versions (1/, 2/, ...), replaces --weights");
  app.add_option("--workers", workers, "predict worker threads [one per core]");
  app.add_option("--engine-threads", engine_threads,
                 "OpenMP threads per request [max(1, cores / workers)]");
  app.add_option("--region-cache-bytes", cache_bytes, "memory for cached map regions [256 MiB]");
  app.add_option("--map-refresh-seconds", refresh,
                 "re-read map versions at most this often (0: every request) [0]");
  app.add_option("--keep-map-versions", keep_versions,
                 "versions of each map id the store holds; ingests prune older ones [3]");
  app.add_option("--auth-token-file", token_file,
                 "file holding the bearer token that map writes and reloads need");
  app.add_option("--tls-cert", tls_cert, "PEM certificate chain (enables TLS)");
  app.add_option("--tls-key", tls_key, "PEM private key");
  app.add_option("--tls-client-ca", tls_ca, "PEM CA: require client certificates it signed");
  app.add_option("--metrics-listen", metrics, "host:port of the Prometheus /metrics endpoint");
  app.add_option("--max-actors", max_actors, "limit: actors per request [512]");
  app.add_option("--max-states", max_states, "limit: states per actor [100]");
  app.add_option("--max-message-bytes", max_message, "limit: received message size [8 MiB]");
  app.add_option("--max-queue", max_queue, "limit: requests waiting for a worker [64]");
  app.add_option("--drain-seconds", drain, "how long SIGTERM waits for running calls [30]");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off [info]");
  app.add_option("--log-format", log_format, "text or json [text]");
  app.add_flag("--no-reflection", no_reflection, "do not offer gRPC server reflection");
  app.add_flag("--version", version, "print the version and exit");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    out.exit_now = true;
    out.message = app.help();
    return out;
  } catch (const CLI::ParseError& e) {
    out.exit_now = true;
    out.exit_code = 2;
    out.message = absl::StrFormat("lanercnn-server: %s\n", e.what());
    return out;
  }
  if (version) {
    out.exit_now = true;
    out.message = "lanercnn-server " + ServerVersion() + "\n";
    return out;
  }
  ServerConfig& c = out.config;
  if (!config_file.empty()) {
    if (absl::Status s = LoadConfigFile(config_file, c); !s.ok()) {
      out.exit_now = true;
      out.exit_code = 2;
      out.message = absl::StrFormat("lanercnn-server: %s\n", s.message());
      return out;
    }
  }
  if (listen) c.listen = *listen;
  if (store) c.store = *store;
  if (read_only) c.read_only = true;
  if (weights) c.weights = *weights;
  if (repository) c.model_repository = *repository;
  if (workers) c.workers = *workers;
  if (engine_threads) c.engine_threads = *engine_threads;
  if (cache_bytes) c.region_cache_bytes = *cache_bytes;
  if (refresh) c.map_refresh_interval_seconds = *refresh;
  if (keep_versions) c.keep_map_versions = *keep_versions;
  if (token_file) c.auth_token_file = *token_file;
  if (tls_cert) c.tls.cert_file = *tls_cert;
  if (tls_key) c.tls.key_file = *tls_key;
  if (tls_ca) c.tls.client_ca_file = *tls_ca;
  if (metrics) c.metrics_listen = *metrics;
  if (max_actors) c.limits.max_actors_per_request = *max_actors;
  if (max_states) c.limits.max_states_per_actor = *max_states;
  if (max_message) c.limits.max_receive_message_bytes = *max_message;
  if (max_queue) c.limits.max_queue_depth = *max_queue;
  if (drain) c.drain_timeout_seconds = *drain;
  if (log_level) c.log_level = *log_level;
  if (log_format) c.log_format = *log_format;
  if (no_reflection) c.reflection = false;
  if (env_token != nullptr && *env_token != '\0' && c.auth_token_file.empty()) {
    c.auth_token = env_token;
  }
  if (absl::Status s = ValidateConfig(c); !s.ok()) {
    out.exit_now = true;
    out.exit_code = 2;
    out.message = absl::StrFormat("lanercnn-server: %s\n", s.message());
  }
  return out;
}

}  // namespace lanercnn::server
