// End-to-end tests of the lanercnn-map CLI: map file -> store -> GeoJSON, and
// bad input that must leave the store unchanged.
#include <sys/wait.h>

#include <array>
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

}  // namespace
}  // namespace lanercnn
