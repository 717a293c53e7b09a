#include "lanercnn/client/client.h"

#include <openssl/evp.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/str_format.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/security/credentials.h"

namespace lanercnn::client {

std::string ServiceConfigJson(int max_attempts) {
  std::string retry;
  if (max_attempts > 1) {
    retry = absl::StrFormat(R"(,
  "methodConfig": [{
    "name": [
      {"service": "lanercnn.v1.Forecaster", "method": "Predict"},
      {"service": "lanercnn.v1.Forecaster", "method": "PredictBatch"},
      {"service": "lanercnn.v1.MapService", "method": "ListMaps"},
      {"service": "lanercnn.v1.MapService", "method": "GetMap"},
      {"service": "lanercnn.v1.MapService", "method": "QueryLanes"},
      {"service": "lanercnn.v1.Admin", "method": "GetServerStatus"}
    ],
    "retryPolicy": {
      "maxAttempts": %d,
      "initialBackoff": "0.1s",
      "maxBackoff": "1s",
      "backoffMultiplier": 2,
      "retryableStatusCodes": ["UNAVAILABLE"]
    }
  }])",
                            std::min(max_attempts, 5));
  }
  return R"({"loadBalancingConfig": [{"round_robin": {}}])" + retry + "}";
}


namespace {

std::string Sha256Hex(const std::string& bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(bytes.data(), bytes.size(), digest, &len, EVP_sha256(), nullptr);
  std::string out;
  for (unsigned int i = 0; i < len; ++i) out += absl::StrFormat("%02x", digest[i]);
  return out;
}

RpcError LocalError(grpc::StatusCode code, std::string message) {
  RpcError e;
  e.code = code;
  e.message = std::move(message);
  return e;
}

}  // namespace

bool ReadFileBytes(const std::string& path, std::string& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::stringstream ss;
  ss << in.rdbuf();
  out = ss.str();
  return static_cast<bool>(in) || in.eof();
}

RpcError CheckOptionFiles(const ClientOptions& options) {
  const std::pair<const char*, const std::string*> files[] = {
      {"tls_ca_file", &options.tls_ca_file},
      {"tls_cert_file", &options.tls_cert_file},
      {"tls_key_file", &options.tls_key_file}};
  for (const auto& [name, path] : files) {
    std::string bytes;
    if (!path->empty() && !ReadFileBytes(*path, bytes)) {
      return LocalError(grpc::StatusCode::INVALID_ARGUMENT,
                        absl::StrFormat("%s: cannot read '%s'", name, *path));
    }
  }
  if (options.tls_cert_file.empty() != options.tls_key_file.empty()) {
    return LocalError(grpc::StatusCode::INVALID_ARGUMENT,
                      "tls_cert_file and tls_key_file go together (mutual TLS needs both)");
  }
  return RpcError{};
}

std::string RpcError::reason() const {
  for (const auto& any : details.details()) {
    google::rpc::ErrorInfo info;
    if (any.Is<google::rpc::ErrorInfo>() && any.UnpackTo(&info)) return info.reason();
  }
  return "";
}

std::string RpcError::metadata(const std::string& key) const {
  for (const auto& any : details.details()) {
    google::rpc::ErrorInfo info;
    if (any.Is<google::rpc::ErrorInfo>() && any.UnpackTo(&info)) {
      auto it = info.metadata().find(key);
      return it == info.metadata().end() ? "" : it->second;
    }
  }
  return "";
}

std::vector<google::rpc::BadRequest::FieldViolation> RpcError::field_violations() const {
  std::vector<google::rpc::BadRequest::FieldViolation> out;
  for (const auto& any : details.details()) {
    google::rpc::BadRequest bad;
    if (any.Is<google::rpc::BadRequest>() && any.UnpackTo(&bad)) {
      for (const auto& v : bad.field_violations()) out.push_back(v);
    }
  }
  return out;
}

std::optional<google::rpc::QuotaFailure> RpcError::quota_failure() const {
  for (const auto& any : details.details()) {
    google::rpc::QuotaFailure q;
    if (any.Is<google::rpc::QuotaFailure>() && any.UnpackTo(&q)) return q;
  }
  return std::nullopt;
}

std::optional<double> RpcError::retry_delay_seconds() const {
  for (const auto& any : details.details()) {
    google::rpc::RetryInfo r;
    if (any.Is<google::rpc::RetryInfo>() && any.UnpackTo(&r)) {
      return static_cast<double>(r.retry_delay().seconds()) + 1e-9 * r.retry_delay().nanos();
    }
  }
  return std::nullopt;
}

const char* StatusCodeName(grpc::StatusCode code) {
  static const char* const kNames[] = {"OK",
                                       "CANCELLED",
                                       "UNKNOWN",
                                       "INVALID_ARGUMENT",
                                       "DEADLINE_EXCEEDED",
                                       "NOT_FOUND",
                                       "ALREADY_EXISTS",
                                       "PERMISSION_DENIED",
                                       "RESOURCE_EXHAUSTED",
                                       "FAILED_PRECONDITION",
                                       "ABORTED",
                                       "OUT_OF_RANGE",
                                       "UNIMPLEMENTED",
                                       "INTERNAL",
                                       "UNAVAILABLE",
                                       "DATA_LOSS",
                                       "UNAUTHENTICATED"};
  const int c = static_cast<int>(code);
  return c >= 0 && c <= 16 ? kNames[c] : "UNKNOWN";
}

std::string RpcError::ToString() const {
  std::string out = absl::StrFormat("%s: %s", StatusCodeName(code), message);
  const std::string r = reason();
  if (!r.empty()) out += absl::StrFormat(" [%s]", r);
  for (const auto& v : field_violations()) {
    out += absl::StrFormat("\n  %s: %s", v.field(), v.description());
  }
  return out;
}

RpcError RpcError::FromGrpc(const grpc::Status& status) {
  RpcError e;
  e.code = status.error_code();
  e.message = status.error_message();
  if (!status.error_details().empty()) e.details.ParseFromString(status.error_details());
  return e;
}

RpcError RpcError::FromRpcStatus(const google::rpc::Status& status) {
  RpcError e;
  e.code = static_cast<grpc::StatusCode>(status.code());
  e.message = status.message();
  e.details = status;
  return e;
}

const char* HealthName(Health h) {
  switch (h) {
    case Health::kServing:
      return "SERVING";
    case Health::kNotServing:
      return "NOT_SERVING";
    case Health::kServiceUnknown:
      return "SERVICE_UNKNOWN";
    default:
      return "UNKNOWN";
  }
}

std::string MapIdFromFileName(const std::string& path) {
  std::string name = path.substr(path.find_last_of('/') + 1);
  auto strip = [&name](const std::string& ext) {
    if (name.size() > ext.size() && name.compare(name.size() - ext.size(), ext.size(), ext) == 0) {
      name.resize(name.size() - ext.size());
      return true;
    }
    return false;
  };
  strip(".gz");
  const size_t dot = name.find_last_of('.');
  if (dot != std::string::npos && dot > 0) name.resize(dot);
  strip(".cr");
  return name;
}

Client::Client(ClientOptions options) : options_(std::move(options)) {
  std::shared_ptr<grpc::ChannelCredentials> creds;
  if (options_.tls || !options_.tls_ca_file.empty()) {
    grpc::SslCredentialsOptions ssl;
    if (!options_.tls_ca_file.empty()) ReadFileBytes(options_.tls_ca_file, ssl.pem_root_certs);
    if (!options_.tls_cert_file.empty()) ReadFileBytes(options_.tls_cert_file, ssl.pem_cert_chain);
    if (!options_.tls_key_file.empty()) ReadFileBytes(options_.tls_key_file, ssl.pem_private_key);
    creds = grpc::SslCredentials(ssl);
  } else {
    creds = grpc::InsecureChannelCredentials();
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options_.max_receive_message_bytes);
  args.SetMaxSendMessageSize(-1);
  args.SetServiceConfigJSON(ServiceConfigJson(options_.max_attempts));
  if (!options_.tls_server_name.empty()) {
    args.SetSslTargetNameOverride(options_.tls_server_name);
  }
  channel_ = grpc::CreateCustomChannel(options_.target, creds, args);
  forecaster_ = v1::Forecaster::NewStub(channel_);
  maps_ = v1::MapService::NewStub(channel_);
  admin_ = v1::Admin::NewStub(channel_);
  health_ = grpc::health::v1::Health::NewStub(channel_);
}

Client::Client(std::shared_ptr<grpc::Channel> channel, ClientOptions options)
    : options_(std::move(options)), channel_(std::move(channel)) {
  forecaster_ = v1::Forecaster::NewStub(channel_);
  maps_ = v1::MapService::NewStub(channel_);
  admin_ = v1::Admin::NewStub(channel_);
  health_ = grpc::health::v1::Health::NewStub(channel_);
}

void Client::Prepare(grpc::ClientContext& context, bool write) const {
  context.set_deadline(
      std::chrono::system_clock::now() +
      std::chrono::microseconds(static_cast<int64_t>(options_.timeout_seconds * 1e6)));
  if (write && !options_.token.empty()) {
    context.AddMetadata("authorization", "Bearer " + options_.token);
  }
}

bool Client::WaitForConnected(double seconds) {
  return channel_->WaitForConnected(std::chrono::system_clock::now() +
                                    std::chrono::milliseconds(static_cast<int64_t>(seconds * 1e3)));
}

Result<v1::PredictResponse> Client::Predict(const v1::PredictRequest& request) {
  Result<v1::PredictResponse> r;
  grpc::ClientContext context;
  Prepare(context, false);
  r.error = RpcError::FromGrpc(forecaster_->Predict(&context, request, &r.value));
  return r;
}

Result<v1::PredictBatchResponse> Client::PredictBatch(
    const std::vector<v1::PredictRequest>& requests) {
  v1::PredictBatchRequest batch;
  batch.mutable_requests()->Reserve(static_cast<int>(requests.size()));
  for (const v1::PredictRequest& q : requests) *batch.add_requests() = q;
  Result<v1::PredictBatchResponse> r;
  grpc::ClientContext context;
  Prepare(context, false);
  r.error = RpcError::FromGrpc(forecaster_->PredictBatch(&context, batch, &r.value));
  return r;
}

Result<std::vector<v1::PredictStreamResponse>> Client::PredictStream(
    const std::vector<v1::PredictRequest>& requests) {
  Result<std::vector<v1::PredictStreamResponse>> r;
  grpc::ClientContext context;
  Prepare(context, false);
  auto stream = forecaster_->PredictStream(&context);
  // Writes and reads interleave: the server reads ahead only a few ticks.
  std::thread writer([&] {
    for (const v1::PredictRequest& q : requests) {
      if (!stream->Write(q)) break;
    }
    stream->WritesDone();
  });
  v1::PredictStreamResponse response;
  while (stream->Read(&response)) r.value.push_back(response);
  writer.join();
  r.error = RpcError::FromGrpc(stream->Finish());
  return r;
}

Result<v1::IngestMapResponse> Client::IngestMap(v1::IngestMapHeader header,
                                                const std::string& bytes, size_t chunk_bytes) {
  Result<v1::IngestMapResponse> r;
  if (!header.has_total_size()) header.set_total_size(static_cast<int64_t>(bytes.size()));
  if (header.sha256().empty()) header.set_sha256(Sha256Hex(bytes));
  grpc::ClientContext context;
  Prepare(context, true);
  auto writer = maps_->IngestMap(&context, &r.value);
  v1::IngestMapRequest message;
  *message.mutable_header() = header;
  bool ok = writer->Write(message);
  for (size_t offset = 0; ok && offset < bytes.size(); offset += chunk_bytes) {
    message.set_chunk(bytes.substr(offset, chunk_bytes));
    ok = writer->Write(message);
  }
  writer->WritesDone();
  r.error = RpcError::FromGrpc(writer->Finish());
  return r;
}

Result<v1::IngestMapResponse> Client::IngestMapFile(const std::string& path, std::string map_id,
                                                    v1::IngestOptions options) {
  std::string bytes;
  if (!ReadFileBytes(path, bytes)) {
    Result<v1::IngestMapResponse> r;
    r.error = LocalError(grpc::StatusCode::NOT_FOUND, "cannot read " + path);
    return r;
  }
  v1::IngestMapHeader header;
  header.set_map_id(map_id.empty() ? MapIdFromFileName(path) : map_id);
  header.set_file_name(path.substr(path.find_last_of('/') + 1));
  *header.mutable_options() = options;
  return IngestMap(header, bytes);
}

Result<v1::ListMapsResponse> Client::ListMaps(int page_size, const std::string& page_token) {
  Result<v1::ListMapsResponse> r;
  v1::ListMapsRequest request;
  request.set_page_size(page_size);
  request.set_page_token(page_token);
  grpc::ClientContext context;
  Prepare(context, false);
  r.error = RpcError::FromGrpc(maps_->ListMaps(&context, request, &r.value));
  return r;
}

namespace {

// Every item of a paged list, following next_page_token to the last page.
template <typename Item, typename Fetch, typename Items>
Result<std::vector<Item>> FollowPages(Fetch fetch, Items items) {
  Result<std::vector<Item>> r;
  std::string token;
  do {
    auto page = fetch(token);
    if (!page.ok()) {
      r.error = page.error;
      return r;
    }
    for (const Item& item : items(page.value)) r.value.push_back(item);
    token = page.value.next_page_token();
  } while (!token.empty());
  return r;
}

}  // namespace

Result<std::vector<v1::MapInfo>> Client::ListAllMaps() {
  return FollowPages<v1::MapInfo>(
      [this](const std::string& token) { return ListMaps(0, token); },
      [](const v1::ListMapsResponse& page) -> const auto& { return page.maps(); });
}

Result<v1::MapInfo> Client::GetMap(const std::string& map_id, std::optional<int64_t> version) {
  Result<v1::MapInfo> r;
  v1::GetMapRequest request;
  request.set_map_id(map_id);
  if (version) request.set_version(*version);
  grpc::ClientContext context;
  Prepare(context, false);
  r.error = RpcError::FromGrpc(maps_->GetMap(&context, request, &r.value));
  return r;
}

Result<v1::ListMapVersionsResponse> Client::ListMapVersions(const std::string& map_id,
                                                            int page_size,
                                                            const std::string& page_token) {
  Result<v1::ListMapVersionsResponse> r;
  v1::ListMapVersionsRequest request;
  request.set_map_id(map_id);
  request.set_page_size(page_size);
  request.set_page_token(page_token);
  grpc::ClientContext context;
  Prepare(context, false);
  r.error = RpcError::FromGrpc(maps_->ListMapVersions(&context, request, &r.value));
  return r;
}

Result<std::vector<v1::MapInfo>> Client::ListAllMapVersions(const std::string& map_id) {
  return FollowPages<v1::MapInfo>(
      [this, &map_id](const std::string& token) { return ListMapVersions(map_id, 0, token); },
      [](const v1::ListMapVersionsResponse& page) -> const auto& { return page.versions(); });
}

Result<v1::DeleteMapResponse> Client::DeleteMap(const std::string& map_id,
                                                std::optional<int64_t> expected_version,
                                                std::optional<int64_t> version) {
  Result<v1::DeleteMapResponse> r;
  v1::DeleteMapRequest request;
  request.set_map_id(map_id);
  if (expected_version) request.set_expected_version(*expected_version);
  if (version) request.set_version(*version);
  grpc::ClientContext context;
  Prepare(context, true);
  r.error = RpcError::FromGrpc(maps_->DeleteMap(&context, request, &r.value));
  return r;
}

Result<v1::QueryLanesResponse> Client::QueryLanes(const v1::QueryLanesRequest& request) {
  Result<v1::QueryLanesResponse> r;
  grpc::ClientContext context;
  Prepare(context, false);
  r.error = RpcError::FromGrpc(maps_->QueryLanes(&context, request, &r.value));
  return r;
}

Result<std::vector<v1::Lane>> Client::QueryAllLanes(v1::QueryLanesRequest request) {
  Result<std::vector<v1::Lane>> r;
  request.clear_page_token();
  while (true) {
    auto page = QueryLanes(request);
    if (!page.ok()) {
      r.error = page.error;
      return r;
    }
    for (const v1::Lane& l : page.value.lanes()) r.value.push_back(l);
    if (page.value.next_page_token().empty()) return r;
    request.set_page_token(page.value.next_page_token());
  }
}

Result<v1::ServerStatus> Client::GetServerStatus(bool include_maps) {
  Result<v1::ServerStatus> r;
  v1::GetServerStatusRequest request;
  request.set_include_maps(include_maps);
  grpc::ClientContext context;
  Prepare(context, false);
  r.error = RpcError::FromGrpc(admin_->GetServerStatus(&context, request, &r.value));
  return r;
}

Result<v1::ReloadModelResponse> Client::ReloadModel(std::optional<int64_t> version) {
  Result<v1::ReloadModelResponse> r;
  v1::ReloadModelRequest request;
  if (version) request.set_version(*version);
  grpc::ClientContext context;
  Prepare(context, true);
  r.error = RpcError::FromGrpc(admin_->ReloadModel(&context, request, &r.value));
  return r;
}

Result<Health> Client::CheckHealth(const std::string& service) {
  Result<Health> r;
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  grpc::ClientContext context;
  Prepare(context, false);
  r.error = RpcError::FromGrpc(health_->Check(&context, request, &response));
  switch (response.status()) {
    case grpc::health::v1::HealthCheckResponse::SERVING:
      r.value = Health::kServing;
      break;
    case grpc::health::v1::HealthCheckResponse::NOT_SERVING:
      r.value = Health::kNotServing;
      break;
    case grpc::health::v1::HealthCheckResponse::SERVICE_UNKNOWN:
      r.value = Health::kServiceUnknown;
      break;
    default:
      r.value = Health::kUnknown;
  }
  return r;
}

}  // namespace lanercnn::client
