// Tests of the Argoverse 2 map JSON importer: exact relations on a tiny
// fixture, error messages for malformed input, and every real archive.
#include <algorithm>
#include <filesystem>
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

constexpr char kTiny[] = "argoverse/log_map_archive_tiny____PIT_city_1.json";

absl::StatusOr<LaneGraph> ImportFixture(const std::string& name) {
  return ImportArgoverse2Json(ReadTextFile(FixturePath(name)), name, {});
}

absl::StatusOr<LaneGraph> ImportText(const std::string& text) {
  return ImportArgoverse2Json(text, "inline.json", {});
}

// A one-segment archive whose first centerline point is `point`.
std::string OneSegment(const std::string& point) {
  return R"({"lane_segments": {"7": {"id": 7, "centerline": [)" + point +
         R"(, {"x": 1.0, "y": 0.0, "z": 0.0}], "successors": [], "predecessors": []}}})";
}

TEST(Argoverse2ImporterTest, TinyFixtureLanesAndAttributes) {
  auto graph = ImportFixture(kTiny);
  ASSERT_TRUE(graph.ok()) << graph.status();
  ASSERT_EQ(graph->lanes.size(), 5u);
  std::vector<std::string> ids;
  for (const Lane& lane : graph->lanes) ids.push_back(lane.source_id);
  EXPECT_THAT(ids, ElementsAre("100", "101", "102", "103", "104"));

  const Lane& l100 = graph->lanes[0];
  EXPECT_EQ(l100.centerline, (Polyline{{0, 0}, {10, 0}, {20, 0}}));
  EXPECT_EQ(l100.left_boundary, (Polyline{{0, 1.75}, {20, 1.75}}));
  EXPECT_EQ(l100.right_boundary, (Polyline{{0, -1.75}, {20, -1.75}}));
  EXPECT_EQ(l100.attributes.lane_type, LaneType::kVehicle);
  EXPECT_EQ(l100.attributes.turn, TurnDirection::kStraight);
  EXPECT_FALSE(l100.attributes.is_intersection);
  EXPECT_EQ(l100.attributes.traffic_control, TrafficControl::kUnknown);

  const Lane& l101 = graph->lanes[1];
  EXPECT_EQ(l101.attributes.lane_type, LaneType::kBus);
  EXPECT_TRUE(l101.attributes.is_intersection);
  EXPECT_EQ(l101.attributes.turn, TurnDirection::kLeft);  // Heads east, ends heading ~north-east.
  EXPECT_TRUE(l101.left_boundary.empty());

  EXPECT_EQ(graph->lanes[2].attributes.lane_type, LaneType::kBike);

  // 103 has no centerline: it is the mean of its boundaries.
  const Lane& l103 = graph->lanes[3];
  ASSERT_EQ(l103.centerline.size(), 3u);
  EXPECT_DOUBLE_EQ(l103.centerline.front().x, -20.0);
  EXPECT_DOUBLE_EQ(l103.centerline.front().y, 3.5);
  EXPECT_DOUBLE_EQ(l103.centerline.back().x, 0.0);
  EXPECT_DOUBLE_EQ(l103.centerline.back().y, 3.5);

  EXPECT_EQ(graph->frame.kind, "local");
  EXPECT_EQ(graph->frame.description, "Argoverse 2 city frame PIT (map PIT_city_1)");
}

TEST(Argoverse2ImporterTest, TinyFixtureRelationsAreExact) {
  auto graph = ImportFixture(kTiny);
  ASSERT_TRUE(graph.ok()) << graph.status();
  using T = LaneRelationType;
  // 103 -> 102 is listed twice (103.successors and 102.predecessors) and kept once;
  // 999, 888 (successor/predecessor) and 777 (left neighbour) are outside the file.
  EXPECT_THAT(graph->relations,
              ElementsAre(LaneRelation{0, 1, T::kSuccessor, true, false},
                          LaneRelation{0, 2, T::kLeft, true, false},
                          LaneRelation{2, 0, T::kRight, true, false},
                          LaneRelation{3, 2, T::kSuccessor, true, false},
                          // 104 drives the other way: a neighbour across the centre line.
                          LaneRelation{3, 4, T::kLeft, false, false},
                          LaneRelation{4, 3, T::kLeft, false, false}));
  EXPECT_EQ(graph->inferred_relation_count(), 0);
  EXPECT_THAT(graph->warnings,
              ElementsAre("log_map_archive_tiny____PIT_city_1.json: 3 references to lane "
                          "segments outside the file were dropped"));
}

TEST(Argoverse2ImporterTest, DetectedAndValidatedThroughImportMap) {
  const std::string bytes = ReadTextFile(FixturePath(kTiny));
  auto format = DetectMapFormat(kTiny, bytes);
  ASSERT_TRUE(format.ok()) << format.status();
  EXPECT_EQ(*format, MapFormat::kArgoverse2Json);
  auto graph = ImportMap(bytes, kTiny, MapFormat::kUnspecified, {});
  ASSERT_TRUE(graph.ok()) << graph.status();
  EXPECT_EQ(graph->lanes.size(), 5u);
}

TEST(Argoverse2ImporterTest, CityIsOptionalInTheFileName) {
  auto graph = ImportArgoverse2Json(ReadTextFile(FixturePath(kTiny)), "/x/log_map_archive_abc.json",
                                    {});
  ASSERT_TRUE(graph.ok()) << graph.status();
  EXPECT_EQ(graph->frame.description, "Argoverse 2 city frame");
}

TEST(Argoverse2ImporterTest, TruncatedJsonNamesFileAndPosition) {
  const std::string name = "argoverse/av2_truncated.json";
  const std::string bytes = ReadTextFile(FixturePath(name));
  auto graph = ImportFixture(name);
  ASSERT_FALSE(graph.ok());
  EXPECT_EQ(graph.status().code(), absl::StatusCode::kInvalidArgument);
  // The file stops inside a string: nlohmann's own words, and where.
  const std::string line = std::to_string(LineOfOffset(bytes, bytes.size()));
  EXPECT_EQ(Message(graph.status()),
            name + ": malformed JSON at byte " + std::to_string(bytes.size()) + " (line " + line +
                "): parse error at line " + line +
                ", column 43: syntax error while parsing object key - invalid string: missing "
                "closing quote; last read: '\"'; expected string literal");
}

TEST(Argoverse2ImporterTest, NaNCoordinateNamesSegmentAndField) {
  auto graph = ImportFixture("argoverse/av2_nan_coordinate.json");
  ASSERT_FALSE(graph.ok());
  EXPECT_EQ(graph.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Message(graph.status()),
            "argoverse/av2_nan_coordinate.json: lane segment 101: centerline[1].x is NaN or "
            "infinite");
}

TEST(Argoverse2ImporterTest, BadCoordinatesNameSegmentAndField) {
  auto missing = ImportText(OneSegment(R"({"y": 0.0, "z": 0.0})"));
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(Message(missing.status()), "inline.json: lane segment 7: centerline[0].x is missing");

  auto text = ImportText(OneSegment(R"({"x": 0.0, "y": "north", "z": 0.0})"));
  ASSERT_FALSE(text.ok());
  EXPECT_EQ(Message(text.status()),
            "inline.json: lane segment 7: centerline[0].y is not a number");

  // nlohmann refuses out-of-range literals rather than reading infinity.
  auto huge = ImportText(OneSegment(R"({"x": 1e999, "y": 0.0, "z": 0.0})"));
  ASSERT_FALSE(huge.ok());
  EXPECT_THAT(Message(huge.status()), HasSubstr("inline.json: malformed JSON at byte"));
  EXPECT_THAT(Message(huge.status()), HasSubstr("number overflow parsing '1e999'"));

  auto not_point = ImportText(OneSegment("[0.0, 0.0]"));
  ASSERT_FALSE(not_point.ok());
  EXPECT_THAT(Message(not_point.status()), HasSubstr("centerline[0] is not an {x, y, z} object"));
}

TEST(Argoverse2ImporterTest, BadFieldsNameSegmentAndField) {
  auto bad_successors = ImportText(
      R"({"lane_segments": {"7": {"centerline": [{"x": 0, "y": 0}, {"x": 1, "y": 0}],
          "successors": [1.5]}}})");
  ASSERT_FALSE(bad_successors.ok());
  EXPECT_EQ(Message(bad_successors.status()),
            "inline.json: lane segment 7: successors[0] is not a lane segment id (integer or "
            "string)");

  auto bad_flag = ImportText(
      R"({"lane_segments": {"7": {"centerline": [{"x": 0, "y": 0}, {"x": 1, "y": 0}],
          "is_intersection": "yes"}}})");
  ASSERT_FALSE(bad_flag.ok());
  EXPECT_EQ(Message(bad_flag.status()),
            "inline.json: lane segment 7: is_intersection is not a boolean");

  auto no_geometry = ImportText(R"({"lane_segments": {"7": {"lane_type": "VEHICLE"}}})");
  ASSERT_FALSE(no_geometry.ok());
  EXPECT_THAT(Message(no_geometry.status()),
              HasSubstr("inline.json: lane segment 7: centerline is missing"));

  auto zero_length = ImportText(OneSegment(R"({"x": 1.0, "y": 0.0})"));
  ASSERT_FALSE(zero_length.ok());
  EXPECT_THAT(Message(zero_length.status()),
              HasSubstr("lane segment 7: centerline has zero length"));
}

TEST(Argoverse2ImporterTest, NaNOutsideLanesIsStillMalformed) {
  auto graph = ImportText(
      R"({"lane_segments": {"7": {"centerline": [{"x": 0, "y": 0}, {"x": 1, "y": 0}]}},
          "drivable_areas": {"1": {"area_boundary": [{"x": NaN, "y": 0}]}}})");
  ASSERT_FALSE(graph.ok());
  EXPECT_THAT(Message(graph.status()), HasSubstr("inline.json: malformed JSON at byte"));
}

TEST(Argoverse2ImporterTest, EmptyAndWrongFormat) {
  auto empty = ImportFixture("argoverse/empty.json");
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(Message(empty.status()), "argoverse/empty.json: the file is empty");

  auto wrong = ImportFixture("argoverse/av2_wrong_format.json");
  ASSERT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(wrong.status()),
              HasSubstr("argoverse/av2_wrong_format.json: JSON has no \"lane_segments\" key"));

  auto array = ImportText("[1, 2, 3]");
  ASSERT_FALSE(array.ok());
  EXPECT_THAT(Message(array.status()), HasSubstr("top level is not a JSON object"));

  auto no_lanes = ImportText(R"({"lane_segments": {}})");
  ASSERT_FALSE(no_lanes.ok());
  EXPECT_THAT(Message(no_lanes.status()), HasSubstr("\"lane_segments\" is empty"));

  // Through ImportMap the empty file is rejected by detection, with the same words.
  auto detected = ImportMap("", "empty.json", MapFormat::kUnspecified, {});
  ASSERT_FALSE(detected.ok());
  EXPECT_THAT(Message(detected.status()), HasSubstr("empty.json: the file is empty"));
}

TEST(Argoverse2ImporterTest, GarbageNeverThrows) {
  // Prefixes of a valid archive exercise every parser state; none may throw or succeed.
  const std::string bytes = ReadTextFile(FixturePath(kTiny));
  for (size_t n = 0; n + 2 < bytes.size(); n += 37) {
    auto graph = ImportArgoverse2Json(bytes.substr(0, n), "prefix.json", {});
    EXPECT_FALSE(graph.ok()) << n;
  }
  EXPECT_FALSE(ImportText(std::string("\xff\xfe{\"lane_segments\"", 18)).ok());
}

TEST(Argoverse2ImporterTest, RealArchivesImport) {
  LANERCNN_REQUIRE_DATA("argoverse2");
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(DataDir() / "argoverse2")) {
    const std::string name = entry.path().filename().string();
    if (entry.is_regular_file() && name.starts_with("log_map_archive_") &&
        name.ends_with(".json")) {
      files.push_back(entry.path());
    }
  }
  std::sort(files.begin(), files.end());
  ASSERT_FALSE(files.empty());
  for (const auto& path : files) {
    SCOPED_TRACE(path.string());
    auto bytes = ReadFile(path.string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    auto graph = ImportMap(*bytes, path.filename().string(), MapFormat::kUnspecified, {});
    ASSERT_TRUE(graph.ok()) << graph.status();
    int successors = 0, same = 0, opposite = 0, intersections = 0;
    for (const LaneRelation& r : graph->relations) {
      if (r.type == LaneRelationType::kSuccessor) ++successors;
      else (r.same_direction ? same : opposite)++;
    }
    for (const Lane& lane : graph->lanes) intersections += lane.attributes.is_intersection;
    EXPECT_GT(successors, 0);
    EXPECT_EQ(graph->inferred_relation_count(), 0);
    std::cout << path.filename().string() << ": " << graph->lanes.size() << " lanes ("
              << intersections << " in intersections), " << graph->relations.size()
              << " relations: " << successors << " successor, " << same
              << " same-direction and " << opposite << " opposite-direction neighbour; "
              << graph->frame.description << "\n";
    for (const std::string& w : graph->warnings) std::cout << "  warning: " << w << "\n";
  }
}

}  // namespace
}  // namespace lanercnn::mapdb
