#include "lanercnn/server/services.h"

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

void FinishUnary(ServerCore& core, grpc::ServerUnaryReactor* reactor, const char* method,
                 std::chrono::steady_clock::time_point received, const RpcError& error,
                 LogFields fields) {
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - received).count();
  core.stats().Method(method).Record(static_cast<int>(error.code), seconds);
  fields.Add("method", method)
      .Add("code", StatusCodeName(static_cast<int>(error.code)))
      .Add("total_us", static_cast<int64_t>(seconds * 1e6));
  if (!error.ok()) fields.Add("error", error.message);
  const bool server_fault = error.code == grpc::StatusCode::INTERNAL ||
                            error.code == grpc::StatusCode::UNKNOWN ||
                            error.code == grpc::StatusCode::DATA_LOSS;
  LogEvent(server_fault ? LogLevel::kError : (error.ok() ? LogLevel::kInfo : LogLevel::kWarn),
           "rpc", fields);
  reactor->Finish(error.ToGrpcStatus());
  core.busy_calls.fetch_sub(1);
}

}  // namespace lanercnn::server
