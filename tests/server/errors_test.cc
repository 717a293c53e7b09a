// RpcError: the google.rpc.Status it becomes carries ErrorInfo (reason and
// domain) always, and BadRequest / QuotaFailure / ResourceInfo / RetryInfo
// where the error has them; the grpc::Status has it in its details.
#include "errors.h"
#include "grpc_status.h"

#include <string>
#include <vector>

#include "google/rpc/error_details.pb.h"
#include "gtest/gtest.h"
#include "services.h"

namespace lanercnn::server {
namespace {

template <typename T>
bool Unpack(const google::rpc::Status& s, T& out) {
  for (const auto& any : s.details()) {
    if (any.Is<T>()) return any.UnpackTo(&out);
  }
  return false;
}

TEST(Errors, InvalidArgumentCarriesBadRequestAndErrorInfo) {
  const RpcError e = InvalidArgument(
      {{"actors[3].states[7].x", "actor 'veh-17': x is NaN"}, {"num_modes", "got 9"}});
  EXPECT_EQ(e.code, absl::StatusCode::kInvalidArgument);
  const google::rpc::Status s = e.ToRpcStatus();
  EXPECT_EQ(s.code(), 3);
  google::rpc::BadRequest bad;
  ASSERT_TRUE(Unpack(s, bad));
  ASSERT_EQ(bad.field_violations_size(), 2);
  EXPECT_EQ(bad.field_violations(0).field(), "actors[3].states[7].x");
  google::rpc::ErrorInfo info;
  ASSERT_TRUE(Unpack(s, info));
  EXPECT_EQ(info.reason(), "ERROR_REASON_INVALID_FIELD");
  EXPECT_EQ(info.domain(), "lanercnn.v1");
  EXPECT_NE(e.message.find("2 invalid fields"), std::string::npos);

  const grpc::Status g = ToGrpcStatus(e);
  EXPECT_EQ(g.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  google::rpc::Status parsed;
  ASSERT_TRUE(parsed.ParseFromString(g.error_details()));
  EXPECT_EQ(parsed.details_size(), s.details_size());
}

TEST(Errors, EachKindHasItsDetails) {
  google::rpc::QuotaFailure quota;
  EXPECT_TRUE(Unpack(
      LimitExceeded("max_actors_per_request", 512, 600, "actors", "600 actors").ToRpcStatus(),
      quota));
  EXPECT_EQ(quota.violations(0).subject(), "max_actors_per_request");
  google::rpc::ResourceInfo resource;
  EXPECT_TRUE(Unpack(MapNotFound("x").ToRpcStatus(), resource));
  EXPECT_EQ(resource.resource_name(), "x");
  google::rpc::RetryInfo retry;
  EXPECT_TRUE(Unpack(QueueFull(64).ToRpcStatus(), retry));
  EXPECT_TRUE(Unpack(Unavailable(v1::ERROR_REASON_DRAINING, "bye", 0.5).ToRpcStatus(), retry));
  EXPECT_EQ(retry.retry_delay().nanos(), 500000000);
  google::rpc::ErrorInfo info;
  ASSERT_TRUE(Unpack(DeadlineExceeded("network", "running the model").ToRpcStatus(), info));
  EXPECT_EQ(info.metadata().at("stage"), "network");  // A stage name, not a phrase.
  EXPECT_TRUE(ToGrpcStatus(RpcError{}).ok());
}

TEST(Errors, ViolationsBeyondTheCapAreCounted) {
  RpcError e;
  for (int i = 0; i < kMaxFieldViolations + 5; ++i) e.AddViolation("f", "d");
  EXPECT_EQ(e.violations.size(), static_cast<size_t>(kMaxFieldViolations));
  EXPECT_EQ(e.omitted_violations, 5);
}

TEST(Errors, AbslStatusKeepsItsCode) {
  const RpcError e = FromAbsl(absl::NotFoundError("gone"), v1::ERROR_REASON_MAP_NOT_FOUND);
  EXPECT_EQ(e.code, absl::StatusCode::kNotFound);
  EXPECT_EQ(e.message, "gone");
  EXPECT_EQ(StatusCodeName(8), "RESOURCE_EXHAUSTED");
  EXPECT_EQ(StatusCodeName(99), "UNKNOWN");
}

TEST(Errors, DetailsStayUnderTheTrailerLimitWhateverIsEchoed) {
  // 95 long violations with multi-byte text and a control byte: before the
  // byte caps this was tens of KiB of trailers, refused by clients at 8 KiB.
  std::vector<FieldViolation> violations;
  std::string long_text;
  for (int i = 0; i < 2000; ++i) long_text += "\xc3\xa9";
  for (int i = 0; i < 95; ++i) {
    violations.push_back({"actors[" + std::to_string(i) + "].states[0].timestamp_us",
                          "actor '" + long_text + "\x1b': timestamp 1 is after reference 0"});
  }
  RpcError e = InvalidArgument(std::move(violations));
  e.metadata["actor_id"] = std::string(200000, 'x');
  const grpc::Status g = ToGrpcStatus(e);
  // The message is percent-encoded (x3 at worst) and the details base64 (x4/3).
  const size_t wire = 3 * g.error_message().size() + (g.error_details().size() * 4 + 2) / 3;
  EXPECT_LT(wire, 6u * 1024) << g.error_message().size() << " + " << g.error_details().size();
  google::rpc::Status s;
  ASSERT_TRUE(s.ParseFromString(g.error_details()));
  google::rpc::BadRequest bad;
  ASSERT_TRUE(Unpack(s, bad));
  google::rpc::ErrorInfo info;
  ASSERT_TRUE(Unpack(s, info));
  ASSERT_GT(bad.field_violations_size(), 0);
  EXPECT_EQ(bad.field_violations_size() + std::stoi(info.metadata().at("omitted_violations")), 95);
  EXPECT_EQ(bad.field_violations(0).description().find('\x1b'), std::string::npos);
  EXPECT_LE(info.metadata().at("actor_id").size(), kMaxEchoedFieldBytes);
  EXPECT_LE(g.error_message().size(), kMaxErrorMessageBytes);
}

TEST(Errors, AMalformedMessageNamesItsTypeSizeAndPlace) {
  const RpcError e = MalformedMessage("lanercnn.v1.IngestMapRequest", 4, 2);
  EXPECT_EQ(e.code, absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_MALFORMED_MESSAGE);
  EXPECT_EQ(e.metadata.at("message_index"), "2");
  EXPECT_NE(e.message.find("message 2 of the stream (4 bytes) is not a valid "
                           "lanercnn.v1.IngestMapRequest"),
            std::string::npos);
}

TEST(Errors, TheServersOwnCancellationSaysSo) {
  EXPECT_EQ(Cancelled().message, "cancelled by the client");
  const RpcError e = CancelledByShutdown();
  EXPECT_EQ(e.code, absl::StatusCode::kCancelled);
  EXPECT_NE(e.message.find("cancelled by the server"), std::string::npos);
}

}  // namespace
}  // namespace lanercnn::server
