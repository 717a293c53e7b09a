// Tests of the Argoverse 1 centerline CSV importer: inferred topology on a tiny
// fixture, strict row errors, and both real city maps (coverage and speed).
#include <algorithm>
#include <chrono>
#include <iostream>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "test_support.h"

namespace lanercnn::mapdb {
namespace {

using ::lanercnn::testing::DataDir;
using ::lanercnn::testing::FixturePath;
using ::lanercnn::testing::ReadTextFile;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

// absl::string_view is not std::string_view here; a std::string prints readably.
std::string Message(const absl::Status& status) { return std::string(status.message()); }

constexpr char kTiny[] = "argoverse/tiny_PIT_lane_centerlines.csv";
constexpr char kHeader[] = "lane_id,point_idx,x,y\n";

absl::StatusOr<LaneGraph> ImportFixture(const std::string& name, const ImportOptions& options = {}) {
  return ImportArgoverse1Csv(ReadTextFile(FixturePath(name)), name, options);
}

absl::StatusOr<LaneGraph> ImportRows(const std::string& rows) {
  return ImportArgoverse1Csv(kHeader + rows, "inline.csv", {});
}

TEST(Argoverse1ImporterTest, TinyFixtureLanes) {
  auto graph = ImportFixture(kTiny);
  ASSERT_TRUE(graph.ok()) << graph.status();
  ASSERT_EQ(graph->lanes.size(), 6u);
  std::vector<std::string> ids;
  for (const Lane& lane : graph->lanes) ids.push_back(lane.source_id);
  EXPECT_THAT(ids, ElementsAre("1001", "1002", "1003", "1004", "1005", "1006"));
  EXPECT_EQ(graph->lanes[0].centerline,
            (Polyline{{0, 0}, {5, 0}, {10, 0}, {15, 0}, {20, 0}}));
  EXPECT_TRUE(graph->lanes[0].left_boundary.empty());
  EXPECT_EQ(graph->frame.kind, "local");
  EXPECT_EQ(graph->frame.description, "Argoverse 1 city frame PIT");
}

TEST(Argoverse1ImporterTest, TinyFixtureInferredRelationsAreExact) {
  auto graph = ImportFixture(kTiny);
  ASSERT_TRUE(graph.ok()) << graph.status();
  using T = LaneRelationType;
  // 1001 ends where 1002 (2 cm away) and 1006 (exactly) start; 1003 runs 3.5 m to
  // 1001's left; 1005 runs the other way on 1001's right and is not reported;
  // 1002 and 1004 have nothing beside them.
  EXPECT_THAT(graph->relations, ElementsAre(LaneRelation{0, 1, T::kSuccessor, true, true},
                                            LaneRelation{0, 5, T::kSuccessor, true, true},
                                            LaneRelation{0, 2, T::kLeft, true, true},
                                            LaneRelation{2, 0, T::kRight, true, true}));
  EXPECT_EQ(graph->inferred_relation_count(), 4);
  EXPECT_THAT(graph->warnings,
              ::testing::Contains("tiny_PIT_lane_centerlines.csv: inferred 2 successor and 2 "
                                  "neighbour relations; 5 lanes have no successor"));
}

TEST(Argoverse1ImporterTest, TinyFixtureInferredAttributes) {
  auto graph = ImportFixture(kTiny);
  ASSERT_TRUE(graph.ok()) << graph.status();
  const auto& lanes = graph->lanes;
  // 1001 splits into 1002 and 1006: both branches count as intersection lanes.
  EXPECT_FALSE(lanes[0].attributes.is_intersection);
  EXPECT_TRUE(lanes[1].attributes.is_intersection);
  EXPECT_FALSE(lanes[2].attributes.is_intersection);
  EXPECT_FALSE(lanes[3].attributes.is_intersection);
  EXPECT_TRUE(lanes[5].attributes.is_intersection);
  EXPECT_EQ(lanes[0].attributes.turn, TurnDirection::kStraight);
  EXPECT_EQ(lanes[3].attributes.turn, TurnDirection::kStraight);
  EXPECT_EQ(lanes[4].attributes.turn, TurnDirection::kStraight);
  EXPECT_EQ(lanes[5].attributes.turn, TurnDirection::kRight);
  for (const Lane& lane : lanes) {
    EXPECT_EQ(lane.attributes.traffic_control, TrafficControl::kUnknown);
    EXPECT_EQ(lane.attributes.lane_type, LaneType::kUnknown);
  }
}

TEST(Argoverse1ImporterTest, MergeMarksIntersectionAndLeftTurn) {
  // Two lanes end where a third starts: both are merge branches; 2 turns left.
  auto graph = ImportRows(
      "1,0,0,0\n1,1,10,0\n"
      "2,0,10,-10\n2,1,10,-5\n2,2,8,-1\n2,3,10,0\n"
      "3,0,10,0\n3,1,20,0\n");
  ASSERT_TRUE(graph.ok()) << graph.status();
  EXPECT_TRUE(graph->lanes[0].attributes.is_intersection);
  EXPECT_TRUE(graph->lanes[1].attributes.is_intersection);
  EXPECT_FALSE(graph->lanes[2].attributes.is_intersection);
  EXPECT_EQ(graph->lanes[0].attributes.turn, TurnDirection::kStraight);

  auto left = ImportRows("1,0,0,0\n1,1,10,0\n1,2,15,5\n1,3,15,10\n");
  ASSERT_TRUE(left.ok()) << left.status();
  EXPECT_EQ(left->lanes[0].attributes.turn, TurnDirection::kLeft);
}

TEST(Argoverse1ImporterTest, ThresholdsComeFromOptions) {
  ImportOptions tight;
  tight.av1_successor_join_m = 0.01;  // 1001 -> 1002 is 2 cm apart.
  tight.av1_neighbor_max_distance_m = 3.0;  // 1003 is 3.5 m from 1001.
  auto graph = ImportFixture(kTiny, tight);
  ASSERT_TRUE(graph.ok()) << graph.status();
  EXPECT_THAT(graph->relations,
              ElementsAre(LaneRelation{0, 5, LaneRelationType::kSuccessor, true, true}));

  ImportOptions bad;
  bad.av1_neighbor_max_angle_deg = -1.0;
  auto rejected = ImportFixture(kTiny, bad);
  ASSERT_FALSE(rejected.ok());
  EXPECT_THAT(Message(rejected.status()), HasSubstr("av1_neighbor_max_angle_deg"));
}

TEST(Argoverse1ImporterTest, NearestNeighbourPerSideWins) {
  // Lanes 2 and 3 both lie on 1's left; 2 is nearer. 4 is on the right, 45 deg off.
  auto graph = ImportRows(
      "1,0,0,0\n1,1,20,0\n"
      "2,0,0,3\n2,1,20,3\n"
      "3,0,0,4.5\n3,1,20,4.5\n"
      "4,0,0,-12\n4,1,20,8\n");
  ASSERT_TRUE(graph.ok()) << graph.status();
  std::vector<LaneRelation> of_first;
  for (const LaneRelation& r : graph->relations) {
    if (r.from == 0) of_first.push_back(r);
  }
  EXPECT_THAT(of_first, ElementsAre(LaneRelation{0, 1, LaneRelationType::kLeft, true, true}));
}

TEST(Argoverse1ImporterTest, ReversingJoinIsNotASuccessor) {
  // 2 starts where 1 ends but drives back the other way (161 deg at the joint).
  auto graph = ImportRows("1,0,0,0\n1,1,10,0\n2,0,10,0\n2,1,0,3.5\n");
  ASSERT_TRUE(graph.ok()) << graph.status();
  EXPECT_TRUE(graph->relations.empty());
  EXPECT_THAT(graph->warnings,
              ::testing::Contains(HasSubstr("1 end-to-start joins that reverse the heading")));
}

TEST(Argoverse1ImporterTest, IntersectionLanesAreNotNeighbours) {
  // 2 and 3 run side by side, 2 m apart, after 1 splits into them.
  const std::string branches = "2,0,10,0\n2,1,30,0\n3,0,10,0\n3,1,12,2\n3,2,30,2\n";
  auto split = ImportRows("1,0,0,0\n1,1,10,0\n" + branches);
  ASSERT_TRUE(split.ok()) << split.status();
  using T = LaneRelationType;
  EXPECT_THAT(split->relations, ElementsAre(LaneRelation{0, 1, T::kSuccessor, true, true},
                                            LaneRelation{0, 2, T::kSuccessor, true, true}));
  // Without the split they are ordinary lanes, and neighbours.
  auto alone = ImportRows(branches);
  ASSERT_TRUE(alone.ok()) << alone.status();
  EXPECT_THAT(alone->relations, ElementsAre(LaneRelation{0, 1, T::kLeft, true, true},
                                            LaneRelation{1, 0, T::kRight, true, true}));
}

TEST(Argoverse1ImporterTest, BadColumnCountNamesFileAndLine) {
  auto graph = ImportFixture("argoverse/bad_columns_lane_centerlines.csv");
  ASSERT_FALSE(graph.ok());
  EXPECT_EQ(graph.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Message(graph.status()),
            "argoverse/bad_columns_lane_centerlines.csv: line 4: expected 4 fields "
            "(lane_id,point_idx,x,y), got 3");
}

TEST(Argoverse1ImporterTest, BadRowsNameLineAndField) {
  auto text = ImportRows("1,0,0,0\n1,1,abc,0\n");
  ASSERT_FALSE(text.ok());
  EXPECT_EQ(Message(text.status()), "inline.csv: line 3: field x: 'abc' is not a number");

  auto nan = ImportRows("1,0,0,0\n1,1,1,nan\n");
  ASSERT_FALSE(nan.ok());
  EXPECT_EQ(Message(nan.status()), "inline.csv: line 3: field y: 'nan' is not a finite number");

  auto trailing = ImportRows("1,0,0,0\n1,1,1.5x,0\n");
  ASSERT_FALSE(trailing.ok());
  EXPECT_THAT(Message(trailing.status()), HasSubstr("line 3: field x: '1.5x' is not a number"));

  auto index = ImportRows("1,0,0,0\n1,2,1,0\n");
  ASSERT_FALSE(index.ok());
  EXPECT_EQ(Message(index.status()),
            "inline.csv: line 3: field point_idx: lane 1 expects point 1, got 2 (points of a lane "
            "must be numbered 0, 1, 2, ...)");

  auto not_int = ImportRows("1,0.5,0,0\n");
  ASSERT_FALSE(not_int.ok());
  EXPECT_EQ(Message(not_int.status()),
            "inline.csv: line 2: field point_idx: '0.5' is not an integer");

  auto no_id = ImportRows(",0,0,0\n");
  ASSERT_FALSE(no_id.ok());
  EXPECT_EQ(Message(no_id.status()), "inline.csv: line 2: field lane_id is empty");

  auto too_many = ImportRows("1,0,0,0,7\n");
  ASSERT_FALSE(too_many.ok());
  EXPECT_THAT(Message(too_many.status()), HasSubstr("line 2: expected 4 fields"));
}

TEST(Argoverse1ImporterTest, CrlfAndDegenerateLanes) {
  auto graph = ImportArgoverse1Csv(
      "lane_id,point_idx,x,y\r\n1,0,0,0\r\n1,1,1,0\r\n2,0,5,5\r\n3,0,7,7\r\n3,1,7,7\r\n",
      "crlf.csv", {});
  ASSERT_TRUE(graph.ok()) << graph.status();
  ASSERT_EQ(graph->lanes.size(), 1u);
  EXPECT_THAT(graph->warnings,
              ::testing::Contains(HasSubstr("crlf.csv: dropped 2 lanes with fewer than two "
                                            "distinct points: 2 (line 4), 3 (line 5)")));
}

TEST(Argoverse1ImporterTest, EmptyAndWrongFormat) {
  auto empty = ImportFixture("argoverse/empty.csv");
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(Message(empty.status()), "argoverse/empty.csv: the file is empty");

  auto header_only = ImportArgoverse1Csv(kHeader, "h.csv", {});
  ASSERT_FALSE(header_only.ok());
  EXPECT_EQ(Message(header_only.status()), "h.csv: the file has a header but no rows");

  auto wrong = ImportFixture("argoverse/wrong_format.csv");
  ASSERT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(wrong.status()),
              HasSubstr("argoverse/wrong_format.csv: line 1: expected the header "
                        "'lane_id,point_idx,x,y'"));

  // Detection turns the same file away before the importer sees it.
  const std::string bytes = ReadTextFile(FixturePath("argoverse/wrong_format.csv"));
  auto detected = ImportMap(bytes, "wrong_format.csv", MapFormat::kUnspecified, {});
  ASSERT_FALSE(detected.ok());
  EXPECT_THAT(Message(detected.status()), HasSubstr("wrong_format.csv: unrecognised map format"));
}

TEST(Argoverse1ImporterTest, DetectedThroughImportMap) {
  const std::string bytes = ReadTextFile(FixturePath(kTiny));
  auto graph = ImportMap(bytes, kTiny, MapFormat::kUnspecified, {});
  ASSERT_TRUE(graph.ok()) << graph.status();
  EXPECT_EQ(graph->lanes.size(), 6u);
}

TEST(Argoverse1ImporterTest, RealCityMapsImport) {
  LANERCNN_REQUIRE_DATA("argoverse1/map_centerlines");
  for (const char* city : {"PIT", "MIA"}) {
    const std::string name = std::string(city) + "_lane_centerlines.csv";
    SCOPED_TRACE(name);
    auto bytes = ReadFile((DataDir() / "argoverse1/map_centerlines" / name).string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    const auto start = std::chrono::steady_clock::now();
    auto graph = ImportMap(*bytes, name, MapFormat::kUnspecified, {});
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(graph.ok()) << graph.status();

    const size_t n = graph->lanes.size();
    std::vector<bool> has_successor(n, false), has_predecessor(n, false);
    int successors = 0, lefts = 0, rights = 0, intersections = 0, turns = 0;
    for (const LaneRelation& r : graph->relations) {
      EXPECT_TRUE(r.inferred);
      EXPECT_TRUE(r.same_direction);
      if (r.type == LaneRelationType::kSuccessor) {
        ++successors;
        has_successor[r.from] = true;
        has_predecessor[r.to] = true;
      } else {
        ++(r.type == LaneRelationType::kLeft ? lefts : rights);
      }
    }
    const auto covered = std::count(has_successor.begin(), has_successor.end(), true);
    const auto with_pred = std::count(has_predecessor.begin(), has_predecessor.end(), true);
    for (const Lane& lane : graph->lanes) {
      intersections += lane.attributes.is_intersection;
      turns += lane.attributes.turn == TurnDirection::kLeft ||
               lane.attributes.turn == TurnDirection::kRight;
    }
    const double coverage = static_cast<double>(covered) / static_cast<double>(n);
    EXPECT_GE(coverage, 0.95);
    EXPECT_EQ(graph->frame.description, std::string("Argoverse 1 city frame ") + city);
    // Speed is measured by bench/mapdb_bench, never asserted in a test.
    std::cout << name << ": " << n << " lanes, " << graph->relations.size()
              << " inferred relations (" << successors << " successor, " << lefts << " left, "
              << rights << " right); " << covered << " lanes (" << 100.0 * coverage
              << " %) have a successor, " << with_pred << " a predecessor; " << intersections
              << " intersection lanes, " << turns << " turning lanes; imported in " << seconds
              << " s\n";
    for (const std::string& w : graph->warnings) std::cout << "  warning: " << w << "\n";
  }
}

}  // namespace
}  // namespace lanercnn::mapdb
