// End to end with the real binaries: lanercnn-server started as a process
// (random weights, a fresh store, a free loopback port), driven by
// lanercnn-client commands exactly as docs/client.md shows them; then SIGHUP
// (model reload) and SIGTERM (graceful drain, exit code 0).
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

#include "e2e/e2e_support.h"
#include "e2e/process_support.h"

namespace lanercnn::testing {
namespace {

TEST(CliE2E, ServerAndClientBinariesEndToEnd) {
  const auto dir = MakeTempDir("cli_e2e");
  const std::string weights = (dir / "w.safetensors").string();
  WriteWeights(weights);
  {
    std::ofstream token((dir / "token").string());
    token << "tok-123\n";
  }
  ServerProcess server(
      dir, {"--listen", "127.0.0.1:0", "--store", (dir / "maps.db").string(), "--weights", weights,
            "--workers", "2", "--engine-threads", "1", "--auth-token-file",
            (dir / "token").string(), "--metrics-listen", "127.0.0.1:0"});
  const std::string address = server.WaitForAddress();
  ASSERT_FALSE(address.empty());
  const std::string client =
      std::string(LANERCNN_CLIENT_BIN) + " --server " + address + " --timeout 120";
  const std::string with_token = client + " --token-file " + (dir / "token").string();

  ASSERT_EQ(Sh(client + " health --wait 600"), 0) << server.Log();
  std::string out;
  // Writes without the token fail; with it they work.
  EXPECT_EQ(Sh(client + " maps ingest " + DemoMapPath()), 1);
  ASSERT_EQ(Sh(with_token + " maps ingest " + DemoMapPath(), &out), 0);
  EXPECT_NE(out.find("ingested demo_intersection v1"), std::string::npos) << out;
  ASSERT_EQ(Sh(client + " maps list", &out), 0);
  EXPECT_NE(out.find("demo_intersection"), std::string::npos);
  ASSERT_EQ(Sh(client + " maps info demo_intersection", &out), 0);
  EXPECT_NE(out.find("lanes      20"), std::string::npos) << out;
  ASSERT_EQ(Sh(client + " maps lanes demo_intersection --point -40,-1.5 --radius 2", &out), 0);
  EXPECT_NE(out.find("lanes"), std::string::npos);

  const std::string svg = (dir / "demo.svg").string();
  ASSERT_EQ(Sh(client + " predict " + DemoScenePath() + " --svg " + svg, &out), 0);
  EXPECT_NE(out.find("car-east"), std::string::npos) << out;
  EXPECT_NE(out.find("pedestrian   constant_velocity"), std::string::npos) << out;
  EXPECT_NE(Slurp(svg).find("<svg"), std::string::npos);
  ASSERT_EQ(Sh(client + " predict " + DemoScenePath() + " --format geojson --modes 2", &out), 0);
  EXPECT_NE(out.find("FeatureCollection"), std::string::npos);
  ASSERT_EQ(Sh(client + " predict " + DemoScenePath() + " --format json", &out), 0);
  EXPECT_NE(out.find("\"forecasts\""), std::string::npos);
  ASSERT_EQ(Sh(client + " status", &out), 0);
  EXPECT_NE(out.find("SERVING_STATE_SERVING"), std::string::npos);
  ASSERT_EQ(
      Sh(client + " bench " + DemoScenePath() + " --concurrency 2 --duration 1 --warmup 0", &out),
      0);
  EXPECT_NE(out.find("QPS"), std::string::npos) << out;
  // The server's own stage timings come back with every OK answer.
  EXPECT_NE(out.find("engine p50"), std::string::npos) << out;
  EXPECT_NE(out.find(" network "), std::string::npos) << out;
  EXPECT_EQ(Sh(client + " predict " + DemoScenePath() + " --map-id nope"), 1);

  // SIGHUP reloads the weights file; the log says so.
  ASSERT_EQ(server.Signal(SIGHUP), 0);
  for (int i = 0; i < 60000 && server.Log().find("event=reload") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_NE(server.Log().find("event=reload code=OK"), std::string::npos) << server.Log();
  // SIGTERM drains and exits 0.
  ASSERT_EQ(server.Signal(SIGTERM), 0);
  EXPECT_EQ(server.Wait(), 0) << server.Log();
  EXPECT_NE(server.Log().find("event=stopped drained_cleanly=true"), std::string::npos)
      << server.Log();
}

TEST(CliE2E, ServerWithoutWeightsExitsWithAClearMessage) {
  const auto dir = MakeTempDir("cli_noweights");
  ServerProcess server(dir, {"--listen", "127.0.0.1:0", "--store", (dir / "maps.db").string(),
                             "--weights", (dir / "none.safetensors").string()});
  EXPECT_EQ(server.Wait(), 1);
  EXPECT_NE(server.Log().find("none.safetensors does not exist"), std::string::npos)
      << server.Log();
}

}  // namespace
}  // namespace lanercnn::testing
