// Tests of the CommonRoad XML importer: hand-made 2018b/2020a fixtures, bad
// files, small inline scenarios for single rules, and every real CommonRoad
// file in the shared data (when present).
#include <zlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/lane_graph.h"
#include "test_support.h"

namespace lanercnn::mapdb {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// absl::string_view is not std::string_view in Debian's abseil; matchers want std::string.
std::string Msg(const absl::Status& s) { return std::string(s.message()); }

absl::StatusOr<LaneGraph> ImportFixture(const std::string& name) {
  auto bytes = ReadFile(lanercnn::testing::FixturePath("commonroad/" + name).string());
  if (!bytes.ok()) return bytes.status();
  return ImportMap(*bytes, name, MapFormat::kUnspecified, {});
}

int32_t IndexOf(const LaneGraph& g, const std::string& source_id) {
  for (size_t i = 0; i < g.lanes.size(); ++i) {
    if (g.lanes[i].source_id == source_id) return static_cast<int32_t>(i);
  }
  ADD_FAILURE() << "no lane " << source_id;
  return -1;
}

const Lane& LaneById(const LaneGraph& g, const std::string& source_id) {
  return g.lanes.at(static_cast<size_t>(IndexOf(g, source_id)));
}

// How many relations from -> to of `type` the graph holds (by source ids).
int CountRelations(const LaneGraph& g, const std::string& from, const std::string& to,
                   LaneRelationType type) {
  const int32_t f = IndexOf(g, from), t = IndexOf(g, to);
  return static_cast<int>(std::count_if(g.relations.begin(), g.relations.end(), [&](const auto& r) {
    return r.from == f && r.to == t && r.type == type;
  }));
}

std::optional<LaneRelation> FindRelation(const LaneGraph& g, const std::string& from,
                                         const std::string& to, LaneRelationType type) {
  const int32_t f = IndexOf(g, from), t = IndexOf(g, to);
  for (const auto& r : g.relations) {
    if (r.from == f && r.to == t && r.type == type) return r;
  }
  return std::nullopt;
}

// ---- Inline scenarios: one lanelet rule per test ------------------------------------------

std::string Points(const std::vector<Point2>& pts) {
  std::string s;
  for (const auto& p : pts) {
    s += absl::StrFormat("<point><x>%.4f</x><y>%.4f</y></point>", p.x, p.y);
  }
  return s;
}

// A lanelet whose centreline is `center`, 3.5 m wide (bounds offset sideways
// only for lanes that run along x; enough for these tests).
std::string StraightLanelet(const std::string& id, double x0, double x1, double y,
                            const std::string& extra) {
  return absl::StrFormat(
      "<lanelet id=\"%s\"><leftBound>%s</leftBound><rightBound>%s</rightBound>%s</lanelet>\n", id,
      Points({{x0, y + 1.75}, {x1, y + 1.75}}), Points({{x0, y - 1.75}, {x1, y - 1.75}}), extra);
}

std::string Scenario(const std::string& body, const std::string& version = "2020a") {
  return absl::StrFormat(
      "<?xml version=\"1.0\"?>\n<commonRoad commonRoadVersion=\"%s\" "
      "benchmarkID=\"ZAM_Inline-1_1_T-1\" timeStepSize=\"0.1\">\n%s</commonRoad>\n",
      version, body);
}

absl::StatusOr<LaneGraph> ImportString(const std::string& xml) {
  return ImportCommonRoad(xml, "inline.xml", {});
}

// ---- Fixtures ---------------------------------------------------------------------------

TEST(CommonRoadImporter, Tiny2020aCountsAndRelations) {
  auto g = ImportFixture("tiny_2020a.xml");
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 3u);
  EXPECT_EQ(g->lanes[0].source_id, "1");
  EXPECT_EQ(g->lanes[1].source_id, "2");
  EXPECT_EQ(g->lanes[2].source_id, "3");
  // 1 succ 2 and 2 pred 1 are one edge; 1 and 3 are mutual opposite-direction left neighbours.
  EXPECT_EQ(g->relations.size(), 3u);
  EXPECT_EQ(CountRelations(*g, "1", "2", LaneRelationType::kSuccessor), 1);
  EXPECT_EQ(CountRelations(*g, "2", "1", LaneRelationType::kSuccessor), 0);
  auto l13 = FindRelation(*g, "1", "3", LaneRelationType::kLeft);
  auto l31 = FindRelation(*g, "3", "1", LaneRelationType::kLeft);
  ASSERT_TRUE(l13 && l31);
  EXPECT_FALSE(l13->same_direction);
  EXPECT_FALSE(l31->same_direction);
  EXPECT_FALSE(l13->inferred);
  EXPECT_EQ(g->inferred_relation_count(), 0);
  EXPECT_TRUE(g->warnings.empty()) << g->warnings.front();

  EXPECT_EQ(g->frame.kind, "local");
  EXPECT_THAT(g->frame.description,
              StartsWith("CommonRoad 2020a ZAM_Tiny-1_1_T-1, local metric frame"));
  ASSERT_TRUE(g->frame.origin_lat.has_value());
  EXPECT_DOUBLE_EQ(*g->frame.origin_lat, 49.0069);
  EXPECT_DOUBLE_EQ(*g->frame.origin_lon, 8.4037);
}

TEST(CommonRoadImporter, Tiny2020aGeometryAndAttributes) {
  auto g = ImportFixture("tiny_2020a.xml");
  ASSERT_TRUE(g.ok()) << g.status();
  const Lane& l1 = LaneById(*g, "1");
  ASSERT_EQ(l1.left_boundary.size(), 3u);
  ASSERT_EQ(l1.right_boundary.size(), 3u);
  EXPECT_EQ(l1.left_boundary.front(), (Point2{0.0, 3.5}));
  EXPECT_EQ(l1.right_boundary.back(), (Point2{20.0, 0.0}));
  ASSERT_GE(l1.centerline.size(), 2u);
  EXPECT_NEAR(l1.centerline.front().x, 0.0, 1e-9);
  EXPECT_NEAR(l1.centerline.front().y, 1.75, 1e-9);
  EXPECT_NEAR(l1.centerline.back().x, 20.0, 1e-9);
  EXPECT_NEAR(l1.centerline.back().y, 1.75, 1e-9);
  EXPECT_EQ(l1.attributes.traffic_control, TrafficControl::kTrafficLight);
  ASSERT_TRUE(l1.attributes.speed_limit_mps.has_value());
  EXPECT_DOUBLE_EQ(*l1.attributes.speed_limit_mps, 13.89);
  EXPECT_EQ(l1.attributes.lane_type, LaneType::kVehicle);
  EXPECT_EQ(l1.attributes.turn, TurnDirection::kStraight);
  EXPECT_FALSE(l1.attributes.is_intersection);

  const Lane& l2 = LaneById(*g, "2");
  EXPECT_TRUE(l2.attributes.is_intersection);
  EXPECT_EQ(l2.attributes.turn, TurnDirection::kLeft);
  EXPECT_EQ(l2.attributes.traffic_control, TrafficControl::kNone);
  EXPECT_FALSE(l2.attributes.speed_limit_mps.has_value());
  EXPECT_NEAR(l2.centerline.back().x, 28.25, 1e-9);
  EXPECT_NEAR(l2.centerline.back().y, 10.0, 1e-9);

  const Lane& l3 = LaneById(*g, "3");
  EXPECT_EQ(l3.attributes.traffic_control, TrafficControl::kStopSign);
  EXPECT_DOUBLE_EQ(l3.attributes.speed_limit_mps.value_or(0.0), 13.89);
  EXPECT_EQ(l3.attributes.turn, TurnDirection::kStraight);
  // Lane 3 drives -x: its centreline runs from x=20 to x=0.
  EXPECT_NEAR(l3.centerline.front().x, 20.0, 1e-9);
  EXPECT_NEAR(l3.centerline.back().x, 0.0, 1e-9);
}

TEST(CommonRoadImporter, Tiny2018bPredSuccUnionAndSameDirectionNeighbours) {
  auto g = ImportFixture("tiny_2018b.xml");
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 3u);
  // 10 -> 12 only as "12 pred 10"; 11 -> 12 both ways (kept once); 10/11 neighbours.
  EXPECT_EQ(g->relations.size(), 4u);
  EXPECT_EQ(CountRelations(*g, "10", "12", LaneRelationType::kSuccessor), 1);
  EXPECT_EQ(CountRelations(*g, "11", "12", LaneRelationType::kSuccessor), 1);
  EXPECT_EQ(CountRelations(*g, "12", "10", LaneRelationType::kSuccessor), 0);
  auto r = FindRelation(*g, "10", "11", LaneRelationType::kRight);
  auto l = FindRelation(*g, "11", "10", LaneRelationType::kLeft);
  ASSERT_TRUE(r && l);
  EXPECT_TRUE(r->same_direction);
  EXPECT_TRUE(l->same_direction);
  EXPECT_DOUBLE_EQ(LaneById(*g, "10").attributes.speed_limit_mps.value_or(0), 13.4112);
  EXPECT_DOUBLE_EQ(LaneById(*g, "12").attributes.speed_limit_mps.value_or(0), 22.352);
  for (const Lane& lane : g->lanes) {
    EXPECT_EQ(lane.attributes.lane_type, LaneType::kVehicle) << lane.source_id;
    EXPECT_EQ(lane.attributes.traffic_control, TrafficControl::kNone) << lane.source_id;
    EXPECT_FALSE(lane.attributes.is_intersection) << lane.source_id;
    EXPECT_EQ(lane.attributes.turn, TurnDirection::kStraight) << lane.source_id;
  }
  EXPECT_EQ(g->frame.kind, "local");
  EXPECT_EQ(g->frame.description, "CommonRoad 2018b USA_Tiny-1_1_T-1, local metric frame");
  EXPECT_FALSE(g->frame.origin_lat.has_value());
  EXPECT_TRUE(g->warnings.empty());
}

TEST(CommonRoadImporter, GzipVariantImportsLikePlain) {
  const std::string plain =
      lanercnn::testing::ReadTextFile(lanercnn::testing::FixturePath("commonroad/tiny_2020a.xml"));
  z_stream z{};
  ASSERT_EQ(deflateInit2(&z, Z_BEST_COMPRESSION, Z_DEFLATED, 16 + MAX_WBITS, 8,
                         Z_DEFAULT_STRATEGY),
            Z_OK);
  std::string gz(deflateBound(&z, plain.size()) + 64, '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(plain.data()));
  z.avail_in = static_cast<uInt>(plain.size());
  z.next_out = reinterpret_cast<Bytef*>(gz.data());
  z.avail_out = static_cast<uInt>(gz.size());
  ASSERT_EQ(deflate(&z, Z_FINISH), Z_STREAM_END);
  gz.resize(z.total_out);
  deflateEnd(&z);

  const auto path = lanercnn::testing::MakeTempDir("commonroad-gz") / "tiny_2020a.cr.xml.gz";
  {
    std::ofstream out(path, std::ios::binary);
    out.write(gz.data(), static_cast<std::streamsize>(gz.size()));
  }
  auto bytes = ReadFile(path.string());
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  EXPECT_EQ(*bytes, plain);
  auto g = ImportMap(*bytes, path.filename().string(), MapFormat::kUnspecified, {});
  ASSERT_TRUE(g.ok()) << g.status();
  auto expected = ImportFixture("tiny_2020a.xml");
  ASSERT_TRUE(expected.ok());
  ASSERT_EQ(g->lanes.size(), expected->lanes.size());
  EXPECT_EQ(g->relations, expected->relations);
  for (size_t i = 0; i < g->lanes.size(); ++i) {
    EXPECT_EQ(g->lanes[i].centerline, expected->lanes[i].centerline);
  }
}

// ---- Bad files ----------------------------------------------------------------------------

TEST(CommonRoadImporter, TruncatedXmlNamesFileAndLine) {
  auto g = ImportFixture("truncated_2020a.xml");
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  // The file stops inside lanelet 2 on line 74 (its last, unterminated line).
  EXPECT_THAT(Msg(g.status()), StartsWith("truncated_2020a.xml:74: XML parse error: "));
}

TEST(CommonRoadImporter, DanglingSuccessorNamesLaneletAndRef) {
  auto g = ImportFixture("dangling_successor_2020a.xml");
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(g.status()), StartsWith("dangling_successor_2020a.xml:44: lanelet 1: "));
  EXPECT_THAT(Msg(g.status()), HasSubstr("successor ref 99"));
  EXPECT_THAT(Msg(g.status()), HasSubstr("dangling"));
}

TEST(CommonRoadImporter, NanCoordinateNamesLaneletAndPoint) {
  auto g = ImportFixture("nan_coordinate_2020a.xml");
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(g.status()),
              StartsWith("nan_coordinate_2020a.xml:88: lanelet 2: rightBound point 1: x 'NaN'"));
}

TEST(CommonRoadImporter, AHugeCoordinateIsNotCastOutOfRange) {
  // Found by fuzz_map_commonroad_xml: one bound point at y = -1.1e18 made the
  // turn classifier cast a 5.6e17 m length to int (undefined; UBSan's
  // float-cast-overflow stopped here in the sanitizer build). The lane is
  // refused by its length instead, naming it.
  auto g = ImportFixture("huge_coordinate_2018b.xml");
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(g.status()), StartsWith("huge_coordinate_2018b.xml: lane 11: centerline is"));
}

TEST(CommonRoadImporter, EmptyFileIsAClearError) {
  auto g = ImportFixture("empty.xml");
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(g.status()), HasSubstr("empty.xml"));
  EXPECT_THAT(Msg(g.status()), HasSubstr("empty"));
  // Called directly (format given, detection skipped) it is just as clear.
  auto direct = ImportCommonRoad("", "empty.xml", {});
  ASSERT_FALSE(direct.ok());
  EXPECT_EQ(Msg(direct.status()), "empty.xml: the file is empty");
  auto blank = ImportCommonRoad(" \n\t\n", "blank.xml", {});
  EXPECT_EQ(Msg(blank.status()), "blank.xml: the file is empty");
}

TEST(CommonRoadImporter, XmlThatIsNotCommonRoadIsRejected) {
  auto detected = ImportFixture("not_commonroad.xml");
  ASSERT_FALSE(detected.ok());
  EXPECT_EQ(detected.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(detected.status()), HasSubstr("not_commonroad.xml"));
  const std::string bytes = lanercnn::testing::ReadTextFile(
      lanercnn::testing::FixturePath("commonroad/not_commonroad.xml"));
  auto direct = ImportMap(bytes, "not_commonroad.xml", MapFormat::kCommonRoadXml, {});
  ASSERT_FALSE(direct.ok());
  EXPECT_EQ(direct.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Msg(direct.status()),
            "not_commonroad.xml: root element is <scenario>, expected <commonRoad> (not a "
            "CommonRoad scenario)");
}

TEST(CommonRoadImporter, BadCoordinatesAndShortBoundsNameTheLanelet) {
  const std::string bound2 = Points({{0, 1.75}, {10, 1.75}});
  auto missing_y = ImportString(Scenario(
      "<lanelet id=\"7\"><leftBound>" + bound2 +
      "</leftBound><rightBound><point><x>0</x><y>-1.75</y></point><point><x>10</x></point>"
      "</rightBound></lanelet>\n"));
  ASSERT_FALSE(missing_y.ok());
  EXPECT_THAT(Msg(missing_y.status()),
              StartsWith("inline.xml:3: lanelet 7: rightBound point 1: missing <y>"));

  for (const char* bad : {"inf", "-inf", "1e999", "abc", "", "1.5x"}) {
    auto g = ImportString(Scenario(absl::StrFormat(
        "<lanelet id=\"8\"><leftBound><point><x>0</x><y>1</y></point><point><x>%s</x><y>1</y>"
        "</point></leftBound><rightBound>%s</rightBound></lanelet>\n",
        bad, bound2)));
    ASSERT_FALSE(g.ok()) << bad;
    EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(Msg(g.status()), HasSubstr("lanelet 8: leftBound point 1: x")) << bad;
  }

  auto one_point = ImportString(Scenario(
      "<lanelet id=\"9\"><leftBound><point><x>0</x><y>1</y></point></leftBound><rightBound>" +
      bound2 + "</rightBound></lanelet>\n"));
  ASSERT_FALSE(one_point.ok());
  EXPECT_THAT(Msg(one_point.status()), HasSubstr("lanelet 9: leftBound has 1 point(s)"));

  auto no_right = ImportString(
      Scenario("<lanelet id=\"5\"><leftBound>" + bound2 + "</leftBound></lanelet>\n"));
  ASSERT_FALSE(no_right.ok());
  EXPECT_THAT(Msg(no_right.status()), HasSubstr("lanelet 5: missing <rightBound>"));

  auto dup = ImportString(Scenario(StraightLanelet("4", 0, 10, 0, "") +
                                   StraightLanelet("4", 10, 20, 0, "")));
  ASSERT_FALSE(dup.ok());
  EXPECT_THAT(Msg(dup.status()), HasSubstr("lanelet 4: duplicate lanelet id"));

  auto no_lanelets = ImportString(Scenario("<location/>\n"));
  ASSERT_FALSE(no_lanelets.ok());
  EXPECT_THAT(Msg(no_lanelets.status()), HasSubstr("no <lanelet>"));
}

TEST(CommonRoadImporter, DanglingAdjacentAndPredecessorRefsAreErrors) {
  for (const char* rel : {"<predecessor ref=\"77\"/>", "<adjacentLeft ref=\"77\" drivingDir=\"same\"/>",
                          "<adjacentRight ref=\"77\" drivingDir=\"opposite\"/>"}) {
    auto g = ImportString(Scenario(StraightLanelet("1", 0, 10, 0, rel)));
    ASSERT_FALSE(g.ok()) << rel;
    EXPECT_THAT(Msg(g.status()), HasSubstr("inline.xml:3: lanelet 1: ")) << rel;
    EXPECT_THAT(Msg(g.status()), HasSubstr("ref 77")) << rel;
  }
}

// ---- Attribute rules --------------------------------------------------------------------

TEST(CommonRoadImporter, PedestrianLaneletsAreSkippedWithAWarning) {
  auto g = ImportString(Scenario(
      StraightLanelet("1", 0, 10, 0, "<successor ref=\"2\"/><laneletType>urban</laneletType>") +
      StraightLanelet("2", 10, 20, 0,
                      "<predecessor ref=\"1\"/><laneletType>crosswalk</laneletType>") +
      StraightLanelet("3", 0, 10, 5, "<laneletType>sidewalk</laneletType>")));
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 1u);
  EXPECT_TRUE(g->relations.empty());
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("inline.xml: lanelet 2: skipped")));
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("inline.xml: lanelet 3: skipped")));
}

TEST(CommonRoadImporter, LaneTypes) {
  auto g = ImportString(Scenario(
      StraightLanelet("1", 0, 10, 0, "<laneletType>interstate</laneletType>"
                                     "<laneletType>mainCarriageWay</laneletType>") +
      StraightLanelet("2", 0, 10, 4, "<laneletType>highway</laneletType>") +
      StraightLanelet("3", 0, 10, 8, "<laneletType>busLane</laneletType>") +
      StraightLanelet("4", 0, 10, 12, "<laneletType>bicycleLane</laneletType>") +
      StraightLanelet("5", 0, 10, 16, "<laneletType>country</laneletType>") +
      StraightLanelet("6", 0, 10, 20, "<laneletType>unknown</laneletType>") +
      StraightLanelet("7", 0, 10, 24, "")));
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(LaneById(*g, "1").attributes.lane_type, LaneType::kHighway);
  EXPECT_EQ(LaneById(*g, "2").attributes.lane_type, LaneType::kHighway);
  EXPECT_EQ(LaneById(*g, "3").attributes.lane_type, LaneType::kBus);
  EXPECT_EQ(LaneById(*g, "4").attributes.lane_type, LaneType::kBike);
  EXPECT_EQ(LaneById(*g, "5").attributes.lane_type, LaneType::kVehicle);
  EXPECT_EQ(LaneById(*g, "6").attributes.lane_type, LaneType::kVehicle);
  EXPECT_EQ(LaneById(*g, "7").attributes.lane_type, LaneType::kVehicle);
}

TEST(CommonRoadImporter, TurnFromGeometryAndFromIntersectionLists) {
  // A quarter circle about (0, -20): starts heading +x, ends heading -y. The
  // left bound is the outer arc.
  std::vector<Point2> left_outer, right_inner;
  for (int i = 0; i <= 6; ++i) {
    const double a = (90.0 * i / 6) * 3.14159265358979 / 180.0;
    left_outer.push_back({21.75 * std::sin(a), -20 + 21.75 * std::cos(a)});
    right_inner.push_back({18.25 * std::sin(a), -20 + 18.25 * std::cos(a)});
  }
  const std::string curve =
      "<leftBound>" + Points(left_outer) + "</leftBound><rightBound>" + Points(right_inner) +
      "</rightBound>";
  auto g = ImportString(Scenario(
      "<lanelet id=\"1\">" + curve + "</lanelet>\n" +                       // geometry: right
      "<lanelet id=\"2\">" + curve + "</lanelet>\n" +                       // listed straight only
      "<lanelet id=\"3\">" + curve + "</lanelet>\n" +                       // listed left and right
      StraightLanelet("4", -10, 0, 0, "") +                                 // incoming
      "<intersection id=\"9\"><incoming id=\"10\"><incomingLanelet ref=\"4\"/>"
      "<successorsStraight ref=\"2\"/><successorsLeft ref=\"3\"/><successorsRight ref=\"3\"/>"
      "</incoming></intersection>\n"));
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(LaneById(*g, "1").attributes.turn, TurnDirection::kRight);
  EXPECT_FALSE(LaneById(*g, "1").attributes.is_intersection);
  EXPECT_EQ(LaneById(*g, "2").attributes.turn, TurnDirection::kStraight);
  EXPECT_TRUE(LaneById(*g, "2").attributes.is_intersection);
  EXPECT_EQ(LaneById(*g, "3").attributes.turn, TurnDirection::kRight);
  EXPECT_TRUE(LaneById(*g, "3").attributes.is_intersection);
  EXPECT_EQ(LaneById(*g, "4").attributes.turn, TurnDirection::kStraight);
  EXPECT_FALSE(LaneById(*g, "4").attributes.is_intersection);
}

TEST(CommonRoadImporter, SpeedSignsStopSignsAndStopLines) {
  auto g = ImportString(Scenario(
      StraightLanelet("1", 0, 10, 0, "<trafficSignRef ref=\"50\"/>") +
      StraightLanelet("2", 0, 10, 4, "<trafficSignRef ref=\"51\"/>") +
      StraightLanelet("3", 0, 10, 8, "<stopLine><lineMarking>solid</lineMarking></stopLine>") +
      StraightLanelet("4", 0, 10, 12, "<trafficSignRef ref=\"52\"/>") +
      StraightLanelet("5", 0, 10, 16, "<trafficSignRef ref=\"404\"/>") +
      "<trafficSign id=\"50\"><trafficSignElement><trafficSignID>R2-1</trafficSignID>"
      "<additionalValue>15.6464</additionalValue></trafficSignElement>"
      "<virtual>true</virtual></trafficSign>\n"
      "<trafficSign id=\"51\"><trafficSignElement><trafficSignID>R1-1</trafficSignID>"
      "</trafficSignElement></trafficSign>\n"
      "<trafficSign id=\"52\"><trafficSignElement><trafficSignID>205</trafficSignID>"
      "</trafficSignElement><trafficSignElement><trafficSignID>274</trafficSignID>"
      "<additionalValue>22.22</additionalValue></trafficSignElement></trafficSign>\n"));
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_DOUBLE_EQ(LaneById(*g, "1").attributes.speed_limit_mps.value_or(0), 15.6464);
  EXPECT_EQ(LaneById(*g, "1").attributes.traffic_control, TrafficControl::kNone);
  EXPECT_EQ(LaneById(*g, "2").attributes.traffic_control, TrafficControl::kStopSign);
  EXPECT_FALSE(LaneById(*g, "2").attributes.speed_limit_mps.has_value());
  EXPECT_EQ(LaneById(*g, "3").attributes.traffic_control, TrafficControl::kStopSign);
  EXPECT_EQ(LaneById(*g, "4").attributes.traffic_control, TrafficControl::kYield);
  EXPECT_DOUBLE_EQ(LaneById(*g, "4").attributes.speed_limit_mps.value_or(0), 22.22);
  EXPECT_EQ(LaneById(*g, "5").attributes.traffic_control, TrafficControl::kNone);
  EXPECT_THAT(g->warnings,
              ::testing::Contains("inline.xml: lanelet 5: trafficSignRef 404 names no "
                                  "trafficSign; ignored"));
}

TEST(CommonRoadImporter, DrivingDirectionAndOddRelations) {
  auto g = ImportString(Scenario(
      StraightLanelet("1", 0, 10, 0,
                      "<adjacentLeft ref=\"2\" drivingDir=\"same\"/>"
                      "<adjacentRight ref=\"3\"/>"
                      "<successor ref=\"1\"/>") +
      StraightLanelet("2", 0, 10, 3.5, "<adjacentRight ref=\"1\" drivingDir=\"same\"/>") +
      StraightLanelet("3", 10, 0, -3.5, "<adjacentRight ref=\"1\" drivingDir=\"opposite\"/>")));
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_TRUE(FindRelation(*g, "1", "2", LaneRelationType::kLeft)->same_direction);
  EXPECT_TRUE(FindRelation(*g, "2", "1", LaneRelationType::kRight)->same_direction);
  EXPECT_FALSE(FindRelation(*g, "3", "1", LaneRelationType::kRight)->same_direction);
  // No drivingDir: assumed same, with a warning; a self-successor is dropped.
  EXPECT_TRUE(FindRelation(*g, "1", "3", LaneRelationType::kRight)->same_direction);
  EXPECT_EQ(CountRelations(*g, "1", "1", LaneRelationType::kSuccessor), 0);
  EXPECT_EQ(g->relations.size(), 4u);
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("inline.xml: lanelet 1: adjacentRight")));
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("inline.xml: lanelet 1: successor")));
}

TEST(CommonRoadImporter, UnknownLocationIsNotAnOrigin) {
  for (const char* loc : {"<location><gpsLatitude>0.0</gpsLatitude><gpsLongitude>0.0</gpsLongitude>"
                          "</location>",
                          "<location><gpsLatitude>999.0</gpsLatitude><gpsLongitude>999.0"
                          "</gpsLongitude></location>",
                          "<location><geoNameId>-999</geoNameId></location>"}) {
    auto g = ImportString(Scenario(std::string(loc) + "\n" + StraightLanelet("1", 0, 10, 0, "")));
    ASSERT_TRUE(g.ok()) << g.status();
    EXPECT_FALSE(g->frame.origin_lat.has_value()) << loc;
    EXPECT_EQ(g->frame.description, "CommonRoad 2020a ZAM_Inline-1_1_T-1, local metric frame");
  }
}

// ---- Real data --------------------------------------------------------------------------

// Every CommonRoad file in the shared data goes through detection, import and
// validation. Kept fast on purpose (~970 files, ~550 MB of XML once inflated).
TEST(CommonRoadImporterRealData, EveryFileImports) {
  LANERCNN_REQUIRE_DATA("commonroad_sind");
  const auto start = std::chrono::steady_clock::now();
  for (const char* source :
       {"commonroad_sind", "commonroad_ngsim", "commonroad_highd", "commonroad_exid"}) {
    const auto dir = lanercnn::testing::DataDir() / source;
    if (!std::filesystem::exists(dir)) {
      ADD_FAILURE() << "missing " << dir;
      continue;
    }
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      const std::string name = entry.path().filename().string();
      if (name.ends_with(".xml") || name.ends_with(".xml.gz")) files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
    EXPECT_FALSE(files.empty()) << dir;
    size_t lanes = 0, relations = 0, successors = 0, warnings = 0, failures = 0;
    std::map<std::string, int> versions;
    for (const auto& path : files) {
      auto bytes = ReadFile(path.string());
      ASSERT_TRUE(bytes.ok()) << bytes.status();
      const std::string name = path.filename().string();
      auto g = ImportMap(*bytes, name, MapFormat::kUnspecified, {});
      if (!g.ok()) {
        ++failures;
        ADD_FAILURE() << g.status();
        continue;
      }
      lanes += g->lanes.size();
      relations += g->relations.size();
      successors += std::count_if(g->relations.begin(), g->relations.end(), [](const auto& r) {
        return r.type == LaneRelationType::kSuccessor;
      });
      warnings += g->warnings.size();
      ++versions[g->frame.description.substr(0, g->frame.description.find(' ', 11))];
      if (std::string_view(source) == "commonroad_sind") {
        EXPECT_EQ(g->lanes.size(), 46u) << name;
      }
      if (std::string_view(source) == "commonroad_highd") {
        EXPECT_TRUE(std::all_of(g->lanes.begin(), g->lanes.end(), [](const Lane& l) {
          return l.attributes.lane_type == LaneType::kHighway;
        })) << name;
      }
    }
    std::string version_text;
    for (const auto& [v, n] : versions) version_text += absl::StrFormat(" [%s: %d]", v, n);
    std::printf("%-17s %4zu files  %6zu lanes  %6zu relations (%zu successor)  %zu warnings  "
                "%zu failures%s\n",
                source, files.size(), lanes, relations, successors, warnings, failures,
                version_text.c_str());
    EXPECT_EQ(failures, 0u) << source;
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("all CommonRoad real data imported in %.1f s\n", seconds);
}

}  // namespace
}  // namespace lanercnn::mapdb
