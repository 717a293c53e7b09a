// ValidateLaneGraph: the promises every importer's output is checked against
// before it is segmented or stored.
#include "lanercnn/mapdb/lane_graph.h"

#include <cmath>
#include <string>

#include "gtest/gtest.h"
#include "lanercnn/mapdb/importer.h"

namespace lanercnn::mapdb {
namespace {

LaneGraph OneLane(Polyline centerline) {
  LaneGraph g;
  Lane lane;
  lane.source_id = "7";
  lane.centerline = std::move(centerline);
  g.lanes.push_back(lane);
  return g;
}

TEST(ValidateLaneGraph, AcceptsAnOrdinaryLane) {
  EXPECT_TRUE(ValidateLaneGraph(OneLane({{0, 0}, {10, 0}, {20, 1}}), "m.osm").ok());
}

TEST(ValidateLaneGraph, RefusesNonFiniteZeroLengthAndAbsurdlyLongLanes) {
  absl::Status s = ValidateLaneGraph(OneLane({{0, 0}, {NAN, 0}}), "m.osm");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("lane 7"), std::string::npos) << s;

  s = ValidateLaneGraph(OneLane({{3, 3}, {3, 3}}), "m.osm");
  EXPECT_NE(s.message().find("zero length"), std::string::npos) << s;

  s = ValidateLaneGraph(OneLane({{0, 0}, {kMaxLaneLengthM + 1, 0}}), "m.osm");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("m.osm: lane 7: centerline is"), std::string::npos) << s;
  EXPECT_TRUE(ValidateLaneGraph(OneLane({{0, 0}, {kMaxLaneLengthM - 1, 0}}), "m.osm").ok());
}

TEST(ValidateLaneGraph, RefusesRelationsOutsideTheLanes) {
  LaneGraph g = OneLane({{0, 0}, {10, 0}});
  LaneRelation r;
  r.from = 0;
  r.to = 1;
  g.relations.push_back(r);
  EXPECT_EQ(ValidateLaneGraph(g, "m.osm").code(), absl::StatusCode::kInvalidArgument);
}

// Found by fuzz_map_argoverse1_csv (a timeout in CI): one coordinate of 1e8 m
// turned a lane into 10^8 one-metre segments. The importer now refuses it.
TEST(ValidateLaneGraph, AFuzzedArgoverse1CoordinateIsRefusedNotSegmented) {
  const std::string csv =
      "lane_id,point_idx,x,y\n"
      "1001,0,0.0,0.0\n1001,1,5.0,0.0\n1001,2,10.0,0.0\n"
      "1004,0,100.0,100.0\n1004,1,106666665.0,110.0\n1004,2,110.0,120.0\n";
  auto g = ImportMap(csv, "fuzz_lane_centerlines.csv", MapFormat::kArgoverse1Csv, {});
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.status().message().find("lane 1004"), std::string::npos) << g.status();
  EXPECT_NE(g.status().message().find("more than the 50000 m"), std::string::npos) << g.status();
}

}  // namespace
}  // namespace lanercnn::mapdb
