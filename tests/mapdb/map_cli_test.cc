// End-to-end tests of the lanercnn-map CLI: map file -> store -> GeoJSON, and
// bad input that must leave the store unchanged.
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn {
namespace {

using ::testing::HasSubstr;

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

RunResult RunCli(const std::string& args) {
  const std::string command = std::string(LANERCNN_MAP_CLI) + " " + args + " 2>&1";
  RunResult r;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

class MapCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("map_cli_test");
    db_ = (dir_ / "maps.db").string();
  }
  std::string Demo() const { return testing::SourcePath("data/demo_intersection.osm").string(); }
  std::filesystem::path dir_;
  std::string db_;
};

TEST_F(MapCliTest, IngestInfoQueryExportValidate) {
  RunResult r = RunCli("ingest --db " + db_ + " " + Demo());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("ingested demo_intersection v1"));
  EXPECT_THAT(r.output, HasSubstr("lanes"));

  r = RunCli("info --db " + db_ + " demo_intersection --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto info = nlohmann::json::parse(r.output);
  const int lanes = info["lanes"];
  EXPECT_GT(lanes, 8);
  EXPECT_EQ(info["format"], "lanelet2_osm");
  EXPECT_EQ(info["frame"]["kind"], "utm");

  r = RunCli("query --db " + db_ + " demo_intersection --point 0,0 --radius 5 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto segments = nlohmann::json::parse(r.output);
  ASSERT_TRUE(segments.is_array());
  EXPECT_FALSE(segments.empty()) << "connectors cross the intersection centre";
  for (const auto& s : segments) {
    const double x0 = s["start"][0], x1 = s["end"][0], y0 = s["start"][1], y1 = s["end"][1];
    EXPECT_TRUE(std::min(x0, x1) <= 5 && std::max(x0, x1) >= -5 && std::min(y0, y1) <= 5 &&
                std::max(y0, y1) >= -5);
  }

  const std::string out = (dir_ / "demo.geojson").string();
  r = RunCli("export --db " + db_ + " demo_intersection -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto geo = nlohmann::json::parse(testing::ReadTextFile(out));
  EXPECT_EQ(geo["type"], "FeatureCollection");
  ASSERT_EQ(static_cast<int>(geo["features"].size()), lanes);
  for (const auto& f : geo["features"]) {
    EXPECT_EQ(f["geometry"]["type"], "LineString");
    const auto& first = f["geometry"]["coordinates"][0];
    // The demo map lies near lat 49.0, lon 8.4: exported as WGS84 lon/lat.
    EXPECT_NEAR(first[0].get<double>(), 8.4, 0.05);
    EXPECT_NEAR(first[1].get<double>(), 49.0, 0.05);
  }

  r = RunCli("validate --db " + db_);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("store " + db_ + ": ok"));
  EXPECT_THAT(r.output, HasSubstr("demo_intersection: ok"));
}

TEST_F(MapCliTest, BadInputFailsNamesTheFileAndKeepsTheStore) {
  ASSERT_EQ(RunCli("ingest --db " + db_ + " --map-id m " + Demo()).exit_code, 0);
  const std::string before = RunCli("info --db " + db_ + " m --json").output;

  const auto truncated = dir_ / "truncated.osm";
  {
    const std::string demo = testing::ReadTextFile(Demo());
    std::ofstream(truncated) << demo.substr(0, demo.size() / 2);
  }
  const auto empty = dir_ / "empty.osm";
  std::ofstream(empty).close();
  const auto wrong = dir_ / "wrong.txt";
  std::ofstream(wrong) << "this is not a map\n";
  for (const auto& [file, expected] :
       std::vector<std::pair<std::string, std::string>>{{truncated.string(), "truncated.osm"},
                                                        {empty.string(), "empty"},
                                                        {wrong.string(), "unrecognised map format"},
                                                        {(dir_ / "missing.osm").string(), "missing.osm"}}) {
    const RunResult r = RunCli("ingest --db " + db_ + " --map-id m " + file);
    EXPECT_EQ(r.exit_code, 1) << file << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr(expected)) << file;
  }
  EXPECT_EQ(RunCli("info --db " + db_ + " m --json").output, before);
  EXPECT_EQ(RunCli("validate --db " + db_).exit_code, 0);
}

// Every importer's bad fixtures fail under an id that already holds a good
// map; the error names the file, and the good map stays exactly as it was.
TEST_F(MapCliTest, BadFixturesOfEveryFormatLeaveTheGoodMapIntact) {
  ASSERT_EQ(RunCli("ingest --db " + db_ + " --map-id m " + Demo()).exit_code, 0);
  const std::string before = RunCli("info --db " + db_ + " m --json").output;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"lanelet2/truncated.osm", "truncated.osm:"},
      {"lanelet2/dangling_way.osm", "dangling_way.osm"},
      {"lanelet2/dangling_node.osm", "dangling_node.osm"},
      {"lanelet2/bad_lat.osm", "bad_lat.osm"},
      {"lanelet2/empty.osm", "empty.osm"},
      {"commonroad/truncated_2020a.xml", "truncated_2020a.xml:"},
      {"commonroad/dangling_successor_2020a.xml", "dangling_successor_2020a.xml"},
      {"commonroad/nan_coordinate_2020a.xml", "nan_coordinate_2020a.xml"},
      {"commonroad/not_commonroad.xml", "not_commonroad.xml"},
      {"argoverse/av2_truncated.json", "av2_truncated.json"},
      {"argoverse/av2_nan_coordinate.json", "av2_nan_coordinate.json"},
      {"argoverse/bad_columns_lane_centerlines.csv", "bad_columns_lane_centerlines.csv"},
      {"argoverse/empty.csv", "empty.csv"},
  };
  for (const auto& [fixture, expected] : cases) {
    const RunResult r =
        RunCli("ingest --db " + db_ + " --map-id m " + testing::FixturePath(fixture).string());
    EXPECT_EQ(r.exit_code, 1) << fixture << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr(expected)) << fixture;
    EXPECT_THAT(r.output, HasSubstr("error:")) << fixture;
  }
  EXPECT_EQ(RunCli("info --db " + db_ + " m --json").output, before);
  const RunResult v = RunCli("validate --db " + db_);
  EXPECT_EQ(v.exit_code, 0) << v.output;
}

// Good fixtures of every format go file -> store -> GeoJSON with one feature per lane.
TEST_F(MapCliTest, EveryFormatRoundTripsToGeoJson) {
  for (const std::string fixture :
       {"lanelet2/tiny.osm", "commonroad/tiny_2020a.xml", "commonroad/tiny_2018b.xml",
        "argoverse/log_map_archive_tiny____PIT_city_1.json",
        "argoverse/tiny_PIT_lane_centerlines.csv"}) {
    const RunResult ingest =
        RunCli("ingest --db " + db_ + " --map-id m " + testing::FixturePath(fixture).string());
    ASSERT_EQ(ingest.exit_code, 0) << fixture << ": " << ingest.output;
    const auto info = nlohmann::json::parse(RunCli("info --db " + db_ + " m --json").output);
    const RunResult exported = RunCli("export --db " + db_ + " m");
    ASSERT_EQ(exported.exit_code, 0) << exported.output;
    const auto geo = nlohmann::json::parse(exported.output);
    EXPECT_EQ(geo["features"].size(), info["lanes"].get<size_t>()) << fixture;
    size_t successors = 0;
    for (const auto& f : geo["features"]) successors += f["properties"]["successors"].size();
    EXPECT_LE(successors, info["relations"].get<size_t>()) << fixture;
  }
}

TEST_F(MapCliTest, UsageErrorsExitWithTwo) {
  EXPECT_EQ(RunCli("").exit_code, 2);
  EXPECT_EQ(RunCli("query --db " + db_ + " m --bbox 1,2,3").exit_code, 2);
  EXPECT_EQ(RunCli("ingest --db " + db_ + " --map-id x a.osm b.osm").exit_code, 2);
  const RunResult r = RunCli("info --db " + (dir_ / "nothing.db").string() + " m");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("nothing.db"));
}

TEST_F(MapCliTest, DeleteRemovesTheMap) {
  ASSERT_EQ(RunCli("ingest --db " + db_ + " " + Demo()).exit_code, 0);
  EXPECT_EQ(RunCli("delete --db " + db_ + " demo_intersection").exit_code, 0);
  const RunResult r = RunCli("info --db " + db_ + " demo_intersection");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("no map with id 'demo_intersection'"));
}

// An Autoware map folder: lanelet2_map.osm beside map_projector_info.yaml
// (MGRS 54SUE, Tokyo). The CLI must pick the projector up, record it, report
// it and export back to the nodes' lat/lon.
TEST_F(MapCliTest, AutowareMapFolderUsesMapProjectorInfoYaml) {
  const std::filesystem::path folder = dir_ / "autoware_map";
  std::filesystem::create_directories(folder);
  {
    std::ofstream osm(folder / "lanelet2_map.osm");
    osm << testing::ReadTextFile(testing::FixturePath("lanelet2/tokyo_two_lanelets.osm"));
    std::ofstream yaml(folder / "map_projector_info.yaml");
    yaml << "projector_type: MGRS\nvertical_datum: WGS84\nmgrs_grid: 54SUE\n";
  }
  const std::string osm = (folder / "lanelet2_map.osm").string();
  RunResult r = RunCli("ingest --db " + db_ + " " + osm);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("projector mgrs from"));

  r = RunCli("info --db " + db_ + " lanelet2_map --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto info = nlohmann::json::parse(r.output);
  EXPECT_EQ(info["frame"]["kind"], "mgrs");
  EXPECT_EQ(info["frame"]["mgrs_grid"], "54SUE");
  EXPECT_EQ(info["frame"]["utm_zone"], 54);
  EXPECT_EQ(info["frame"]["vertical_datum"], "WGS84");
  // MGRS x, y are metres inside the 100 km square.
  EXPECT_GT(info["bbox"][0].get<double>(), 0.0);
  EXPECT_LT(info["bbox"][2].get<double>(), 1e5);
  r = RunCli("info --db " + db_ + " lanelet2_map");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("mgrs grid  54SUE"));

  r = RunCli("export --db " + db_ + " lanelet2_map --boundaries");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto geo = nlohmann::json::parse(r.output);
  int checked = 0;
  for (const auto& f : geo["features"]) {
    if (f["properties"]["kind"] == "centerline") continue;
    for (const auto& c : f["geometry"]["coordinates"]) {
      const double lon = c[0];
      const double lat = c[1];
      EXPECT_TRUE(std::abs(lon - 139.7) < 1e-7 || std::abs(lon - 139.7004) < 1e-7) << lon;
      EXPECT_TRUE(std::abs(lat - 35.68) < 1e-7 || std::abs(lat - 35.68003) < 1e-7) << lat;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 4);

  // A flag wins over the YAML; bad flags are a bad command line naming the flag.
  r = RunCli("ingest --db " + db_ + " --map-id tm --projector transverse_mercator --origin 35.68,139.7 " + osm);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunCli("info --db " + db_ + " tm --json");
  EXPECT_EQ(nlohmann::json::parse(r.output)["frame"]["kind"], "transverse_mercator");
  r = RunCli("ingest --db " + db_ + " --map-id x --projector lambert " + osm);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--projector: unknown projector 'lambert'"));
  r = RunCli("ingest --db " + db_ + " --map-id x --projector local_cartesian " + osm);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("origin: projector local_cartesian needs an origin"));
  r = RunCli("ingest --db " + db_ + " --map-id x --mgrs-grid 54SUE77 " + osm);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("mgrs_grid: '54SUE77'"));
  {
    std::ofstream yaml(folder / "map_projector_info.yaml");
    yaml << "projector_type: LocalCartesian\nvertical_datum: WGS84\n";
  }
  r = RunCli("ingest --db " + db_ + " --map-id x " + osm);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("map_projector_info.yaml: map_origin: missing"));
}

// Several versions of one map id: listed, read with --version, pruned by
// --keep-versions, deleted one at a time.
TEST_F(MapCliTest, VersionsAreListedReadByVersionAndPruned) {
  const std::string tiny = testing::FixturePath("lanelet2/tiny.osm").string();
  ASSERT_EQ(RunCli("ingest --db " + db_ + " --map-id m " + Demo()).exit_code, 0);
  ASSERT_EQ(RunCli("ingest --db " + db_ + " --map-id m " + tiny).exit_code, 0);
  RunResult r = RunCli("versions --db " + db_ + " m --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto versions = nlohmann::json::parse(r.output);
  ASSERT_EQ(versions.size(), 2u);
  EXPECT_EQ(versions[0]["version"], 2) << "newest first";
  EXPECT_EQ(versions[1]["version"], 1);
  const int demo_lanes = versions[1]["lanes"];
  const int tiny_lanes = versions[0]["lanes"];
  ASSERT_NE(demo_lanes, tiny_lanes);
  r = RunCli("versions --db " + db_ + " m");
  EXPECT_THAT(r.output, HasSubstr("2 versions of m, newest first"));

  // --version reads that version; without it the latest.
  EXPECT_EQ(nlohmann::json::parse(RunCli("info --db " + db_ + " m --json").output)["lanes"],
            tiny_lanes);
  const auto v1 = nlohmann::json::parse(RunCli("info --db " + db_ + " m --version 1 --json").output);
  EXPECT_EQ(v1["version"], 1);
  EXPECT_EQ(v1["lanes"], demo_lanes);
  r = RunCli("export --db " + db_ + " m --version 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(static_cast<int>(nlohmann::json::parse(r.output)["features"].size()), demo_lanes);
  r = RunCli("query --db " + db_ + " m --version 1 --point 0,0 --radius 5 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(nlohmann::json::parse(r.output).empty()) << "the demo map crosses the origin";
  r = RunCli("validate --db " + db_);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("m: ok (v2)"));
  EXPECT_THAT(r.output, HasSubstr("m: ok (v1)"));
  r = RunCli("validate --db " + db_ + " m --version 1");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("m: ok (v1)"));

  // A third ingest keeping two prunes version 1.
  r = RunCli("ingest --db " + db_ + " --map-id m --keep-versions 2 " + Demo());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("ingested m v3"));
  EXPECT_THAT(r.output, HasSubstr("pruned v1 (keeping 2 versions)"));
  r = RunCli("info --db " + db_ + " m --version 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("map 'm' has no version 1 (it holds 3, 2)"));

  // One version deleted, then the rest.
  r = RunCli("delete --db " + db_ + " m --version 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("deleted m v2"));
  EXPECT_EQ(nlohmann::json::parse(RunCli("versions --db " + db_ + " m --json").output).size(), 1u);
  EXPECT_EQ(RunCli("validate --db " + db_).exit_code, 0);

  EXPECT_EQ(RunCli("info --db " + db_ + " m --version 0").exit_code, 2);
  EXPECT_EQ(RunCli("ingest --db " + db_ + " --keep-versions 0 " + Demo()).exit_code, 2);
  EXPECT_EQ(RunCli("validate --db " + db_ + " --version 3").exit_code, 2);
}

}  // namespace
}  // namespace lanercnn
