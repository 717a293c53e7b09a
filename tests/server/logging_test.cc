// LogFields: key=value text (quoted when needed) and JSON members.
#include "logging.h"

#include <nlohmann/json.hpp>

#include "gtest/gtest.h"

namespace lanercnn::server {
namespace {

TEST(Logging, TextAndJson) {
  LogFields f;
  f.Add("request_id", "abc")
      .Add("error", "x is \"NaN\"")
      .Add("n", 3)
      .Add("ms", 1.5)
      .Add("ok", true);
  EXPECT_EQ(f.Text(), "request_id=abc error=\"x is \\\"NaN\\\"\" n=3 ms=1.5 ok=true");
  const nlohmann::json j = nlohmann::json::parse("{" + f.JsonMembers() + "}");
  EXPECT_EQ(j["request_id"], "abc");
  EXPECT_EQ(j["n"], 3);
  EXPECT_EQ(j["ok"], true);
  EXPECT_EQ(LogFields().Add("empty", "").Text(), "empty=\"\"");
  EXPECT_TRUE(SetupLogging("json", "warn").ok());
  EXPECT_TRUE(SetupLogging("text", "info").ok());
  EXPECT_FALSE(SetupLogging("xml", "info").ok());
  EXPECT_FALSE(SetupLogging("text", "loud").ok());
  LogEvent(LogLevel::kInfo, "test", f);
}

TEST(Logging, LongAndControlValuesAreBoundedAndEscaped) {
  LogFields f;
  f.Add("map_id", std::string(1 << 20, 'm')).Add("request_id", "a\x1b[2Jb");
  const std::string text = f.Text();
  EXPECT_LT(text.size(), 2 * kMaxLoggedValueBytes);
  EXPECT_NE(text.find("more bytes)"), std::string::npos);
  EXPECT_EQ(text.find('\x1b'), std::string::npos);
  EXPECT_NE(text.find("a\\\\x1b[2Jb"), std::string::npos) << text;
}

}  // namespace
}  // namespace lanercnn::server
