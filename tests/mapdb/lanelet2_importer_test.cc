// Tests of the Lanelet2 OSM importer: hand-made fixtures (tests/fixtures/lanelet2),
// the project's demo map (data/demo_intersection.osm) and, when present, the
// real INTERACTION and Lanelet2-example maps with INTERACTION tracks.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "absl/strings/str_format.h"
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
using ::lanercnn::testing::SourcePath;
using ::testing::HasSubstr;

std::string Fixture(const std::string& name) {
  return ReadTextFile(FixturePath("lanelet2/" + name));
}

absl::StatusOr<LaneGraph> ImportFixture(const std::string& name, const ImportOptions& options = {}) {
  return ImportLanelet2Osm(Fixture(name), name, options);
}

const Lane* FindLane(const LaneGraph& g, const std::string& source_id) {
  for (const Lane& lane : g.lanes) {
    if (lane.source_id == source_id) return &lane;
  }
  return nullptr;
}

// A relation written with source ids, for readable expectations.
using NamedRelation = std::tuple<std::string, std::string, LaneRelationType, bool>;

std::set<NamedRelation> NamedRelations(const LaneGraph& g) {
  std::set<NamedRelation> out;
  for (const LaneRelation& r : g.relations) {
    out.emplace(g.lanes[r.from].source_id, g.lanes[r.to].source_id, r.type, r.same_direction);
  }
  return out;
}

// A minimal OSM document: nodes given as (id, lat, lon), ways as (id, node
// ids), and raw relation XML.
struct MiniMap {
  std::vector<std::tuple<int, double, double>> nodes;
  std::vector<std::pair<int, std::vector<int>>> ways;
  std::vector<std::string> relations;
  std::string Xml() const {
    std::string xml = "<?xml version='1.0'?>\n<osm version='0.6'>\n";
    for (const auto& [id, lat, lon] : nodes) {
      xml += absl::StrFormat("  <node id='%d' lat='%.9f' lon='%.9f' />\n", id, lat, lon);
    }
    for (const auto& [id, refs] : ways) {
      xml += absl::StrFormat("  <way id='%d'>\n", id);
      for (int r : refs) xml += absl::StrFormat("    <nd ref='%d' />\n", r);
      xml += "  </way>\n";
    }
    for (const std::string& r : relations) xml += r;
    return xml + "</osm>\n";
  }
};

std::string Lanelet(int id, int left, int right, const std::string& extra = "") {
  return absl::StrFormat(
      "  <relation id='%d'>\n    <member type='way' ref='%d' role='left' />\n"
      "    <member type='way' ref='%d' role='right' />\n%s"
      "    <tag k='type' v='lanelet' />\n    <tag k='subtype' v='road' />\n  </relation>\n",
      id, left, right, extra);
}

std::string Tag(const std::string& k, const std::string& v) {
  return absl::StrFormat("    <tag k='%s' v='%s' />\n", k, v);
}

// One eastbound lanelet (ways 10 left, 11 right) near lat 49, lon 8.4 with
// extra member/tag lines.
MiniMap OneLanelet(const std::string& extra) {
  MiniMap m;
  m.nodes = {{1, 49.0, 8.4}, {2, 49.0, 8.4004}, {3, 49.00003, 8.4}, {4, 49.00003, 8.4004}};
  m.ways = {{10, {3, 4}}, {11, {1, 2}}};
  m.relations = {Lanelet(7, 10, 11, extra)};
  return m;
}

// ---- The tiny fixture ------------------------------------------------------------

TEST(Lanelet2ImporterTest, TinyMapLanesAndRelations) {
  auto g = ImportFixture("tiny.osm");
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 4u);  // The crosswalk is skipped.
  EXPECT_EQ(g->lanes[0].source_id, "1");
  EXPECT_EQ(g->lanes[1].source_id, "2");
  EXPECT_EQ(g->lanes[2].source_id, "3");
  EXPECT_EQ(g->lanes[3].source_id, "4");
  const std::set<NamedRelation> expected = {
      {"1", "3", LaneRelationType::kSuccessor, true},
      {"1", "2", LaneRelationType::kLeft, true},   // 1.left == 2.right, same way round.
      {"2", "1", LaneRelationType::kRight, true},
      {"2", "4", LaneRelationType::kLeft, false},  // Back to back across the centre line.
      {"4", "2", LaneRelationType::kLeft, false},
  };
  EXPECT_EQ(NamedRelations(*g), expected);
  EXPECT_EQ(g->relations.size(), expected.size());
  EXPECT_EQ(g->inferred_relation_count(), 0);
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr(
                               "tiny.osm: skipped 1 lanelets that are not for vehicles (crosswalk 1)")));
  EXPECT_TRUE(ValidateLaneGraph(*g, "tiny.osm").ok());
}

TEST(Lanelet2ImporterTest, TinyMapOrientsBounds) {
  auto g = ImportFixture("tiny.osm");
  ASSERT_TRUE(g.ok()) << g.status();
  // Lanelet 1: its right way 100 is drawn westwards; it must come out eastwards.
  const Lane* a = FindLane(*g, "1");
  ASSERT_NE(a, nullptr);
  EXPECT_GT(a->centerline.back().x - a->centerline.front().x, 25.0);
  ASSERT_EQ(a->right_boundary.size(), 2u);
  EXPECT_LT(a->right_boundary.front().x, a->right_boundary.back().x);
  EXPECT_GT(a->left_boundary.front().y, a->right_boundary.front().y);  // Left is north.
  // 0.00003 degrees of latitude apart, 0.0004 degrees of longitude long.
  EXPECT_NEAR(a->left_boundary.front().y - a->right_boundary.front().y, 3.336, 0.01);
  EXPECT_NEAR(PolylineLength(a->centerline), 29.24, 0.1);
  // Lanelet 4: both ways drawn east, but its left bound is the southern one,
  // so it drives west.
  const Lane* e = FindLane(*g, "4");
  ASSERT_NE(e, nullptr);
  EXPECT_LT(e->centerline.back().x - e->centerline.front().x, -25.0);
  EXPECT_LT(e->left_boundary.front().y, e->right_boundary.front().y);
  EXPECT_GT(e->left_boundary.front().x, e->left_boundary.back().x);
  // The centreline lies between the bounds.
  EXPECT_NEAR(a->centerline.front().y,
              0.5 * (a->left_boundary.front().y + a->right_boundary.front().y), 1e-6);
}

TEST(Lanelet2ImporterTest, TinyMapAttributes) {
  auto g = ImportFixture("tiny.osm");
  ASSERT_TRUE(g.ok()) << g.status();
  const Lane* a = FindLane(*g, "1");
  const Lane* b = FindLane(*g, "2");
  const Lane* c = FindLane(*g, "3");
  const Lane* e = FindLane(*g, "4");
  ASSERT_TRUE(a && b && c && e);
  ASSERT_TRUE(a->attributes.speed_limit_mps.has_value());
  EXPECT_NEAR(*a->attributes.speed_limit_mps, 25 * 0.44704, 1e-9);  // sign_type 25mph.
  EXPECT_NEAR(*b->attributes.speed_limit_mps, 25 * 0.44704, 1e-9);
  EXPECT_NEAR(*c->attributes.speed_limit_mps, 50 / 3.6, 1e-9);  // Tag speed_limit=50 (km/h).
  EXPECT_EQ(a->attributes.traffic_control, TrafficControl::kNone);  // Has right of way.
  EXPECT_EQ(b->attributes.traffic_control, TrafficControl::kStopSign);  // Yields at usR1-1.
  EXPECT_EQ(c->attributes.traffic_control, TrafficControl::kNone);  // No regulatory element.
  EXPECT_EQ(e->attributes.traffic_control, TrafficControl::kNone);  // Speed limit only.
  for (const Lane& lane : g->lanes) {
    EXPECT_EQ(lane.attributes.lane_type, LaneType::kVehicle) << lane.source_id;
    EXPECT_EQ(lane.attributes.turn, TurnDirection::kStraight) << lane.source_id;
    EXPECT_FALSE(lane.attributes.is_intersection) << lane.source_id;
  }
}

TEST(Lanelet2ImporterTest, TinyMapFrameIsMeanOrigin) {
  auto g = ImportFixture("tiny.osm");
  ASSERT_TRUE(g.ok()) << g.status();
  const MapFrame& f = g->frame;
  EXPECT_EQ(f.kind, "utm");
  EXPECT_EQ(f.utm_zone, 32);
  EXPECT_TRUE(f.utm_north);
  ASSERT_TRUE(f.origin_lat.has_value() && f.origin_lon.has_value());
  // Mean of the 16 nodes' lat/lon in tiny.osm.
  EXPECT_NEAR(*f.origin_lat, 49.000025625, 1e-9);
  EXPECT_NEAR(*f.origin_lon, 8.400400625, 1e-9);
  // UTM 32N of that point by an independent Krueger-series computation.
  EXPECT_NEAR(f.origin_x, 456143.921, 0.01);
  EXPECT_NEAR(f.origin_y, 5427631.821, 0.01);
  EXPECT_THAT(f.proj_definition, HasSubstr("+proj=utm +zone=32"));
  EXPECT_THAT(f.description, HasSubstr("mean"));
  for (const Lane& lane : g->lanes) {
    for (const Point2& p : lane.centerline) {
      EXPECT_LT(std::hypot(p.x, p.y), 40.0) << "lane " << lane.source_id;
    }
  }
}

TEST(Lanelet2ImporterTest, GivenOriginShiftsTheFrame) {
  auto mean = ImportFixture("tiny.osm");
  ImportOptions options;
  options.origin_lat = 49.0;
  options.origin_lon = 8.4;
  auto given = ImportFixture("tiny.osm", options);
  ASSERT_TRUE(mean.ok() && given.ok());
  EXPECT_EQ(*given->frame.origin_lat, 49.0);
  EXPECT_EQ(*given->frame.origin_lon, 8.4);
  EXPECT_THAT(given->frame.description, HasSubstr("given origin"));
  // Same zone, so the frames differ by a pure translation.
  const double dx = mean->frame.origin_x - given->frame.origin_x;
  const double dy = mean->frame.origin_y - given->frame.origin_y;
  const Point2 pm = mean->lanes[0].centerline[0];
  const Point2 pg = given->lanes[0].centerline[0];
  EXPECT_NEAR(pg.x - pm.x, dx, 1e-6);
  EXPECT_NEAR(pg.y - pm.y, dy, 1e-6);
  // Node 1 is the given origin; it is lanelet 1's right start (its right way is reversed).
  EXPECT_NEAR(given->lanes[0].right_boundary.front().x, 0.0, 1e-6);
  EXPECT_NEAR(given->lanes[0].right_boundary.front().y, 0.0, 1e-6);

  ImportOptions half;
  half.origin_lat = 49.0;
  auto bad = ImportFixture("tiny.osm", half);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(Lanelet2ImporterTest, MapNearZeroUsesInteractionConvention) {
  MiniMap m;
  m.nodes = {{1, 0.0, 0.0}, {2, 0.0, 0.001}, {3, 0.00003, 0.0}, {4, 0.00003, 0.001}};
  m.ways = {{10, {3, 4}}, {11, {1, 2}}};
  m.relations = {Lanelet(7, 10, 11)};
  auto g = ImportLanelet2Osm(m.Xml(), "zero.osm", {});
  ASSERT_TRUE(g.ok()) << g.status();
  const MapFrame& f = g->frame;
  EXPECT_EQ(f.kind, "utm");
  EXPECT_EQ(f.utm_zone, 31);
  EXPECT_EQ(*f.origin_lat, 0.0);
  EXPECT_EQ(*f.origin_lon, 0.0);
  EXPECT_NEAR(f.origin_x, 166021.443, 0.01);  // UTM 31N easting of lat 0, lon 0.
  EXPECT_NEAR(f.origin_y, 0.0, 1e-6);
  EXPECT_THAT(f.description, HasSubstr("INTERACTION"));
  // Node 1 is (0, 0); node 2 is 0.001 degrees east, stretched by the UTM scale
  // factor 3 degrees off the central meridian (~1.001).
  const Lane& lane = g->lanes[0];
  EXPECT_NEAR(lane.right_boundary.front().x, 0.0, 1e-6);
  EXPECT_NEAR(lane.right_boundary.front().y, 0.0, 1e-6);
  EXPECT_NEAR(lane.right_boundary.back().x, 111.429, 0.01);
}

// ---- Lanelet2 semantics on small inline maps ---------------------------------------

TEST(Lanelet2ImporterTest, BidirectionalLaneletBecomesTwoLanes) {
  auto g = ImportLanelet2Osm(OneLanelet(Tag("one_way", "no")).Xml(), "two_way.osm", {});
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 2u);
  const Lane& fwd = g->lanes[0];
  const Lane& inv = g->lanes[1];
  EXPECT_EQ(fwd.source_id, "7");
  EXPECT_EQ(inv.source_id, "7:inverted");
  EXPECT_GT(fwd.centerline.back().x, fwd.centerline.front().x);
  EXPECT_LT(inv.centerline.back().x, inv.centerline.front().x);
  EXPECT_EQ(inv.left_boundary.front(), fwd.right_boundary.back());
  // The twins overlap: neither successors (no U-turn) nor neighbours.
  EXPECT_TRUE(g->relations.empty());
}

TEST(Lanelet2ImporterTest, SuccessorFallsBackToCoordinates) {
  // Lanelet 8 starts where 7 ends, but through copies of 7's end nodes (ids
  // 5, 6) 4 mm away; lanelet 9 starts 5 cm further on and joins nothing.
  MiniMap m;
  m.nodes = {{1, 49.0, 8.4},        {2, 49.0, 8.4004},         {3, 49.00003, 8.4},
             {4, 49.00003, 8.4004}, {5, 49.0, 8.40040005},     {6, 49.00003, 8.40040005},
             {7, 49.0, 8.4008},     {8, 49.00003, 8.4008},     {9, 49.0, 8.4008007},
             {10, 49.00003, 8.4008007}, {11, 49.0, 8.4012}, {12, 49.00003, 8.4012}};
  m.ways = {{20, {3, 4}}, {21, {1, 2}}, {22, {6, 8}}, {23, {5, 7}}, {24, {10, 12}},
            {25, {9, 11}}};
  m.relations = {Lanelet(7, 20, 21), Lanelet(8, 22, 23), Lanelet(9, 24, 25)};
  auto g = ImportLanelet2Osm(m.Xml(), "gap.osm", {});
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 3u);
  ASSERT_EQ(g->relations.size(), 1u);
  EXPECT_EQ(g->relations[0], (LaneRelation{0, 1, LaneRelationType::kSuccessor, true, true}));
}

TEST(Lanelet2ImporterTest, SpeedLimitUnits) {
  const std::vector<std::pair<std::string, double>> cases = {
      {"30kmh", 30 / 3.6}, {"50 km/h", 50 / 3.6}, {"15mph", 15 * 0.44704},
      {"40", 40 / 3.6},    {"13.5 m/s", 13.5},     {"80kmh", 80 / 3.6}};
  for (const auto& [text, mps] : cases) {
    auto tagged = ImportLanelet2Osm(OneLanelet(Tag("speed_limit", text)).Xml(), "s.osm", {});
    ASSERT_TRUE(tagged.ok()) << tagged.status();
    ASSERT_TRUE(tagged->lanes[0].attributes.speed_limit_mps.has_value()) << text;
    EXPECT_NEAR(*tagged->lanes[0].attributes.speed_limit_mps, mps, 1e-9) << text;

    MiniMap m = OneLanelet("    <member type='relation' ref='50' role='regulatory_element' />\n");
    m.relations.push_back("  <relation id='50'>\n" + Tag("type", "regulatory_element") +
                          Tag("subtype", "speed_limit") + Tag("sign_type", text) +
                          "  </relation>\n");
    auto regelem = ImportLanelet2Osm(m.Xml(), "s.osm", {});
    ASSERT_TRUE(regelem.ok()) << regelem.status();
    ASSERT_TRUE(regelem->lanes[0].attributes.speed_limit_mps.has_value()) << text;
    EXPECT_NEAR(*regelem->lanes[0].attributes.speed_limit_mps, mps, 1e-9) << text;
  }
  auto bad = ImportLanelet2Osm(OneLanelet(Tag("speed_limit", "fast")).Xml(), "s.osm", {});
  ASSERT_TRUE(bad.ok()) << bad.status();
  EXPECT_FALSE(bad->lanes[0].attributes.speed_limit_mps.has_value());
  EXPECT_THAT(bad->warnings, ::testing::Contains(HasSubstr("s.osm: lanelet 7: cannot parse "
                                                           "speed_limit 'fast'")));
}

TEST(Lanelet2ImporterTest, TagsOverrideInference) {
  auto g = ImportLanelet2Osm(
      OneLanelet(Tag("turn_direction", "left") + Tag("intersection", "yes")).Xml(), "t.osm", {});
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(g->lanes[0].attributes.turn, TurnDirection::kLeft);
  EXPECT_TRUE(g->lanes[0].attributes.is_intersection);

  auto odd = ImportLanelet2Osm(OneLanelet(Tag("turn_direction", "sideways")).Xml(), "t.osm", {});
  ASSERT_TRUE(odd.ok()) << odd.status();
  EXPECT_EQ(odd->lanes[0].attributes.turn, TurnDirection::kStraight);
  EXPECT_THAT(odd->warnings,
              ::testing::Contains(HasSubstr("t.osm: lanelet 7: unknown turn_direction 'sideways'")));
}

TEST(Lanelet2ImporterTest, TrafficLightAndAllWayStop) {
  for (const auto& [subtype, control] :
       std::vector<std::pair<std::string, TrafficControl>>{
           {"traffic_light", TrafficControl::kTrafficLight},
           {"all_way_stop", TrafficControl::kAllWayStop}}) {
    MiniMap m = OneLanelet("    <member type='relation' ref='50' role='regulatory_element' />\n");
    m.relations.push_back("  <relation id='50'>\n" + Tag("type", "regulatory_element") +
                          Tag("subtype", subtype) + "  </relation>\n");
    auto g = ImportLanelet2Osm(m.Xml(), "r.osm", {});
    ASSERT_TRUE(g.ok()) << g.status();
    EXPECT_EQ(g->lanes[0].attributes.traffic_control, control) << subtype;
  }
}

TEST(Lanelet2ImporterTest, SkipsNonVehicleLaneletsAndMapsLaneTypes) {
  MiniMap m;
  m.nodes = {{1, 49.0, 8.4}, {2, 49.0, 8.4004}, {3, 49.00003, 8.4}, {4, 49.00003, 8.4004}};
  m.ways = {{10, {3, 4}}, {11, {1, 2}}};
  const std::vector<std::pair<std::string, LaneType>> kept = {
      {"road", LaneType::kVehicle},      {"highway", LaneType::kHighway},
      {"play_street", LaneType::kVehicle}, {"emergency_lane", LaneType::kVehicle},
      {"bus_lane", LaneType::kBus},      {"bicycle_lane", LaneType::kBike}};
  int id = 100;
  for (const auto& [subtype, type] : kept) {
    std::string r = Lanelet(id++, 10, 11);
    r.replace(r.find("v='road'"), 8, "v='" + subtype + "'");
    m.relations.push_back(r);
  }
  for (const std::string subtype : {"crosswalk", "walkway", "stairs", "rail"}) {
    std::string r = Lanelet(id++, 10, 11);
    r.replace(r.find("v='road'"), 8, "v='" + subtype + "'");
    m.relations.push_back(r);
  }
  auto g = ImportLanelet2Osm(m.Xml(), "types.osm", {});
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), kept.size());
  for (size_t i = 0; i < kept.size(); ++i) {
    EXPECT_EQ(g->lanes[i].attributes.lane_type, kept[i].second) << kept[i].first;
  }
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr(
                               "types.osm: skipped 4 lanelets that are not for vehicles "
                               "(crosswalk 1, rail 1, stairs 1, walkway 1)")));
}

// ---- Errors --------------------------------------------------------------------------

TEST(Lanelet2ImporterTest, TruncatedXmlNamesFileAndLine) {
  const std::string bytes = Fixture("truncated.osm");
  const int last_line = 1 + static_cast<int>(std::count(bytes.begin(), bytes.end(), '\n'));
  auto g = ImportLanelet2Osm(bytes, "truncated.osm", {});
  ASSERT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(g.status().message()),
              HasSubstr(absl::StrFormat("truncated.osm:%d: XML parse error: ", last_line)));
}

TEST(Lanelet2ImporterTest, DanglingWayNamesLaneletAndWay) {
  auto g = ImportFixture("dangling_way.osm");
  ASSERT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(g.status().message()),
              HasSubstr("dangling_way.osm:85: lanelet 1: left bound way 999 does not exist"));
}

TEST(Lanelet2ImporterTest, DanglingNodeNamesLaneletAndNode) {
  auto g = ImportFixture("dangling_node.osm");
  ASSERT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  const std::string message(g.status().message());
  EXPECT_THAT(message, HasSubstr("dangling_node.osm:"));
  EXPECT_THAT(message, HasSubstr("lanelet 3: node 77 of right bound way 104 does not exist"));
}

TEST(Lanelet2ImporterTest, InvalidLatitudeNamesNodeAndLine) {
  auto g = ImportFixture("bad_lat.osm");
  ASSERT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(g.status().message()), HasSubstr("bad_lat.osm:16: node 6: invalid lat 'nan'"));
  for (const std::string lat : {"inf", "91", "", "49.0x"}) {
    MiniMap m = OneLanelet("");
    std::string xml = m.Xml();
    xml.replace(xml.find("lat='49.000000000'"), 18, "lat='" + lat + "'");
    auto bad = ImportLanelet2Osm(xml, "lat.osm", {});
    EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument) << lat;
    EXPECT_THAT(std::string(bad.status().message()), HasSubstr("lat.osm:3: node 1: invalid lat"));
  }
}

TEST(Lanelet2ImporterTest, EmptyAndNonOsmInput) {
  auto empty = ImportFixture("empty.osm");
  ASSERT_EQ(empty.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(empty.status().message()), HasSubstr("empty.osm: the file is empty"));
  auto detected = ImportMap(Fixture("empty.osm"), "empty.osm", MapFormat::kUnspecified, {});
  EXPECT_EQ(detected.status().code(), absl::StatusCode::kInvalidArgument);

  auto other = ImportLanelet2Osm("<?xml version='1.0'?>\n<commonRoad/>\n", "cr.xml", {});
  ASSERT_EQ(other.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(other.status().message()), HasSubstr("cr.xml:2: the root element is <commonRoad>"));

  MiniMap only_crosswalk = OneLanelet("");
  only_crosswalk.relations[0].replace(only_crosswalk.relations[0].find("v='road'"), 8,
                                      "v='crosswalk'");
  auto none = ImportLanelet2Osm(only_crosswalk.Xml(), "walk.osm", {});
  ASSERT_EQ(none.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(none.status().message()), HasSubstr("walk.osm: the map has no vehicle lanelets"));
}

TEST(Lanelet2ImporterTest, LaneletWithoutBoundIsAnError) {
  MiniMap m = OneLanelet("");
  m.relations[0] = "  <relation id='7'>\n    <member type='way' ref='10' role='left' />\n" +
                   Tag("type", "lanelet") + "  </relation>\n";
  auto g = ImportLanelet2Osm(m.Xml(), "half.osm", {});
  ASSERT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(g.status().message()), HasSubstr("lanelet 7: has no right bound"));
}

TEST(Lanelet2ImporterTest, ImportMapDetectsTheFormat) {
  auto g = ImportMap(Fixture("tiny.osm"), "tiny.osm", MapFormat::kUnspecified, {});
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(g->lanes.size(), 4u);
  auto explicit_format = ImportMap(Fixture("tiny.osm"), "tiny.osm", MapFormat::kLanelet2Osm, {});
  ASSERT_TRUE(explicit_format.ok()) << explicit_format.status();
  EXPECT_EQ(explicit_format->relations, g->relations);
}

// ---- The demo map ----------------------------------------------------------------------

class DemoMapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string bytes = ReadTextFile(SourcePath("data/demo_intersection.osm"));
    auto g = ImportMap(bytes, "demo_intersection.osm", MapFormat::kUnspecified, {});
    ASSERT_TRUE(g.ok()) << g.status();
    graph_ = *std::move(g);
    const size_t n = graph_.lanes.size();
    successors_.resize(n);
    predecessors_.resize(n);
    for (const LaneRelation& r : graph_.relations) {
      if (r.type != LaneRelationType::kSuccessor) continue;
      successors_[r.from].push_back(r.to);
      predecessors_[r.to].push_back(r.from);
    }
  }
  // Connectors lie inside the 20 m x 20 m junction box around the origin.
  bool IsConnector(const Lane& lane) const {
    return std::all_of(lane.centerline.begin(), lane.centerline.end(), [](const Point2& p) {
      return std::abs(p.x) < 10.5 && std::abs(p.y) < 10.5;
    });
  }
  LaneGraph graph_;
  std::vector<std::vector<int>> successors_;
  std::vector<std::vector<int>> predecessors_;
};

TEST_F(DemoMapTest, HasArmsAndConnectors) {
  ASSERT_EQ(graph_.lanes.size(), 20u);
  EXPECT_TRUE(graph_.warnings.empty()) << graph_.warnings.front();
  EXPECT_EQ(graph_.frame.utm_zone, 32);
  EXPECT_NEAR(*graph_.frame.origin_lat, 49.0, 1e-6);
  EXPECT_NEAR(*graph_.frame.origin_lon, 8.4, 1e-6);
  std::map<TurnDirection, int> turns;
  int connectors = 0;
  int signals = 0;
  for (size_t i = 0; i < graph_.lanes.size(); ++i) {
    const Lane& lane = graph_.lanes[i];
    ASSERT_TRUE(lane.attributes.speed_limit_mps.has_value());
    EXPECT_NEAR(*lane.attributes.speed_limit_mps, 50 / 3.6, 1e-9);
    if (lane.attributes.traffic_control == TrafficControl::kTrafficLight) ++signals;
    if (IsConnector(lane)) {
      ++connectors;
      ++turns[lane.attributes.turn];
      EXPECT_TRUE(lane.attributes.is_intersection) << lane.source_id;
      EXPECT_EQ(predecessors_[i].size(), 1u) << lane.source_id;
      EXPECT_EQ(successors_[i].size(), 1u) << lane.source_id;
    } else {
      EXPECT_FALSE(lane.attributes.is_intersection) << lane.source_id;
      EXPECT_EQ(lane.attributes.turn, TurnDirection::kStraight) << lane.source_id;
      EXPECT_NEAR(PolylineLength(lane.centerline), 60.0, 0.5) << lane.source_id;
    }
  }
  EXPECT_EQ(connectors, 12);
  EXPECT_EQ(turns[TurnDirection::kStraight], 4);
  EXPECT_EQ(turns[TurnDirection::kLeft], 4);
  EXPECT_EQ(turns[TurnDirection::kRight], 4);
  EXPECT_EQ(signals, 4);  // The four approaches.
}

TEST_F(DemoMapTest, IsConnectedAndEveryApproachReachesThreeExits) {
  const int n = static_cast<int>(graph_.lanes.size());
  // Weakly connected through successor relations.
  std::vector<bool> seen(n, false);
  std::vector<int> stack = {0};
  seen[0] = true;
  while (!stack.empty()) {
    const int i = stack.back();
    stack.pop_back();
    for (const auto* list : {&successors_[i], &predecessors_[i]}) {
      for (int j : *list) {
        if (!seen[j]) {
          seen[j] = true;
          stack.push_back(j);
        }
      }
    }
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), true), n);
  int approaches = 0;
  for (int i = 0; i < n; ++i) {
    if (!predecessors_[i].empty()) continue;
    ++approaches;
    ASSERT_EQ(successors_[i].size(), 3u) << graph_.lanes[i].source_id;
    std::set<int> exits;
    for (int c : successors_[i]) {
      for (int e : successors_[c]) exits.insert(e);
    }
    EXPECT_EQ(exits.size(), 3u) << graph_.lanes[i].source_id;
    for (int e : exits) EXPECT_TRUE(successors_[e].empty());
  }
  EXPECT_EQ(approaches, 4);
}

TEST_F(DemoMapTest, OncomingLanesAreOppositeNeighbours) {
  int opposite = 0;
  for (const LaneRelation& r : graph_.relations) {
    if (r.type == LaneRelationType::kSuccessor) continue;
    EXPECT_EQ(r.type, LaneRelationType::kLeft);
    EXPECT_FALSE(r.same_direction);
    ++opposite;
  }
  // 4 arms x 2, 2 straight pairs x 2, 4 left/right-turn pairs x 2.
  EXPECT_EQ(opposite, 20);
}

// ---- Real data -----------------------------------------------------------------------

struct RealMap {
  std::string name;
  size_t lanes;  // Vehicle lanelets (plus inverted twins of two-way ones).
};

const std::vector<RealMap>& InteractionMaps() {
  static const auto* maps = new std::vector<RealMap>{
      {"DR_CHN_Merging_ZS", 49},       {"DR_CHN_Roundabout_LN", 94},
      {"DR_USA_Intersection_EP0", 59}, {"DR_USA_Intersection_EP1", 76},
      {"DR_USA_Intersection_GL", 90},  {"DR_USA_Intersection_MA", 66},
      {"DR_USA_Roundabout_EP", 59},    {"DR_USA_Roundabout_FT", 48},
      {"DR_USA_Roundabout_SR", 46}};
  return *maps;
}

void Report(const std::string& name, const LaneGraph& g) {
  std::map<std::string, int> kinds;
  for (const LaneRelation& r : g.relations) {
    kinds[std::string(LaneRelationTypeName(r.type)) + (r.same_direction ? "" : "(opposite)")]++;
  }
  std::string detail;
  for (const auto& [k, v] : kinds) detail += absl::StrFormat(" %s=%d", k, v);
  std::cout << absl::StrFormat("[lanelet2] %s: %d lanes, %d relations:%s, %d warnings\n", name,
                               g.lanes.size(), g.relations.size(), detail, g.warnings.size());
  ::testing::Test::RecordProperty(name + ".lanes", static_cast<int>(g.lanes.size()));
  ::testing::Test::RecordProperty(name + ".relations", static_cast<int>(g.relations.size()));
}

void ExpectPlausible(const std::string& name, const LaneGraph& g) {
  int successors = 0;
  std::vector<int> degree(g.lanes.size(), 0);
  for (const LaneRelation& r : g.relations) {
    if (r.type == LaneRelationType::kSuccessor) {
      ++successors;
      ++degree[r.from];
      ++degree[r.to];
    }
  }
  EXPECT_GE(successors, static_cast<int>(0.8 * g.lanes.size())) << name;
  const auto isolated = std::count(degree.begin(), degree.end(), 0);
  EXPECT_LT(isolated, static_cast<int64_t>(g.lanes.size() / 10)) << name << ": lanes with no successor or predecessor";
  for (const Lane& lane : g.lanes) {
    // INTERACTION has a few lanelets under half a metre long (stitching pieces).
    EXPECT_GT(PolylineLength(lane.centerline), 0.05) << name << " lane " << lane.source_id;
    EXPECT_LT(PolylineLength(lane.centerline), 1000.0) << name << " lane " << lane.source_id;
  }
}

TEST(Lanelet2RealDataTest, InteractionMapsImport) {
  LANERCNN_REQUIRE_DATA("interaction/maps");
  for (const RealMap& map : InteractionMaps()) {
    const auto path = DataDir() / "interaction/maps" / (map.name + ".osm");
    auto bytes = ReadFile(path.string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    auto g = ImportMap(*bytes, path.filename().string(), MapFormat::kUnspecified, {});
    ASSERT_TRUE(g.ok()) << g.status();
    Report(map.name, *g);
    EXPECT_EQ(g->lanes.size(), map.lanes) << map.name;
    EXPECT_EQ(g->frame.utm_zone, 31) << map.name;
    EXPECT_EQ(*g->frame.origin_lat, 0.0) << map.name;
    EXPECT_EQ(*g->frame.origin_lon, 0.0) << map.name;
    EXPECT_TRUE(g->warnings.empty()) << map.name << ": " << g->warnings.front();
    ExpectPlausible(map.name, *g);
    int with_speed = 0;
    for (const Lane& lane : g->lanes) with_speed += lane.attributes.speed_limit_mps.has_value();
    EXPECT_EQ(with_speed, static_cast<int>(g->lanes.size())) << map.name;
  }
}

TEST(Lanelet2RealDataTest, Lanelet2ExampleImports) {
  LANERCNN_REQUIRE_DATA("lanelet2_example/mapping_example.osm");
  const auto path = DataDir() / "lanelet2_example/mapping_example.osm";
  auto bytes = ReadFile(path.string());
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  auto g = ImportMap(*bytes, "mapping_example.osm", MapFormat::kUnspecified, {});
  ASSERT_TRUE(g.ok()) << g.status();
  Report("mapping_example", *g);
  // 359 vehicle lanelets, 91 of them two-way (one_way=no) and so doubled.
  EXPECT_EQ(g->lanes.size(), 450u);
  EXPECT_EQ(g->frame.utm_zone, 32);
  EXPECT_NEAR(*g->frame.origin_lat, 49.006, 0.01);
  EXPECT_NEAR(*g->frame.origin_lon, 8.426, 0.01);
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr(
                               "skipped 12 lanelets that are not for vehicles (crosswalk 8, rail 2, walkway 2)")));
  ExpectPlausible("mapping_example", *g);
  int signals = 0;
  for (const Lane& lane : g->lanes) {
    signals += lane.attributes.traffic_control == TrafficControl::kTrafficLight;
  }
  EXPECT_GT(signals, 0);
}

struct TrackPoint {
  double x, y, vx, vy;
};

// The first `max_rows` rows of an INTERACTION track file.
std::vector<TrackPoint> ReadTrackRows(const std::filesystem::path& path, int max_rows) {
  auto text = ReadFile(path.string());
  EXPECT_TRUE(text.ok()) << text.status();
  std::vector<TrackPoint> out;
  if (!text.ok()) return out;
  std::istringstream in(*text);
  std::string line;
  std::getline(in, line);
  std::map<std::string, int> column;
  {
    std::istringstream header(line);
    std::string name;
    for (int i = 0; std::getline(header, name, ','); ++i) column[name] = i;
  }
  EXPECT_TRUE(column.contains("x") && column.contains("y") && column.contains("vx") &&
              column.contains("vy"))
      << path << ": header " << line;
  while (static_cast<int>(out.size()) < max_rows && std::getline(in, line)) {
    std::vector<std::string> cells;
    std::istringstream row(line);
    std::string cell;
    while (std::getline(row, cell, ',')) cells.push_back(cell);
    if (cells.size() < column.size()) continue;
    auto num = [&](const char* name) { return std::strtod(cells[column[name]].c_str(), nullptr); };
    out.push_back({num("x"), num("y"), num("vx"), num("vy")});
  }
  return out;
}

// Distance from p to the nearest centreline segment of any lane, and that
// segment's direction.
std::pair<double, Point2> NearestCenterline(const LaneGraph& g, const Point2& p) {
  double best = std::numeric_limits<double>::infinity();
  Point2 direction;
  for (const Lane& lane : g.lanes) {
    for (size_t i = 1; i < lane.centerline.size(); ++i) {
      const Point2& a = lane.centerline[i - 1];
      const Point2& b = lane.centerline[i];
      const double dx = b.x - a.x;
      const double dy = b.y - a.y;
      const double len2 = dx * dx + dy * dy;
      const double t =
          len2 > 0 ? std::clamp(((p.x - a.x) * dx + (p.y - a.y) * dy) / len2, 0.0, 1.0) : 0.0;
      const double d = std::hypot(p.x - (a.x + t * dx), p.y - (a.y + t * dy));
      if (d < best) {
        best = d;
        direction = {dx, dy};
      }
    }
  }
  return {best, direction};
}

// SOURCES.md: INTERACTION track x/y are the map's LL2XYProjector(0,0) frame,
// so tracks must lie on the imported lanes; moving cars must also drive along
// the lanes' direction, which checks the bound orientation rules.
TEST(Lanelet2RealDataTest, InteractionTracksLieOnTheLanes) {
  LANERCNN_REQUIRE_DATA("interaction/recorded_trackfiles");
  int maps_checked = 0;
  for (const RealMap& map : InteractionMaps()) {
    const auto dir = DataDir() / "interaction/recorded_trackfiles" / map.name;
    if (!std::filesystem::exists(dir)) continue;
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) files.push_back(entry.path());
    ASSERT_FALSE(files.empty()) << dir;
    std::sort(files.begin(), files.end());
    auto bytes = ReadFile((DataDir() / "interaction/maps" / (map.name + ".osm")).string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    auto g = ImportLanelet2Osm(*bytes, map.name + ".osm", {});
    ASSERT_TRUE(g.ok()) << g.status();

    const std::vector<TrackPoint> points = ReadTrackRows(files.front(), 400);
    ASSERT_GE(points.size(), 100u) << files.front();
    std::vector<double> distances;
    int moving = 0;
    int along = 0;
    for (const TrackPoint& t : points) {
      const auto [d, dir_vec] = NearestCenterline(*g, {t.x, t.y});
      distances.push_back(d);
      if (std::hypot(t.vx, t.vy) > 2.0 && d < 2.0) {
        ++moving;
        along += (t.vx * dir_vec.x + t.vy * dir_vec.y) > 0.0;
      }
    }
    std::nth_element(distances.begin(), distances.begin() + distances.size() / 2, distances.end());
    const double median = distances[distances.size() / 2];
    const double along_fraction = moving > 0 ? static_cast<double>(along) / moving : 0.0;
    std::cout << absl::StrFormat(
        "[lanelet2] %s vs %s: median distance to centreline %.2f m over %d points; %d/%d "
        "moving points drive along the nearest lane\n",
        map.name, files.front().filename().string(), median, points.size(), along, moving);
    ::testing::Test::RecordProperty(map.name + ".track_median_m", absl::StrFormat("%.2f", median));
    EXPECT_LT(median, 3.0) << map.name;
    EXPECT_GT(moving, 50) << map.name;
    EXPECT_GT(along_fraction, 0.9) << map.name;
    ++maps_checked;
  }
  EXPECT_GE(maps_checked, 1);
}

}  // namespace
}  // namespace lanercnn::mapdb
