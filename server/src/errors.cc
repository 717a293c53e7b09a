#include "errors.h"

#include <cmath>
#include <utility>

#include "absl/strings/str_format.h"
#include "google/protobuf/any.pb.h"
#include "google/rpc/error_details.pb.h"
#include "lanercnn/base/text.h"

namespace lanercnn::server {

void RpcError::AddViolation(std::string field, std::string description) {
  if (static_cast<int>(violations.size()) >= kMaxFieldViolations) {
    ++omitted_violations;
    return;
  }
  violations.push_back({std::move(field), std::move(description)});
}

google::rpc::Status RpcError::ToRpcStatus() const {
  google::rpc::Status status;
  status.set_code(static_cast<int>(code));
  status.set_message(base::EchoSafe(message, kMaxErrorMessageBytes));
  if (code == absl::StatusCode::kOk) return status;
  google::rpc::ErrorInfo info;
  info.set_reason(ReasonName(reason));
  info.set_domain(kErrorDomain);
  for (const auto& [k, v] : metadata) {
    (*info.mutable_metadata())[k] = base::EchoSafe(v, kMaxEchoedFieldBytes);
  }
  if (!violations.empty()) {
    // Violations are listed while they fit the byte budget; the rest are
    // counted in ErrorInfo.metadata.omitted_violations.
    google::rpc::BadRequest bad;
    int64_t omitted = omitted_violations;
    for (const FieldViolation& v : violations) {
      google::rpc::BadRequest::FieldViolation fv;
      fv.set_field(base::EchoSafe(v.field, kMaxEchoedFieldBytes));
      fv.set_description(base::EchoSafe(v.description, kMaxEchoedFieldBytes));
      if (bad.ByteSizeLong() + fv.ByteSizeLong() + 4 > kMaxViolationBytes) {
        ++omitted;
        continue;
      }
      *bad.add_field_violations() = std::move(fv);
    }
    if (omitted > 0) (*info.mutable_metadata())["omitted_violations"] = std::to_string(omitted);
    status.add_details()->PackFrom(bad);
  }
  if (!quota_subject.empty()) {
    google::rpc::QuotaFailure quota;
    auto* v = quota.add_violations();
    v->set_subject(quota_subject);
    v->set_description(base::EchoSafe(quota_description, kMaxEchoedFieldBytes));
    status.add_details()->PackFrom(quota);
  }
  if (!resource_type.empty()) {
    google::rpc::ResourceInfo resource;
    resource.set_resource_type(resource_type);
    resource.set_resource_name(base::EchoSafe(resource_name, kMaxEchoedFieldBytes));
    resource.set_description(status.message());
    status.add_details()->PackFrom(resource);
  }
  if (retry_delay_seconds >= 0) {
    google::rpc::RetryInfo retry;
    const double whole = std::floor(retry_delay_seconds);
    retry.mutable_retry_delay()->set_seconds(static_cast<int64_t>(whole));
    retry.mutable_retry_delay()->set_nanos(
        static_cast<int32_t>((retry_delay_seconds - whole) * 1e9));
    status.add_details()->PackFrom(retry);
  }
  status.add_details()->PackFrom(info);
  return status;
}

RpcError InvalidArgument(std::vector<FieldViolation> violations) {
  RpcError e;
  e.code = absl::StatusCode::kInvalidArgument;
  e.reason = v1::ERROR_REASON_INVALID_FIELD;
  for (FieldViolation& v : violations) e.AddViolation(std::move(v.field), std::move(v.description));
  const size_t n = e.violations.size() + static_cast<size_t>(e.omitted_violations);
  if (n == 1) {
    e.message =
        absl::StrFormat("invalid field %s: %s", e.violations[0].field, e.violations[0].description);
  } else {
    e.message = absl::StrFormat("%d invalid fields; first: %s: %s", n,
                                e.violations.empty() ? "" : e.violations[0].field,
                                e.violations.empty() ? "" : e.violations[0].description);
  }
  return e;
}

RpcError InvalidField(std::string field, std::string description) {
  return InvalidArgument({{std::move(field), std::move(description)}});
}

RpcError LimitExceeded(std::string limit, int64_t limit_value, int64_t value, std::string field,
                       std::string description) {
  RpcError e;
  e.code = absl::StatusCode::kResourceExhausted;
  e.reason = v1::ERROR_REASON_LIMIT_EXCEEDED;
  e.message = absl::StrFormat("%s: %s (limit %s = %d)", field, description, limit, limit_value);
  e.metadata["limit"] = limit;
  e.metadata["value"] = std::to_string(value);
  e.quota_subject = limit;
  e.quota_description = absl::StrFormat("%d over the limit of %d", value, limit_value);
  e.AddViolation(std::move(field), std::move(description));
  return e;
}

RpcError MapNotFound(const std::string& map_id) {
  RpcError e;
  e.code = absl::StatusCode::kNotFound;
  e.reason = v1::ERROR_REASON_MAP_NOT_FOUND;
  e.message = absl::StrFormat("no map with id '%s'", map_id);
  e.metadata["map_id"] = map_id;
  e.resource_type = "lanercnn.v1.Map";
  e.resource_name = map_id;
  return e;
}

RpcError Unavailable(v1::ErrorReason reason, std::string message, double retry_seconds) {
  RpcError e;
  e.code = absl::StatusCode::kUnavailable;
  e.reason = reason;
  e.message = std::move(message);
  e.retry_delay_seconds = retry_seconds;
  return e;
}

RpcError QueueFull(int64_t queue_depth) {
  RpcError e;
  e.code = absl::StatusCode::kResourceExhausted;
  e.reason = v1::ERROR_REASON_QUEUE_FULL;
  e.message = absl::StrFormat("prediction queue is full (%d waiting); retry later", queue_depth);
  e.metadata["queue_depth"] = std::to_string(queue_depth);
  e.retry_delay_seconds = 0.05;
  return e;
}

RpcError DeadlineExceeded(std::string stage, std::string before) {
  RpcError e;
  e.code = absl::StatusCode::kDeadlineExceeded;
  e.reason = v1::ERROR_REASON_DEADLINE;
  e.message = absl::StrFormat("deadline passed before %s (stage %s)", before, stage);
  e.metadata["stage"] = std::move(stage);
  return e;
}

RpcError Cancelled() {
  RpcError e;
  e.code = absl::StatusCode::kCancelled;
  e.message = "cancelled by the client";
  return e;
}

RpcError CancelledByShutdown() {
  RpcError e;
  e.code = absl::StatusCode::kCancelled;
  e.message = "cancelled by the server: its drain budget ran out during shutdown";
  return e;
}

RpcError Internal(std::string message) {
  RpcError e;
  e.code = absl::StatusCode::kInternal;
  e.message = std::move(message);
  return e;
}

RpcError Unauthenticated(std::string message) {
  RpcError e;
  e.code = absl::StatusCode::kUnauthenticated;
  e.reason = v1::ERROR_REASON_AUTH_REQUIRED;
  e.message = std::move(message);
  return e;
}

RpcError ReadOnly() {
  RpcError e;
  e.code = absl::StatusCode::kPermissionDenied;
  e.reason = v1::ERROR_REASON_READ_ONLY;
  e.message = "this server is read-only and accepts no writes";
  return e;
}

RpcError FromAbsl(const absl::Status& status, v1::ErrorReason reason) {
  RpcError e;
  e.code = status.code();
  e.message = std::string(status.message());
  e.reason = reason;
  return e;
}

std::string ReasonName(v1::ErrorReason reason) { return v1::ErrorReason_Name(reason); }

std::string StatusCodeName(int code) {
  if (code < 0 || code > 16) return "UNKNOWN";
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

}  // namespace lanercnn::server
