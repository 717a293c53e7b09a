// WriteAuthorizer: read-only beats everything; without a token anyone may
// write; with one, a missing, malformed or wrong token is UNAUTHENTICATED.
#include "auth.h"

#include "gtest/gtest.h"

namespace lanercnn::server {
namespace {

TEST(Auth, NoTokenMeansOpenWrites) {
  const WriteAuthorizer a("", false);
  EXPECT_TRUE(a.CheckHeader("", false).ok());
  EXPECT_FALSE(a.token_required());
}

TEST(Auth, TokenRules) {
  const WriteAuthorizer a("tok", false);
  EXPECT_EQ(a.CheckHeader("", false).code, absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(a.CheckHeader("", false).reason, v1::ERROR_REASON_AUTH_REQUIRED);
  EXPECT_EQ(a.CheckHeader("tok", true).code, absl::StatusCode::kUnauthenticated);  // No scheme.
  EXPECT_EQ(a.CheckHeader("Basic tok", true).code, absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(a.CheckHeader("Bearer toke", true).code, absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(a.CheckHeader("Bearer to", true).code, absl::StatusCode::kUnauthenticated);
  EXPECT_TRUE(a.CheckHeader("Bearer tok", true).ok());
  EXPECT_TRUE(a.CheckHeader("bearer  tok ", true).ok());
  std::multimap<grpc::string_ref, grpc::string_ref> md;
  EXPECT_FALSE(a.Check(md).ok());
  md.emplace("authorization", "Bearer tok");
  EXPECT_TRUE(a.Check(md).ok());
}

TEST(Auth, ReadOnlyRefusesWhateverTheToken) {
  const WriteAuthorizer a("tok", true);
  EXPECT_EQ(a.CheckHeader("Bearer tok", true).code, absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(a.CheckHeader("Bearer tok", true).reason, v1::ERROR_REASON_READ_ONLY);
  EXPECT_EQ(WriteAuthorizer("", true).CheckHeader("", false).code,
            absl::StatusCode::kPermissionDenied);
}

TEST(Auth, ConstantTimeEquals) {
  EXPECT_TRUE(ConstantTimeEquals("abc", "abc"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abd"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abcd"));
  EXPECT_TRUE(ConstantTimeEquals("", ""));
}

TEST(Auth, TwoAuthorizationEntriesAreRefused) {
  const WriteAuthorizer a("tok", false);
  std::multimap<grpc::string_ref, grpc::string_ref> md;
  md.emplace("authorization", "Bearer tok");
  md.emplace("authorization", "Bearer other");
  const RpcError e = a.Check(md);
  EXPECT_EQ(e.code, absl::StatusCode::kUnauthenticated);
  EXPECT_NE(e.message.find("more than once"), std::string::npos);
  // Even when both are right: which one counts must not be a guess.
  std::multimap<grpc::string_ref, grpc::string_ref> both;
  both.emplace("authorization", "Bearer tok");
  both.emplace("authorization", "Bearer tok");
  EXPECT_EQ(a.Check(both).code, absl::StatusCode::kUnauthenticated);
  EXPECT_TRUE(WriteAuthorizer("", false).Check(both).ok());  // No token: open writes.
}

}  // namespace
}  // namespace lanercnn::server
