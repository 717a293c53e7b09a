// Client: the LaneRCNN API from C++ — one channel and its stubs, every call
// with a deadline, writes with the bearer token, errors with their
// google.rpc details decoded.
//
//   lanercnn::client::Client c({.target = "127.0.0.1:50051"});
//   auto r = c.Predict(request);
//   if (!r.ok()) std::cerr << r.error.ToString();   // code, message, field violations
//
// Uses only the API (proto/ and gRPC): it never links the model.
#ifndef LANERCNN_CLIENT_CLIENT_H_
#define LANERCNN_CLIENT_CLIENT_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "google/rpc/error_details.pb.h"
#include "google/rpc/status.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/channel.h"
#include "grpcpp/client_context.h"
#include "lanercnn/v1/admin.grpc.pb.h"
#include "lanercnn/v1/forecaster.grpc.pb.h"
#include "lanercnn/v1/map_service.grpc.pb.h"

namespace lanercnn::client {

struct ClientOptions {
  std::string target = "127.0.0.1:50051";  // host:port (any gRPC target).
  double timeout_seconds = 10.0;           // Deadline of every call.
  std::string token;                       // Bearer token for writes (empty: none).
  bool tls = false;                        // TLS with the system roots or tls_ca_file.
  std::string tls_ca_file;                 // PEM roots (implies tls).
  std::string tls_server_name;             // Override of the name checked in the certificate.
  std::string tls_cert_file;               // Client certificate (mutual TLS).
  std::string tls_key_file;
  int max_receive_message_bytes = 64 << 20;
  // Attempts of a call that changes nothing (Predict and the reads) when a
  // replica answers UNAVAILABLE (draining, restarting), with 0.1-1 s backoff;
  // 1 turns retries off. Writes are never retried.
  int max_attempts = 3;
};

// The channel's gRPC service config: round_robin over every address the
// target resolves to (a headless Kubernetes service gives one per replica),
// and, with max_attempts > 1, retries on UNAVAILABLE for the calls that
// change nothing. Writes are not retried: an IngestMap whose answer was lost
// may have landed.
std::string ServiceConfigJson(int max_attempts);

// "INVALID_ARGUMENT" for grpc::StatusCode::INVALID_ARGUMENT ("UNKNOWN" when out of range).
const char* StatusCodeName(grpc::StatusCode code);

// A failed call: the status code, message and decoded details.
struct RpcError {
  grpc::StatusCode code = grpc::StatusCode::OK;
  std::string message;
  google::rpc::Status details;  // From grpc-status-details-bin (or a stream tick).

  bool ok() const { return code == grpc::StatusCode::OK; }
  // ErrorInfo.reason ("ERROR_REASON_MAP_NOT_FOUND"), empty when absent.
  std::string reason() const;
  // ErrorInfo.metadata value of `key` ("held_versions" of a
  // MAP_VERSION_UNAVAILABLE), empty when absent.
  std::string metadata(const std::string& key) const;
  std::vector<google::rpc::BadRequest::FieldViolation> field_violations() const;
  std::optional<google::rpc::QuotaFailure> quota_failure() const;
  std::optional<double> retry_delay_seconds() const;
  // "INVALID_ARGUMENT: 1 invalid field ...\n  actors[0].states[1].x: actor 'a': x is NaN".
  std::string ToString() const;

  static RpcError FromGrpc(const grpc::Status& status);
  static RpcError FromRpcStatus(const google::rpc::Status& status);
};

template <typename T>
struct Result {
  T value{};
  RpcError error;
  bool ok() const { return error.ok(); }
};

enum class Health { kUnknown, kServing, kNotServing, kServiceUnknown };
const char* HealthName(Health h);

class Client {
 public:
  explicit Client(ClientOptions options);
  // On an existing channel (tests, shared channels).
  Client(std::shared_ptr<grpc::Channel> channel, ClientOptions options);

  const ClientOptions& options() const { return options_; }
  std::shared_ptr<grpc::Channel> channel() const { return channel_; }

  Result<v1::PredictResponse> Predict(const v1::PredictRequest& request);
  // Sends every request in one PredictBatch call; items[i] answers
  // requests[i], each with its own status (error: the call's own status).
  Result<v1::PredictBatchResponse> PredictBatch(const std::vector<v1::PredictRequest>& requests);
  // Sends every request on one PredictStream, then half-closes; returns the
  // answers in order (error: the stream's own status).
  Result<std::vector<v1::PredictStreamResponse>> PredictStream(
      const std::vector<v1::PredictRequest>& requests);

  // Uploads `bytes` as `header.file_name` in chunks of `chunk_bytes`; fills
  // total_size and sha256 in the header unless set.
  Result<v1::IngestMapResponse> IngestMap(v1::IngestMapHeader header, const std::string& bytes,
                                          size_t chunk_bytes = 256 << 10);
  // Reads `path` (as uploaded: a .gz file is sent compressed) and ingests it;
  // the map id defaults to the file name without extensions.
  Result<v1::IngestMapResponse> IngestMapFile(const std::string& path, std::string map_id = "",
                                              v1::IngestOptions options = {});
  Result<v1::ListMapsResponse> ListMaps(int page_size = 0, const std::string& page_token = "");
  // Every map, following page tokens.
  Result<std::vector<v1::MapInfo>> ListAllMaps();
  // `version` unset: the latest.
  Result<v1::MapInfo> GetMap(const std::string& map_id,
                             std::optional<int64_t> version = std::nullopt);
  // One page of the held versions of `map_id`, newest first.
  Result<v1::ListMapVersionsResponse> ListMapVersions(const std::string& map_id,
                                                      int page_size = 0,
                                                      const std::string& page_token = "");
  // Every held version, newest first, following page tokens.
  Result<std::vector<v1::MapInfo>> ListAllMapVersions(const std::string& map_id);
  // `version` unset: every held version; set: only that one.
  Result<v1::DeleteMapResponse> DeleteMap(const std::string& map_id,
                                          std::optional<int64_t> expected_version = std::nullopt,
                                          std::optional<int64_t> version = std::nullopt);
  Result<v1::QueryLanesResponse> QueryLanes(const v1::QueryLanesRequest& request);
  // Every lane of a query, following page tokens.
  Result<std::vector<v1::Lane>> QueryAllLanes(v1::QueryLanesRequest request);

  Result<v1::ServerStatus> GetServerStatus(bool include_maps = false);
  Result<v1::ReloadModelResponse> ReloadModel(std::optional<int64_t> version = std::nullopt);

  // grpc.health.v1.Health/Check of `service` ("" = the whole server).
  Result<Health> CheckHealth(const std::string& service = "");

  // Blocks until the channel is connected or `seconds` passed.
  bool WaitForConnected(double seconds);

 private:
  void Prepare(grpc::ClientContext& context, bool write) const;

  ClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Forecaster::Stub> forecaster_;
  std::unique_ptr<v1::MapService::Stub> maps_;
  std::unique_ptr<v1::Admin::Stub> admin_;
  std::unique_ptr<grpc::health::v1::Health::Stub> health_;
};

// Reads a whole file as bytes; false when it cannot be opened.
bool ReadFileBytes(const std::string& path, std::string& out);

// Whether the TLS files named in `options` can be read (the channel itself
// would only fail at connect time with a vague handshake error); the error
// names the option and the file.
RpcError CheckOptionFiles(const ClientOptions& options);

// The map id `lanercnn-map ingest` gives a file: its name without
// directories, ".gz" and one more extension (and CommonRoad's ".cr").
std::string MapIdFromFileName(const std::string& path);

}  // namespace lanercnn::client

#endif  // LANERCNN_CLIENT_CLIENT_H_
