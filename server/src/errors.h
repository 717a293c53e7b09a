// RpcError: one failed call as the API's error model describes it
// (proto/lanercnn/v1/errors.proto): a canonical code, a message, and the
// google.rpc.Status details — always an ErrorInfo with the ErrorReason and
// domain "lanercnn.v1", plus BadRequest field violations, a QuotaFailure, a
// ResourceInfo or a RetryInfo where the code calls for them.
//
// Inside the server every failure is an RpcError (or an absl::Status turned
// into one by FromAbsl), with absl's canonical codes and no gRPC types; only
// the RPC edge turns it into a grpc::Status (grpc_status.h: unary calls,
// trailer `grpc-status-details-bin`) or a google.rpc.Status (PredictStream
// ticks, inline).
#ifndef LANERCNN_SERVER_SRC_ERRORS_H_
#define LANERCNN_SERVER_SRC_ERRORS_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "google/rpc/status.pb.h"
#include "lanercnn/v1/errors.pb.h"

namespace lanercnn::server {

inline constexpr char kErrorDomain[] = "lanercnn.v1";

// At most this many field violations are listed in one BadRequest; the
// message says how many more there were.
inline constexpr int kMaxFieldViolations = 100;

// A failed call's message and details travel in gRPC trailers, which clients
// refuse beyond 8 KiB (the message percent-encoded, the details base64). So
// the message is cut at kMaxErrorMessageBytes, every echoed string (field,
// description, metadata value, resource name) at kMaxEchoedFieldBytes with
// its control bytes escaped, and the BadRequest lists violations while it
// stays under kMaxViolationBytes, counting the rest in
// ErrorInfo.metadata.omitted_violations. All of it together stays under
// 6 KiB on the wire.
inline constexpr size_t kMaxErrorMessageBytes = 512;
inline constexpr size_t kMaxEchoedFieldBytes = 200;
inline constexpr size_t kMaxViolationBytes = 1536;

struct FieldViolation {
  std::string field;  // Path from the request root: "actors[3].states[7].x".
  std::string
      description;  // Starts with the actor ("actor 'veh-17': x is NaN") where there is one.
};

struct RpcError {
  absl::StatusCode code = absl::StatusCode::kOk;  // The canonical code (gRPC's numbering).
  std::string message;
  v1::ErrorReason reason = v1::ERROR_REASON_UNSPECIFIED;
  std::map<std::string, std::string> metadata;  // ErrorInfo.metadata.
  std::vector<FieldViolation> violations;       // BadRequest.
  int64_t omitted_violations = 0;               // Found but not listed.
  std::string quota_subject;                    // QuotaFailure: the ServerLimits field.
  std::string quota_description;
  std::string resource_type;  // ResourceInfo (NOT_FOUND).
  std::string resource_name;
  double retry_delay_seconds = -1;  // RetryInfo when >= 0.

  bool ok() const { return code == absl::StatusCode::kOk; }

  // Adds a violation, counting (not listing) those beyond kMaxFieldViolations.
  void AddViolation(std::string field, std::string description);

  // The error as google.rpc.Status with its details (bounded as above); the
  // RPC edge sends it as a grpc::Status (grpc_status.h) or inline.
  google::rpc::Status ToRpcStatus() const;
};

// Constructors for the common cases.
RpcError InvalidArgument(std::vector<FieldViolation> violations);
RpcError InvalidField(std::string field, std::string description);
RpcError LimitExceeded(std::string limit, int64_t limit_value, int64_t value, std::string field,
                       std::string description);
RpcError MapNotFound(const std::string& map_id);
RpcError Unavailable(v1::ErrorReason reason, std::string message, double retry_seconds);
RpcError QueueFull(int64_t queue_depth);
// `stage` is the stage's name as logs and StageTimings call it ("queue",
// "region_load", "network", "response", "commit"); `before` says in words
// what the deadline passed before ("running the model").
RpcError DeadlineExceeded(std::string stage, std::string before);
RpcError Cancelled();
// The server cancelled the call: its drain budget ran out during shutdown.
RpcError CancelledByShutdown();
RpcError Internal(std::string message);
RpcError Unauthenticated(std::string message);
RpcError ReadOnly();

// An absl::Status from a lower module as an RpcError with `reason` (used when
// the status carries no more structure than its code and message).
RpcError FromAbsl(const absl::Status& status,
                  v1::ErrorReason reason = v1::ERROR_REASON_UNSPECIFIED);

// The `ErrorReason` value's full name ("ERROR_REASON_MAP_NOT_FOUND").
std::string ReasonName(v1::ErrorReason reason);

// Name of a canonical code ("INVALID_ARGUMENT"), "UNKNOWN" outside 0..16.
std::string StatusCodeName(int code);
inline std::string StatusCodeName(absl::StatusCode code) {
  return StatusCodeName(static_cast<int>(code));
}

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_ERRORS_H_
