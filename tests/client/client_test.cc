// The client library without a server: error decoding, map ids from file
// names, and a call to nowhere failing with UNAVAILABLE within its deadline.
#include "lanercnn/client/client.h"

#include "google/rpc/error_details.pb.h"
#include <nlohmann/json.hpp>

#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::client {
namespace {

TEST(Client, DecodesErrorDetails) {
  google::rpc::Status s;
  s.set_code(3);
  s.set_message("1 invalid field");
  google::rpc::BadRequest bad;
  auto* v = bad.add_field_violations();
  v->set_field("actors[0].states[1].x");
  v->set_description("actor 'a': x is NaN");
  s.add_details()->PackFrom(bad);
  google::rpc::ErrorInfo info;
  info.set_reason("ERROR_REASON_INVALID_FIELD");
  s.add_details()->PackFrom(info);
  google::rpc::RetryInfo retry;
  retry.mutable_retry_delay()->set_nanos(250000000);
  s.add_details()->PackFrom(retry);
  const RpcError e = RpcError::FromGrpc(
      grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "1 invalid field", s.SerializeAsString()));
  EXPECT_EQ(e.code, grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(e.reason(), "ERROR_REASON_INVALID_FIELD");
  ASSERT_EQ(e.field_violations().size(), 1u);
  EXPECT_DOUBLE_EQ(*e.retry_delay_seconds(), 0.25);
  EXPECT_FALSE(e.quota_failure().has_value());
  EXPECT_EQ(e.ToString(),
            "INVALID_ARGUMENT: 1 invalid field [ERROR_REASON_INVALID_FIELD]\n"
            "  actors[0].states[1].x: actor 'a': x is NaN");
  EXPECT_EQ(RpcError::FromRpcStatus(s).code, grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(RpcError::FromGrpc(grpc::Status::OK).ok());
}

TEST(Client, MapIdsFromFileNames) {
  EXPECT_EQ(MapIdFromFileName("/a/b/DR_USA_Intersection_EP0.osm"), "DR_USA_Intersection_EP0");
  EXPECT_EQ(MapIdFromFileName("Zip_Lane.xml.gz"), "Zip_Lane");
  EXPECT_EQ(MapIdFromFileName("x.cr.xml"), "x");
  EXPECT_EQ(MapIdFromFileName("noext"), "noext");
}

TEST(Client, NoServerIsUnavailable) {
  ClientOptions o;
  o.target = "127.0.0.1:1";  // Nothing listens on port 1.
  o.timeout_seconds = 5;
  Client c(o);
  auto r = c.GetServerStatus();
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(r.error.code == grpc::StatusCode::UNAVAILABLE ||
              r.error.code == grpc::StatusCode::DEADLINE_EXCEEDED)
      << r.error.ToString();
  auto missing = c.IngestMapFile("/nonexistent.osm");
  EXPECT_EQ(missing.error.code, grpc::StatusCode::NOT_FOUND);
}

TEST(Client, UnreadableTlsFilesAreNamedBeforeAnyConnection) {
  EXPECT_TRUE(CheckOptionFiles(ClientOptions{}).ok());
  ClientOptions o;
  o.tls_ca_file = "/nonexistent/ca.pem";
  RpcError e = CheckOptionFiles(o);
  EXPECT_EQ(e.code, grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(e.message.find("tls_ca_file"), std::string::npos) << e.message;
  EXPECT_NE(e.message.find("/nonexistent/ca.pem"), std::string::npos) << e.message;

  ClientOptions half;
  half.tls_cert_file =
      lanercnn::testing::SourcePath("client/examples/demo_intersection_scene.json").string();
  e = CheckOptionFiles(half);
  EXPECT_EQ(e.code, grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(e.message.find("go together"), std::string::npos) << e.message;
}

TEST(Client, StatusCodeNames) {
  EXPECT_STREQ(StatusCodeName(grpc::StatusCode::INVALID_ARGUMENT), "INVALID_ARGUMENT");
  EXPECT_STREQ(StatusCodeName(grpc::StatusCode::UNAUTHENTICATED), "UNAUTHENTICATED");
  EXPECT_STREQ(StatusCodeName(grpc::StatusCode::DO_NOT_USE), "UNKNOWN");
}

TEST(ClientTest, TheServiceConfigBalancesAndRetriesOnlyReads) {
  const nlohmann::json one = nlohmann::json::parse(ServiceConfigJson(1));
  EXPECT_EQ(one["loadBalancingConfig"][0].count("round_robin"), 1u);
  EXPECT_FALSE(one.contains("methodConfig"));
  const nlohmann::json three = nlohmann::json::parse(ServiceConfigJson(3));
  const auto& method = three["methodConfig"][0];
  EXPECT_EQ(method["retryPolicy"]["maxAttempts"], 3);
  EXPECT_EQ(method["retryPolicy"]["retryableStatusCodes"][0], "UNAVAILABLE");
  for (const auto& name : method["name"]) {
    EXPECT_NE(name["method"], "IngestMap");
    EXPECT_NE(name["method"], "DeleteMap");
    EXPECT_NE(name["method"], "ReloadModel");
  }
}

}  // namespace
}  // namespace lanercnn::client
