// The command line: flags override the config file, which overrides the
// defaults; the token comes from a file or the environment; mistakes exit 2.
#include "server_flags.h"

#include <fstream>

#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::server {
namespace {

CommandLine Parse(std::vector<std::string> args, const char* env = nullptr) {
  args.insert(args.begin(), "lanercnn-server");
  std::vector<const char*> argv;
  for (const std::string& a : args) argv.push_back(a.c_str());
  return ParseServerCommandLine(static_cast<int>(argv.size()), argv.data(), env);
}

TEST(ServerFlags, FlagsOverrideTheConfigFile) {
  const auto dir = testing::MakeTempDir("flags_test");
  const std::string config = (dir / "c.json").string();
  {
    std::ofstream f(config);
    f << R"({"store": "file.db", "workers": 2, "limits": {"max_actors_per_request": 10}})";
  }
  const CommandLine cl = Parse({"--config", config, "--workers", "5", "--listen", "0.0.0.0:7000",
                                "--read-only", "--max-states", "50", "--log-format", "json"});
  ASSERT_FALSE(cl.exit_now) << cl.message;
  EXPECT_EQ(cl.config.store, "file.db");
  EXPECT_EQ(cl.config.workers, 5);
  EXPECT_EQ(cl.config.listen, "0.0.0.0:7000");
  EXPECT_TRUE(cl.config.read_only);
  EXPECT_EQ(cl.config.limits.max_actors_per_request, 10);
  EXPECT_EQ(cl.config.limits.max_states_per_actor, 50);
  EXPECT_EQ(cl.config.log_format, "json");
}

TEST(ServerFlags, TokenFromTheEnvironment) {
  EXPECT_EQ(Parse({}, "env-token").config.auth_token, "env-token");
  EXPECT_EQ(Parse({}).config.auth_token, "");
}

TEST(ServerFlags, MistakesExitWithTwoAndHelpWithZero) {
  EXPECT_EQ(Parse({"--no-such-flag"}).exit_code, 2);
  EXPECT_EQ(Parse({"--workers", "many"}).exit_code, 2);
  EXPECT_EQ(Parse({"--log-format", "xml"}).exit_code, 2);
  EXPECT_EQ(Parse({"--keep-map-versions", "0"}).exit_code, 2);
  EXPECT_EQ(Parse({"--keep-map-versions", "5"}).config.keep_map_versions, 5);
  EXPECT_EQ(Parse({"--config", "/nonexistent.json"}).exit_code, 2);
  const CommandLine help = Parse({"--help"});
  EXPECT_TRUE(help.exit_now);
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.message.find("--weights"), std::string::npos);
  EXPECT_NE(Parse({"--version"}).message.find("lanercnn-server 0.1.0"), std::string::npos);
}

}  // namespace
}  // namespace lanercnn::server
