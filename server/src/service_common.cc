#include <vector>

#include "absl/strings/str_format.h"
#include "grpc_status.h"
#include "services.h"

namespace lanercnn::server {

std::chrono::steady_clock::time_point SteadyDeadline(
    std::chrono::system_clock::time_point deadline) {
  const auto now_sys = std::chrono::system_clock::now();
  const auto now = std::chrono::steady_clock::now();
  // gRPC reports "no deadline" as a far-future time point.
  if (deadline >= now_sys + std::chrono::hours(24 * 365)) {
    return std::chrono::steady_clock::time_point::max();
  }
  return now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(deadline - now_sys);
}

bool ByteBufferToString(const grpc::ByteBuffer& bytes, std::string& out) {
  std::vector<grpc::Slice> slices;
  if (!bytes.Dump(&slices).ok()) return false;
  out.clear();
  out.reserve(bytes.Length());
  for (const grpc::Slice& s : slices) {
    out.append(reinterpret_cast<const char*>(s.begin()), s.size());
  }
  return true;
}

RpcError MalformedMessage(const std::string& type, size_t bytes, int64_t message_index) {
  RpcError e;
  e.code = absl::StatusCode::kInvalidArgument;
  e.reason = v1::ERROR_REASON_MALFORMED_MESSAGE;
  const std::string which =
      message_index >= 0 ? absl::StrFormat("message %d of the stream", message_index)
                         : std::string("the request");
  e.message = absl::StrFormat(
      "%s (%d bytes) is not a valid %s: it is truncated, is not protobuf, or has a string field "
      "that is not UTF-8",
      which, bytes, type);
  e.metadata["message_type"] = type;
  e.metadata["bytes"] = std::to_string(bytes);
  if (message_index >= 0) e.metadata["message_index"] = std::to_string(message_index);
  return e;
}

RpcError UnaryCall::PrepareResponse(const RpcError& error) {
  if (!error.ok()) return error;
  if (!SerializeResponse(*wire_response_)) return Internal("the response could not be serialised");
  return error;
}

void FinishUnary(ServerCore& core, UnaryCall* call, const char* method,
                 std::chrono::steady_clock::time_point received, const RpcError& result,
                 LogFields fields) {
  const RpcError error = call->PrepareResponse(result);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - received).count();
  core.stats().Method(method).Record(static_cast<int>(error.code), seconds);
  fields.Add("method", method)
      .Add("code", StatusCodeName(static_cast<int>(error.code)))
      .Add("total_us", static_cast<int64_t>(seconds * 1e6));
  if (!error.ok()) fields.Add("error", error.message);
  const bool server_fault = error.code == absl::StatusCode::kInternal ||
                            error.code == absl::StatusCode::kUnknown ||
                            error.code == absl::StatusCode::kDataLoss;
  LogEvent(server_fault ? LogLevel::kError : (error.ok() ? LogLevel::kInfo : LogLevel::kWarn),
           "rpc", fields);
  call->Finish(ToGrpcStatus(error));
  core.busy_calls.fetch_sub(1);
}

}  // namespace lanercnn::server
