// ServerConfig: everything lanercnn-server can be told, with its defaults.
//
// A config is built in three layers: the defaults below, then a JSON config
// file (ParseConfigJson; keys are the field names, nested objects for
// "limits", "forecast_policy" and "tls"; unknown keys are an error so a typo
// is never silently ignored), then command-line flags (server_flags.h).
// ValidateConfig checks the result once, naming the offending key.
// docs/server.md lists every key.
#ifndef LANERCNN_SERVER_SRC_CONFIG_H_
#define LANERCNN_SERVER_SRC_CONFIG_H_

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "lanercnn/v1/admin.pb.h"
#include "lanercnn/v1/common.pb.h"

namespace lanercnn::server {

// The limits the server enforces (admin.proto ServerLimits; same names).
struct ServerLimits {
  int max_actors_per_request = 512;
  int max_states_per_actor = 100;
  int64_t max_receive_message_bytes = 8 << 20;
  int max_queue_depth = 64;
  int max_predict_streams = 64;
  int max_pending_stream_ticks = 4;
  int default_num_modes = 6;
  int64_t max_map_bytes = int64_t{512} << 20;
  int max_query_results = 10000;
  double max_query_radius = 2000.0;
  int max_list_page_size = 1000;
  // A state farther than this outside the map's bounding box is
  // INVALID_ARGUMENT: the scene is on another map or in another frame.
  double max_distance_from_map = 1000.0;
  // One PredictBatch: requests, and actors over all of them. The actor sum
  // bounds a batch's work the way max_actors_per_request bounds a Predict's.
  int max_batch_items = 256;
  int max_batch_actors = 8192;
};

// Which repository versions are served side by side (TF Serving's
// model_version_policy): the `latest` N versions, or exactly the `specific`
// ones (when non-empty, `latest` is ignored). Default: the latest one.
struct ModelVersionPolicy {
  int latest = 1;
  std::vector<int64_t> specific;
};

// The model label that answers on the maps whose id matches a pattern
// (admin.proto MapModelRule): requests that pin no model are answered by the
// first matching rule's label, so one server can serve an intersection model
// on intersections and a highway model on highways.
struct MapModelRule {
  std::string maps;   // fnmatch(3) pattern on map_id: `*`, `?`, `[...]`.
  std::string label;  // One of model_labels.
};

// The first rule whose pattern matches `map_id`, or null.
const MapModelRule* MatchMapModel(const std::vector<MapModelRule>& rules, std::string_view map_id);

// An actor type forecast off the lane graph, and by which kinematic model.
struct KinematicForecast {
  v1::ActorType type = v1::ACTOR_TYPE_UNSPECIFIED;
  v1::ForecastMethod method = v1::FORECAST_METHOD_CONSTANT_VELOCITY;
};

// Which actors are forecast (admin.proto ForecastPolicy; same names).
struct ForecastPolicy {
  // By the network.
  std::vector<v1::ActorType> forecast_actor_types = {v1::ACTOR_TYPE_VEHICLE, v1::ACTOR_TYPE_BUS,
                                                     v1::ACTOR_TYPE_TRUCK};
  // Kinematically (a type also in forecast_actor_types goes to the network).
  // The defaults are the forecasters that measured best on the shared val
  // splits per type (docs/server.md, "Forecast policy"): for pedestrians and
  // cyclists the multi-modal one, whose likeliest mode is constant velocity.
  std::vector<KinematicForecast> kinematic_forecasts = {
      {v1::ACTOR_TYPE_PEDESTRIAN, v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL},
      {v1::ACTOR_TYPE_CYCLIST, v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL},
      {v1::ACTOR_TYPE_MOTORCYCLIST, v1::FORECAST_METHOD_CTRV}};
  int min_history_states = 2;
  int max_state_age_ms = 150;
  bool skip_stationary = false;
  double stationary_max_displacement = 0.5;
  double max_lane_distance = 10.0;
  int min_lane_roi_segments = 6;
};

struct TlsConfig {
  std::string cert_file;       // PEM certificate chain; set with key_file to enable TLS.
  std::string key_file;        // PEM private key.
  std::string client_ca_file;  // Optional: require client certificates signed by this CA.
};

struct ServerConfig {
  std::string listen = "127.0.0.1:50051";  // host:port; port 0 picks a free one.
  std::string store = "maps.db";           // SQLite map store.
  bool read_only = false;                  // Refuse writes; open the store read-only.
  std::string weights = "models/lanercnn_interaction.safetensors";
  // Numbered version directories (1/, 2/, ...) each with one *.safetensors
  // file. When set it replaces `weights`: the highest version is loaded.
  std::string model_repository;
  ModelVersionPolicy model_version_policy;
  // Label -> served version (e.g. {"stable": 3, "canary": 4}); "stable", when
  // present, is the default model.
  std::map<std::string, int64_t> model_labels;
  // Per-map model choice, first match wins; every label must be one of
  // model_labels.
  std::vector<MapModelRule> map_models;
  int workers = 0;         // Predict worker threads; 0: one per core.
  int engine_threads = 0;  // OpenMP threads per request; 0: max(1, cores / workers).
  int map_workers = 2;     // Threads for MapService and Admin work.
  int64_t region_cache_bytes = int64_t{256} << 20;
  double region_tile_m = 50.0;                // Region boxes are snapped outward to this grid.
  double map_refresh_interval_seconds = 0.0;  // 0: ask the store on every request.
  // Versions of each map id the store holds; each ingest prunes the older
  // ones (1: only the latest). Requests may pin any held version.
  int keep_map_versions = 3;
  std::string auth_token;       // Bearer token for writes; never put in a config file.
  std::string auth_token_file;  // File whose first line is the token.
  TlsConfig tls;
  std::string metrics_listen;  // host:port of the Prometheus /metrics endpoint; empty: off.
  double drain_timeout_seconds = 30.0;
  // Connections are closed (GOAWAY, then 30 s of grace for running calls)
  // after this long, so clients reconnect and spread over replicas an
  // autoscaler added; 0 keeps them open.
  double max_connection_age_seconds = 300.0;
  std::string log_level = "info";   // trace, debug, info, warn, error, off.
  std::string log_format = "text";  // text or json (one object per line).
  bool reflection = true;
  ServerLimits limits;
  ForecastPolicy forecast_policy;
};

// Applies the keys of a JSON object to `config` (keys absent keep their
// values). InvalidArgument names the key: "limits.max_actors_per_request:
// expected an integer".
absl::Status ParseConfigJson(std::string_view json, ServerConfig& config);
absl::Status LoadConfigFile(const std::string& path, ServerConfig& config);

// Range and consistency checks, naming the key.
absl::Status ValidateConfig(const ServerConfig& config);

// Reads auth_token_file into auth_token when set (first line, trimmed).
absl::Status ResolveAuthToken(ServerConfig& config);

// Tokens shorter than this are accepted (a test may want "t") but logged as
// weak at startup: a guessable token protects nothing.
inline constexpr size_t kMinStrongTokenBytes = 16;
// The startup warning for a weak token, or "" when there is none (or the
// token is strong).
std::string WeakTokenWarning(const std::string& token);

// Effective worker and engine thread counts for a machine with `cores` cores.
struct ThreadPlan {
  int workers = 1;
  int engine_threads = 1;
};
ThreadPlan PlanThreads(const ServerConfig& config, int cores);

// The cores this process may use: hardware_concurrency(), lowered to the
// CPU quota of its cgroup (a container's `resources.limits.cpu`) when one is
// set — cgroup v2 `cpu.max`, else v1 `cpu.cfs_quota_us` / `cpu.cfs_period_us`
// — rounded up, at least 1. `cgroup_root` is /sys/fs/cgroup outside tests.
int UsableCores(const std::string& cgroup_root = "/sys/fs/cgroup");
// The quota in cores from those files' contents (v2 when `cpu_max` is set),
// or nullopt when there is none ("max", -1, missing or malformed).
std::optional<double> CgroupCpuQuota(const std::optional<std::string>& cpu_max,
                                     const std::optional<std::string>& cfs_quota_us,
                                     const std::optional<std::string>& cfs_period_us);

// ActorType names as in the proto ("ACTOR_TYPE_VEHICLE"), also accepted
// without the prefix in any case ("vehicle").
absl::Status ParseActorType(std::string_view name, v1::ActorType& out);
// The kinematic forecasters by name: "constant_velocity", "ctrv" or
// "kinematic_multimodal" (also "FORECAST_METHOD_CTRV"), any case.
absl::Status ParseForecastMethod(std::string_view name, v1::ForecastMethod& out);

// A model label (config model_labels, PredictRequest.model_label): 1 to 64
// characters of [a-z0-9_-].
bool IsValidModelLabel(std::string_view label);

v1::ServerLimits ToProto(const ServerLimits& limits);
v1::ForecastPolicy ToProto(const ForecastPolicy& policy);
v1::MapModelRule ToProto(const MapModelRule& rule);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_CONFIG_H_
