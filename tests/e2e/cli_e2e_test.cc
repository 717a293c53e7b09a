// End to end with the real binaries: lanercnn-server started as a process
// (random weights, a fresh store, a free loopback port), driven by
// lanercnn-client commands exactly as docs/client.md shows them; then SIGHUP
// (model reload) and SIGTERM (graceful drain, exit code 0).
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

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
  // A second version: both are held, listed and pinnable.
  ASSERT_EQ(Sh(with_token + " maps ingest " + DemoMapPath(), &out), 0);
  EXPECT_NE(out.find("ingested demo_intersection v2 (previous v1)"), std::string::npos) << out;
  ASSERT_EQ(Sh(client + " maps versions demo_intersection --json", &out), 0);
  EXPECT_NE(out.find("\"version\": \"2\""), std::string::npos) << out;
  EXPECT_NE(out.find("\"version\": \"1\""), std::string::npos) << out;
  ASSERT_EQ(Sh(client + " maps info demo_intersection --version 1", &out), 0);
  ASSERT_EQ(Sh(client + " predict " + DemoScenePath() + " --map-version 1 --format json", &out), 0);
  EXPECT_NE(out.find("\"mapVersion\": \"1\""), std::string::npos) << out;
  EXPECT_EQ(Sh(client + " predict " + DemoScenePath() + " --map-version 9"), 1);

  const std::string svg = (dir / "demo.svg").string();
  ASSERT_EQ(Sh(client + " predict " + DemoScenePath() + " --svg " + svg, &out), 0);
  EXPECT_NE(out.find("car-east"), std::string::npos) << out;
  EXPECT_NE(out.find("pedestrian   kinematic_multimodal    1"), std::string::npos) << out;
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

// A forecast's GeoJSON overlays the map's own WGS84 lane export: an actor
// placed on a lane vertex (local metres, from the local export) comes back at
// that vertex's longitude and latitude in the WGS84 export.
TEST(CliE2E, ForecastGeoJsonOverlaysTheMapsWgs84LaneExport) {
  const auto dir = MakeTempDir("cli_geojson");
  const std::string db = (dir / "maps.db").string();
  const std::string map_cli = std::string(LANERCNN_MAP_BIN) + " ";
  ASSERT_EQ(Sh(map_cli + "ingest --db " + db + " --map-id tokyo --origin 35.68,139.7 " +
               FixturePath("lanelet2/tokyo_two_lanelets.osm").string()),
            0);
  ASSERT_EQ(Sh(map_cli + "export --db " + db + " tokyo -o " + (dir / "wgs84.geojson").string()), 0);
  ASSERT_EQ(Sh(map_cli + "export --db " + db + " tokyo --local -o " +
               (dir / "local.geojson").string()),
            0);
  const nlohmann::json wgs84_lanes = nlohmann::json::parse(Slurp(dir / "wgs84.geojson"));
  const nlohmann::json local_lanes = nlohmann::json::parse(Slurp(dir / "local.geojson"));
  const nlohmann::json& lane_ll = wgs84_lanes["features"][0]["geometry"]["coordinates"];
  const nlohmann::json& lane_xy = local_lanes["features"][0]["geometry"]["coordinates"];
  ASSERT_GE(lane_xy.size(), 2u);
  const double x0 = lane_xy[0][0], y0 = lane_xy[0][1];
  const double dx = lane_xy[1][0].get<double>() - x0, dy = lane_xy[1][1].get<double>() - y0;
  const double norm = std::hypot(dx, dy);
  // 2 s along the lane at 5 m/s, starting on its first vertex.
  nlohmann::json states = nlohmann::json::array();
  for (int i = 0; i < 20; ++i) {
    const double s = 0.5 * i;
    states.push_back({{"t", 0.1 * i}, {"x", x0 + s * dx / norm}, {"y", y0 + s * dy / norm},
                      {"heading", std::atan2(dy, dx)}, {"vx", 5 * dx / norm}, {"vy", 5 * dy / norm}});
  }
  const nlohmann::json scene = {
      {"format", "lanercnn.scene.v1"}, {"map_id", "tokyo"}, {"dt", 0.1},
      {"actors", {{{"id", "car"}, {"type", "vehicle"}, {"states", states}}}}};
  {
    std::ofstream f((dir / "scene.json").string());
    f << scene.dump();
  }
  const std::string weights = (dir / "w.safetensors").string();
  WriteWeights(weights);
  ServerProcess server(dir, {"--listen", "127.0.0.1:0", "--store", db, "--weights", weights,
                             "--workers", "1", "--engine-threads", "1"});
  const std::string address = server.WaitForAddress();
  ASSERT_FALSE(address.empty()) << server.Log();
  const std::string client =
      std::string(LANERCNN_CLIENT_BIN) + " --server " + address + " --timeout 120";
  ASSERT_EQ(Sh(client + " health --wait 600"), 0) << server.Log();
  const std::string predict = client + " predict " + (dir / "scene.json").string() +
                              " --format geojson --modes 2";
  std::string out;
  ASSERT_EQ(Sh(predict, &out), 0) << out;
  const nlohmann::json wgs84 = nlohmann::json::parse(out);
  EXPECT_EQ(wgs84["lanercnn"]["coordinates"], "WGS84 longitude, latitude (RFC 7946)");
  const nlohmann::json& history = wgs84["features"][0];
  ASSERT_EQ(history["properties"]["kind"], "history");
  // GeographicLib's UTM (the client) against PROJ's (the store): nanometres.
  EXPECT_NEAR(history["geometry"]["coordinates"][0][0].get<double>(), lane_ll[0][0].get<double>(),
              1e-9);
  EXPECT_NEAR(history["geometry"]["coordinates"][0][1].get<double>(), lane_ll[0][1].get<double>(),
              1e-9);
  bool forecast = false;
  for (const nlohmann::json& f : wgs84["features"]) {
    if (f["properties"]["kind"] != "forecast") continue;
    forecast = true;
    for (const nlohmann::json& p : f["geometry"]["coordinates"]) {
      EXPECT_NEAR(p[0].get<double>(), 139.7, 0.01) << f.dump();  // Longitude first.
      EXPECT_NEAR(p[1].get<double>(), 35.68, 0.01) << f.dump();
    }
  }
  EXPECT_TRUE(forecast) << out;

  ASSERT_EQ(Sh(predict + " --local-coordinates", &out), 0) << out;
  const nlohmann::json local = nlohmann::json::parse(out);
  EXPECT_NE(local["lanercnn"]["coordinates"].get<std::string>().find("local metres"),
            std::string::npos);
  EXPECT_NEAR(local["features"][0]["geometry"]["coordinates"][0][0].get<double>(), x0, 1e-9);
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
