// Tests of the OpenDRIVE importer: hand-written fixtures (tests/fixtures/opendrive)
// for geometry with closed forms, lane sections, offsets, directions and
// junctions; bad files; format registration; and every real .xodr file in the
// shared data (when present): ingest, store validation, junction connections
// and successor gaps.
#include <pugixml.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/mapdb/map_store.h"
#include "test_support.h"

namespace lanercnn::mapdb {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = std::numbers::pi;
// The importer's sampling contract (docs/importers.md, "OpenDRIVE").
constexpr double kMaxStepM = 1.0;
constexpr double kMaxChordM = 0.01;

// absl::string_view is not std::string_view in Debian's abseil; matchers want std::string.
std::string Msg(const absl::Status& s) { return std::string(s.message()); }

absl::StatusOr<LaneGraph> ImportFixture(const std::string& name) {
  auto bytes = ReadFile(lanercnn::testing::FixturePath("opendrive/" + name).string());
  if (!bytes.ok()) return bytes.status();
  return ImportMap(*bytes, name, MapFormat::kUnspecified, {});
}

absl::StatusOr<LaneGraph> ImportText(const std::string& xml, const std::string& name = "x.xodr") {
  return ImportMap(xml, name, MapFormat::kOpenDrive, {});
}

std::optional<int32_t> FindLane(const LaneGraph& g, const std::string& source_id) {
  for (size_t i = 0; i < g.lanes.size(); ++i) {
    if (g.lanes[i].source_id == source_id) return static_cast<int32_t>(i);
  }
  return std::nullopt;
}

const Lane& LaneById(const LaneGraph& g, const std::string& source_id) {
  const auto i = FindLane(g, source_id);
  if (!i) {
    ADD_FAILURE() << "no lane " << source_id;
    return g.lanes.front();
  }
  return g.lanes[static_cast<size_t>(*i)];
}

bool HasRelation(const LaneGraph& g, const std::string& from, const std::string& to,
                 LaneRelationType type, std::optional<bool> same_direction = std::nullopt) {
  const auto f = FindLane(g, from), t = FindLane(g, to);
  if (!f || !t) return false;
  return std::any_of(g.relations.begin(), g.relations.end(), [&](const LaneRelation& r) {
    return r.from == *f && r.to == *t && r.type == type &&
           (!same_direction || r.same_direction == *same_direction);
  });
}

std::set<std::pair<std::string, std::string>> Successors(const LaneGraph& g) {
  std::set<std::pair<std::string, std::string>> out;
  for (const LaneRelation& r : g.relations) {
    if (r.type == LaneRelationType::kSuccessor) {
      out.emplace(g.lanes[r.from].source_id, g.lanes[r.to].source_id);
    }
  }
  return out;
}

double Distance(Point2 a, Point2 b) { return std::hypot(a.x - b.x, a.y - b.y); }

double MaxStep(const Polyline& line) {
  double m = 0.0;
  for (size_t i = 1; i < line.size(); ++i) m = std::max(m, Distance(line[i - 1], line[i]));
  return m;
}

// Heading of a polyline's first / last segment.
double StartHeading(const Polyline& l) { return std::atan2(l[1].y - l[0].y, l[1].x - l[0].x); }
double EndHeading(const Polyline& l) {
  const size_t n = l.size();
  return std::atan2(l[n - 1].y - l[n - 2].y, l[n - 1].x - l[n - 2].x);
}
double AngleBetween(double a, double b) {
  double d = std::fmod(std::abs(a - b), 2 * kPi);
  return d > kPi ? 2 * kPi - d : d;
}

// Twice the signed area of a closed polyline (anticlockwise positive).
double SignedArea(const Polyline& l) {
  double a = 0.0;
  for (size_t i = 0; i < l.size(); ++i) {
    const Point2& p = l[i];
    const Point2& q = l[(i + 1) % l.size()];
    a += p.x * q.y - q.x * p.y;
  }
  return a;
}

// The largest distance between a successor's first point and its
// predecessor's last point.
double MaxSuccessorGap(const LaneGraph& g) {
  double gap = 0.0;
  for (const LaneRelation& r : g.relations) {
    if (r.type != LaneRelationType::kSuccessor) continue;
    gap = std::max(gap, Distance(g.lanes[r.from].centerline.back(), g.lanes[r.to].centerline.front()));
  }
  return gap;
}

// ---- Fixtures ----------------------------------------------------------------

TEST(OpenDriveImporterTest, StraightRoadWithSectionsOffsetAndSkippedLanes) {
  auto g = ImportFixture("straight_sections_offset.xodr");
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 4u);
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr(
                               "skipped 2 lanes that are not for vehicles (shoulder 1, sidewalk 1)")));
  EXPECT_EQ(g->frame.kind, "local");
  EXPECT_THAT(g->frame.description, HasSubstr("OpenDRIVE 1.6 'straight_sections_offset'"));
  EXPECT_TRUE(g->frame.proj_definition.empty());

  // Lane -1 follows the reference line (RHT); offset 0.5 m, width 3.0 + 0.01 s.
  const Lane& r0 = LaneById(*g, "7:0:-1");
  EXPECT_NEAR(r0.centerline.front().x, 0, 1e-12);
  EXPECT_NEAR(r0.centerline.back().x, 60, 1e-12);
  for (const Point2& p : r0.centerline) EXPECT_NEAR(p.y, 0.5 - (3.0 + 0.01 * p.x) / 2, 1e-12);
  EXPECT_NEAR(r0.left_boundary.front().y, 0.5, 1e-12);
  // Widths at the section boundary: 3.6 m at the end of section 0 (3.0 +
  // 0.01 * 60) and at the start of section 1, so the boundaries meet.
  const Lane& r1 = LaneById(*g, "7:1:-1");
  EXPECT_NEAR(r0.left_boundary.back().y - r0.right_boundary.back().y, 3.6, 1e-12);
  EXPECT_NEAR(r1.left_boundary.front().y - r1.right_boundary.front().y, 3.6, 1e-12);
  EXPECT_NEAR(Distance(r0.right_boundary.back(), r1.right_boundary.front()), 0.0, 1e-12);
  EXPECT_NEAR(Distance(r0.centerline.back(), r1.centerline.front()), 0.0, 1e-12);
  EXPECT_LE(MaxStep(r0.centerline), kMaxStepM + 1e-9);

  // Lane 1 runs against the reference line: reversed, its left bound is the centre side.
  const Lane& l0 = LaneById(*g, "7:0:1");
  EXPECT_NEAR(l0.centerline.front().x, 60, 1e-12);
  EXPECT_NEAR(l0.centerline.back().x, 0, 1e-12);
  EXPECT_NEAR(l0.centerline.front().y, 0.5 + 3.25 / 2, 1e-12);
  EXPECT_NEAR(l0.left_boundary.front().y, 0.5, 1e-12);
  EXPECT_NEAR(l0.right_boundary.front().y, 0.5 + 3.25, 1e-12);

  EXPECT_EQ(Successors(*g), (std::set<std::pair<std::string, std::string>>{
                                {"7:0:-1", "7:1:-1"}, {"7:1:1", "7:0:1"}}));
  // Across the centre lane each is the other's left neighbour, driving the other way.
  EXPECT_TRUE(HasRelation(*g, "7:0:-1", "7:0:1", LaneRelationType::kLeft, false));
  EXPECT_TRUE(HasRelation(*g, "7:0:1", "7:0:-1", LaneRelationType::kLeft, false));
  EXPECT_FALSE(HasRelation(*g, "7:0:-1", "7:0:1", LaneRelationType::kRight));

  ASSERT_TRUE(r0.attributes.speed_limit_mps.has_value());
  EXPECT_NEAR(*r0.attributes.speed_limit_mps, 50 / 3.6, 1e-12);  // The road type's.
  EXPECT_NEAR(*r1.attributes.speed_limit_mps, 30 / 3.6, 1e-12);  // The lane's own.
  EXPECT_EQ(r0.attributes.lane_type, LaneType::kVehicle);
  EXPECT_FALSE(r0.attributes.is_intersection);
  EXPECT_EQ(r0.attributes.turn, TurnDirection::kStraight);
}

TEST(OpenDriveImporterTest, CircleRoadCentrelinesLieAtRadiusPlusOrMinusTheirOffsets) {
  auto g = ImportFixture("circle.xodr");
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 2u);
  const Point2 centre{0, 50};
  struct Expect {
    const char* id;
    double centre_r, left_r, right_r;
    bool anticlockwise;
  } expects[] = {
      // Lane -1 (t from 0.25 to -2.75) drives anticlockwise, outside the reference circle.
      {"1:0:-1", 50 + 1.25, 50 - 0.25, 50 + 2.75, true},
      // Lane 1 (t from 0.25 to 3.25) drives clockwise; its left is the outside.
      {"1:0:1", 50 - 1.75, 50 - 0.25, 50 - 3.25, false},
  };
  for (const Expect& e : expects) {
    const Lane& lane = LaneById(*g, e.id);
    for (const Point2& p : lane.centerline) EXPECT_NEAR(Distance(p, centre), e.centre_r, 1e-9) << e.id;
    for (const Point2& p : lane.left_boundary) EXPECT_NEAR(Distance(p, centre), e.left_r, 1e-9) << e.id;
    for (const Point2& p : lane.right_boundary) EXPECT_NEAR(Distance(p, centre), e.right_r, 1e-9) << e.id;
    EXPECT_EQ(SignedArea(lane.centerline) > 0, e.anticlockwise) << e.id;
    // Chords stay within the stated error of the circle and within 1 m.
    double worst = 0.0;
    for (size_t i = 1; i < lane.centerline.size(); ++i) {
      const Point2 a = lane.centerline[i - 1], b = lane.centerline[i];
      const Point2 mid{(a.x + b.x) / 2, (a.y + b.y) / 2};
      worst = std::max(worst, e.centre_r - Distance(mid, centre));
    }
    EXPECT_LE(worst, kMaxChordM) << e.id;
    std::printf("%s: %zu points, largest chord sag %.4f m\n", e.id, lane.centerline.size(), worst);
    EXPECT_GT(worst, 0.0) << e.id;
    EXPECT_LE(MaxStep(lane.centerline), kMaxStepM + 1e-9) << e.id;
    EXPECT_NEAR(PolylineLength(lane.centerline), 2 * kPi * e.centre_r, 2 * kPi * e.centre_r * 1e-4);
  }
  EXPECT_TRUE(HasRelation(*g, "1:0:-1", "1:0:1", LaneRelationType::kLeft, false));
  // The road links to itself: no lane is stored as its own successor.
  EXPECT_TRUE(Successors(*g).empty());
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("2 lane(s) link to themselves")));
}

TEST(OpenDriveImporterTest, SpiralArcLineRoadIsContinuousAndEndsWhereTheLineEnds) {
  auto g = ImportFixture("spiral_arc_line.xodr");
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 1u);
  const Lane& lane = g->lanes[0];
  EXPECT_EQ(lane.source_id, "3:0:-1");
  // The lane is given by <border> -3.5 only: centre 1.75 m right of the line.
  const double h = 2.2;
  const Point2 line_end{44.40184737030594 + 20 * std::cos(h), 43.7335006642562 + 20 * std::sin(h)};
  const Point2 want{line_end.x + 1.75 * std::sin(h), line_end.y - 1.75 * std::cos(h)};
  EXPECT_NEAR(lane.centerline.back().x, want.x, 1e-6);
  EXPECT_NEAR(lane.centerline.back().y, want.y, 1e-6);
  EXPECT_NEAR(lane.centerline.front().y, -1.75, 1e-12);
  EXPECT_NEAR(Distance(lane.left_boundary.back(), line_end), 0.0, 1e-6);
  EXPECT_NEAR(Distance(lane.right_boundary.back(), lane.left_boundary.back()), 3.5, 1e-6);
  // No jump where the records meet: every step is at most 1 m and the
  // arc part (curvature 0.04 at t = -1.75: r = 26.75 m) is sampled finer.
  EXPECT_LE(MaxStep(lane.centerline), kMaxStepM + 1e-9);
  EXPECT_GT(lane.centerline.size(), 100u);
  EXPECT_NEAR(EndHeading(lane.centerline), h, 1e-6);
}

TEST(OpenDriveImporterTest, ParamPoly3RoadEndsAtTheCubicsEnd) {
  auto g = ImportFixture("parampoly3.xodr");
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 2u);
  EXPECT_THAT(g->warnings, ::testing::Not(::testing::Contains(HasSubstr("paramPoly3"))));
  // Second record: u = p, v = -0.001 p^2 for p up to its length, from its start pose.
  const double x0 = 42.7061747825939, y0 = 43.56493435361998, h0 = 0.6243549945467614;
  const double p = 30.01799029247515, u = p, v = -0.001 * p * p;
  const Point2 end{x0 + u * std::cos(h0) - v * std::sin(h0), y0 + u * std::sin(h0) + v * std::cos(h0)};
  const double end_h = h0 + std::atan(-0.002 * p);
  const Lane& right = LaneById(*g, "5:0:-1");
  EXPECT_NEAR(Distance(right.left_boundary.back(), end), 0.0, 1e-8);
  EXPECT_NEAR(right.centerline.back().x, end.x + 1.5 * std::sin(end_h), 1e-8);
  EXPECT_NEAR(right.centerline.back().y, end.y - 1.5 * std::cos(end_h), 1e-8);
  // Lane 1 is reversed: it starts at the road's end, 1.5 m left of it.
  const Lane& left = LaneById(*g, "5:0:1");
  EXPECT_NEAR(left.centerline.front().x, end.x - 1.5 * std::sin(end_h), 1e-8);
  EXPECT_NEAR(left.centerline.front().y, end.y + 1.5 * std::cos(end_h), 1e-8);
  EXPECT_NEAR(Distance(left.centerline.back(), {10 - 1.5 * std::sin(0.5), 20 + 1.5 * std::cos(0.5)}),
              0.0, 1e-9);
  EXPECT_LE(MaxStep(right.centerline), kMaxStepM + 1e-9);
}

TEST(OpenDriveImporterTest, JunctionConnectionsBecomeSuccessorsInTheDrivingDirection) {
  auto g = ImportFixture("t_junction.xodr");
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(g->lanes.size(), 10u);  // 2 per road 1-3 and 10, 1 for 11 and 12.
  const std::set<std::pair<std::string, std::string>> want = {
      {"1:0:-1", "10:0:-1"}, {"10:0:-1", "2:0:-1"},  // East, straight on.
      {"2:0:1", "10:0:1"},   {"10:0:1", "1:0:1"},    // West, straight on.
      {"1:0:-1", "11:0:-1"}, {"11:0:-1", "3:0:-1"},  // East, turning right to the south.
      {"3:0:1", "12:0:-1"},  {"12:0:-1", "1:0:1"},   // North, turning left to the west.
  };
  EXPECT_EQ(Successors(*g), want);
  EXPECT_LE(MaxSuccessorGap(*g), 1e-9);
  for (const auto& [from, to] : want) {
    EXPECT_LT(AngleBetween(EndHeading(LaneById(*g, from).centerline),
                           StartHeading(LaneById(*g, to).centerline)),
              0.05)
        << from << " -> " << to;
  }
  // The right turn's lane centre runs on a circle of radius 10 - 1.5 about (0, -10).
  const Polyline& turn = LaneById(*g, "11:0:-1").centerline;
  double sag = 0.0;
  for (size_t i = 0; i < turn.size(); ++i) {
    EXPECT_NEAR(Distance(turn[i], {0, -10}), 8.5, 1e-9);
    if (i > 0) {
      sag = std::max(sag, 8.5 - Distance({(turn[i - 1].x + turn[i].x) / 2,
                                          (turn[i - 1].y + turn[i].y) / 2}, {0, -10}));
    }
  }
  EXPECT_LE(sag, kMaxChordM);
  EXPECT_LE(MaxStep(turn), kMaxStepM);
  std::printf("11:0:-1 (radius 8.5 m): %zu points, largest chord sag %.4f m\n", turn.size(), sag);
  EXPECT_EQ(LaneById(*g, "11:0:-1").attributes.turn, TurnDirection::kRight);
  EXPECT_EQ(LaneById(*g, "12:0:-1").attributes.turn, TurnDirection::kLeft);
  EXPECT_EQ(LaneById(*g, "10:0:-1").attributes.turn, TurnDirection::kStraight);
  EXPECT_TRUE(LaneById(*g, "10:0:1").attributes.is_intersection);
  EXPECT_FALSE(LaneById(*g, "1:0:1").attributes.is_intersection);
  // The sidewalk of road 1 is skipped.
  EXPECT_FALSE(FindLane(*g, "1:0:-2").has_value());
  // The geoReference is the frame's PROJ string.
  EXPECT_EQ(g->frame.proj_definition,
            "+proj=tmerc +lat_0=57.7 +lon_0=11.97 +k=1 +x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs");
  EXPECT_THAT(g->frame.description, HasSubstr("geoReference +proj=tmerc"));
  EXPECT_THAT(g->warnings, ::testing::Not(::testing::Contains(HasSubstr("PROJ"))));
}

TEST(OpenDriveImporterTest, LeftHandTrafficLanesAndTheHeaderOffset) {
  auto g = ImportFixture("left_hand_traffic.xodr");
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 6u);
  // Rotated by the header's hdg 0.1; the translation is the frame's origin.
  const double c = std::cos(0.1), s = std::sin(0.1);
  auto rotate = [&](double x, double y) { return Point2{c * x - s * y, s * x + c * y}; };
  EXPECT_EQ(g->frame.origin_x, 1000);
  EXPECT_EQ(g->frame.origin_y, 2000);
  EXPECT_THAT(g->frame.description, HasSubstr("header offset hdg 0.1"));
  // The reference line runs along +y; lane 1 is 1.5 m to its left (-x) and drives with s.
  const Lane& l1 = LaneById(*g, "20:0:1");
  EXPECT_NEAR(Distance(l1.centerline.front(), rotate(-1.5, 0)), 0.0, 1e-12);
  EXPECT_NEAR(Distance(l1.centerline.back(), rotate(-1.5, 25)), 0.0, 1e-12);
  const Lane& r1 = LaneById(*g, "20:0:-1");
  EXPECT_NEAR(Distance(r1.centerline.front(), rotate(1.5, 25)), 0.0, 1e-12);
  EXPECT_EQ(LaneById(*g, "20:0:2").attributes.lane_type, LaneType::kBus);

  EXPECT_EQ(Successors(*g), (std::set<std::pair<std::string, std::string>>{
                                {"20:0:1", "20:1:1"}, {"20:0:2", "20:1:2"}, {"20:1:-1", "20:0:-1"}}));
  // Driving with s, lane 2 (larger t) is on lane 1's left; lane -1 on its right, oncoming.
  EXPECT_TRUE(HasRelation(*g, "20:0:1", "20:0:2", LaneRelationType::kLeft, true));
  EXPECT_TRUE(HasRelation(*g, "20:0:2", "20:0:1", LaneRelationType::kRight, true));
  EXPECT_TRUE(HasRelation(*g, "20:0:1", "20:0:-1", LaneRelationType::kRight, false));
  EXPECT_TRUE(HasRelation(*g, "20:0:-1", "20:0:1", LaneRelationType::kRight, false));
  // The left bound of a lane is on the driver's left: for lane 1 heading +y, at smaller x.
  EXPECT_LT(l1.left_boundary.front().x, l1.right_boundary.front().x);
}

// ---- Registration -------------------------------------------------------------

TEST(OpenDriveImporterTest, FormatIsKnownByNameByExtensionAndByContent) {
  EXPECT_EQ(MapFormatName(MapFormat::kOpenDrive), "opendrive");
  auto parsed = ParseMapFormat("opendrive");
  ASSERT_TRUE(parsed.ok());
  EXPECT_EQ(*parsed, MapFormat::kOpenDrive);
  EXPECT_THAT(Msg(ParseMapFormat("xodr").status()), HasSubstr("opendrive"));
  const std::string xml = "<?xml version=\"1.0\"?>\n<!-- c -->\n<OpenDRIVE>\n</OpenDRIVE>\n";
  EXPECT_EQ(*DetectMapFormat("a.xodr", xml), MapFormat::kOpenDrive);
  EXPECT_EQ(*DetectMapFormat("dir/a.xodr.gz", xml), MapFormat::kOpenDrive);
  EXPECT_EQ(*DetectMapFormat("a.xml", xml), MapFormat::kOpenDrive);
  EXPECT_EQ(*DetectMapFormat("a.xodr", "<osm/>"), MapFormat::kOpenDrive);  // The name decides.
  EXPECT_FALSE(DetectMapFormat("a.xodr", "").ok());
}

TEST(OpenDriveImporterTest, GzippedFixtureIsReadLikeThePlainOne) {
  // ReadFile inflates; the name's .gz must not stop detection.
  auto bytes = ReadFile(lanercnn::testing::FixturePath("opendrive/t_junction.xodr").string());
  ASSERT_TRUE(bytes.ok());
  auto g = ImportMap(*bytes, "t_junction.xodr.gz", MapFormat::kUnspecified, {});
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(g->lanes.size(), 10u);
}

// ---- Errors and warnings --------------------------------------------------------

std::string Road(const std::string& geometry, const std::string& lanes = "") {
  const std::string default_lanes =
      R"(<laneSection s="0"><center><lane id="0" type="none"/></center><right>
<lane id="-1" type="driving"><width sOffset="0" a="3" b="0" c="0" d="0"/></lane></right></laneSection>)";
  return "<OpenDRIVE>\n<header revMajor=\"1\" revMinor=\"6\"/>\n<road id=\"1\" length=\"10\" "
         "junction=\"-1\">\n<planView>\n" +
         geometry + "\n</planView>\n<lanes>\n" + (lanes.empty() ? default_lanes : lanes) +
         "\n</lanes>\n</road>\n</OpenDRIVE>\n";
}

TEST(OpenDriveImporterTest, MalformedFilesNameTheFileLineAndElement) {
  const std::string line = R"(<geometry s="0" x="0" y="0" hdg="0" length="10"><line/></geometry>)";
  ASSERT_TRUE(ImportText(Road(line)).ok()) << ImportText(Road(line)).status();
  struct Case {
    std::string xml, want;
  } cases[] = {
      {"", "x.xodr: the file is empty"},
      {"<OpenDRIVE>\n<road", "x.xodr:2: XML parse error"},
      {"<osm/>", "root element is <osm>, expected <OpenDRIVE>"},
      {"<OpenDRIVE><header/></OpenDRIVE>", "x.xodr: no <road>"},
      {Road(R"(<geometry s="0" x="0" y="0" hdg="nan" length="10"><line/></geometry>)"),
       "x.xodr:5: road 1: planView: <geometry> hdg 'nan' is not a finite number"},
      {Road(R"(<geometry s="0" x="0" y="0" hdg="0" length="10"><clothoid/></geometry>)"),
       "x.xodr:5: road 1: planView: unknown geometry <clothoid>"},
      {Road(R"(<geometry s="0" x="0" y="0" hdg="0" length="10"><arc/></geometry>)"),
       "<arc> has no curvature attribute"},
      {Road(R"(<geometry s="0" x="0" y="0" hdg="0" length="1e9"><line/></geometry>)"),
       "geometry length 1e+09 is outside"},
      {Road(R"(<geometry s="0" x="0" y="0" hdg="0" length="10"><paramPoly3 aU="0" bU="1" cU="0" dU="0" aV="0" bV="0" cV="0" dV="0" pRange="percent"/></geometry>)"),
       "pRange 'percent' is neither arcLength nor normalized"},
      {Road(line, R"(<laneSection s="0"><right><lane id="-1" type="driving"><width sOffset="0" a="x" b="0" c="0" d="0"/></lane></right></laneSection>)"),
       "road 1: laneSection 0: lane -1: <width> a 'x' is not a finite number"},
      {Road(line, R"(<laneSection s="0"><left><lane id="-1" type="driving"/></left></laneSection>)"),
       "road 1: laneSection 0: lane -1 is under <left>"},
      {Road(line, R"(<laneSection s="0"><right><lane id="-1" type="sidewalk"><width sOffset="0" a="3" b="0" c="0" d="0"/></lane></right></laneSection>)"),
       "the map has no vehicle lanes (1 lanes skipped)"},
      {"<OpenDRIVE><road id=\"1\" length=\"5\"><lanes/></road></OpenDRIVE>", "road 1: no <planView>"},
  };
  for (const Case& c : cases) {
    auto g = ImportText(c.xml);
    ASSERT_FALSE(g.ok()) << c.want;
    EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument) << c.want;
    EXPECT_THAT(Msg(g.status()), HasSubstr(c.want));
  }
}

TEST(OpenDriveImporterTest, DanglingAndWrongWayLinksWarnAndAreDropped) {
  const std::string xml = R"(<OpenDRIVE>
<road id="1" length="10" junction="-1">
<link><successor elementType="road" elementId="2" contactPoint="start"/></link>
<planView><geometry s="0" x="0" y="0" hdg="0" length="10"><line/></geometry></planView>
<lanes><laneSection s="0"><right>
<lane id="-1" type="driving"><link><successor id="1"/></link><width sOffset="0" a="3" b="0" c="0" d="0"/></lane>
<lane id="-2" type="driving"><link><successor id="-5"/></link><width sOffset="0" a="3" b="0" c="0" d="0"/></lane>
</right></laneSection></lanes></road>
<road id="2" length="10" junction="-1">
<planView><geometry s="0" x="10" y="0" hdg="0" length="10"><line/></geometry></planView>
<lanes><laneSection s="0"><left>
<lane id="1" type="driving"><width sOffset="0" a="3" b="0" c="0" d="0"/></lane>
</left></laneSection></lanes></road>
</OpenDRIVE>)";
  auto g = ImportText(xml);
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_TRUE(Successors(*g).empty());
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr(
                               "x.xodr:6: link joins lane 1:0:-1 and lane 2:0:1 head to head")));
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr(
                               "x.xodr:7: link to lane -5 of road 2 section 0, which does not exist")));
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("1 dangling and 1 wrong-way link(s) ignored")));
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("header")));  // No <header>.
}

TEST(OpenDriveImporterTest, LaneDirectionRoadTypeAndHeaderBoxAreHonoured) {
  const std::string xml = R"(<OpenDRIVE>
<header revMajor="1" revMinor="7" north="5" south="-5" east="5" west="-5"/>
<road id="9" length="20" junction="-1" rule="sideways">
<type s="0" type="motorway"><speed max="100" unit="km/h"/></type>
<planView><geometry s="0" x="0" y="0" hdg="0" length="20"><line/></geometry></planView>
<lanes><laneSection s="0"><right>
<lane id="-1" type="driving"><width sOffset="0" a="3" b="0" c="0" d="0"/></lane>
<lane id="-2" type="onRamp" direction="reversed"><width sOffset="0" a="3" b="0" c="0" d="0"/></lane>
<lane id="-3" type="biking"><width sOffset="0" a="2" b="0" c="0" d="0"/></lane>
<lane id="-4" type="parking"><width sOffset="0" a="2" b="0" c="0" d="0"/></lane>
</right></laneSection></lanes></road>
</OpenDRIVE>)";
  auto g = ImportText(xml);
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->lanes.size(), 3u);
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("rule 'sideways' is neither RHT nor LHT")));
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("skipped 1 lanes that are not for vehicles (parking 1)")));
  // Most reference-line samples lie beyond x = 5 m (+ 1 m of slack).
  EXPECT_THAT(g->warnings, ::testing::Contains(HasSubstr("outside the header's north/south/east/west box")));
  const Lane& driving = LaneById(*g, "9:0:-1");
  EXPECT_EQ(driving.attributes.lane_type, LaneType::kHighway);  // A motorway's driving lane.
  EXPECT_NEAR(*driving.attributes.speed_limit_mps, 100 / 3.6, 1e-12);
  // direction="reversed" (1.7) runs the ramp against the reference line.
  const Lane& ramp = LaneById(*g, "9:0:-2");
  EXPECT_GT(ramp.centerline.front().x, ramp.centerline.back().x);
  EXPECT_EQ(ramp.attributes.lane_type, LaneType::kHighway);
  EXPECT_TRUE(HasRelation(*g, "9:0:-1", "9:0:-2", LaneRelationType::kRight, false));
  EXPECT_EQ(LaneById(*g, "9:0:-3").attributes.lane_type, LaneType::kBike);
}

// ---- The shared OpenDRIVE files -------------------------------------------------

std::vector<std::filesystem::path> SharedXodrFiles() {
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(lanercnn::testing::DataDir() / "opendrive")) {
    if (e.path().extension() == ".xodr") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(OpenDriveSharedMapsTest, EveryFileIngestsValidatesAndHasNoSuccessorGapOver10cm) {
  LANERCNN_REQUIRE_DATA("opendrive");
  const auto files = SharedXodrFiles();
  EXPECT_EQ(files.size(), 17u);
  const auto dir = lanercnn::testing::MakeTempDir("opendrive_shared");
  auto store = MapStore::Open((dir / "odr.db").string());
  ASSERT_TRUE(store.ok()) << store.status();
  std::printf("| file | lanes | segments | successors | max successor gap (m) | import (s) |\n");
  for (const auto& path : files) {
    auto bytes = ReadFile(path.string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    EXPECT_EQ(*DetectMapFormat(path.string(), *bytes), MapFormat::kOpenDrive);
    const auto start = std::chrono::steady_clock::now();
    auto graph = ImportMap(*bytes, path.string(), MapFormat::kUnspecified, {});
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(graph.ok()) << graph.status();
    const double gap = MaxSuccessorGap(*graph);
    EXPECT_LE(gap, 0.1) << path;
    for (const Lane& lane : graph->lanes) {
      EXPECT_LE(MaxStep(lane.centerline), kMaxStepM + 1e-6) << path << " " << lane.source_id;
    }
    IngestRequest request;
    request.map_id = FileStem(path.string());
    request.format = MapFormat::kOpenDrive;
    request.source_name = path.filename().string();
    request.source_sha256 = Sha256Hex(*bytes);
    auto info = (*store)->Ingest(request, *graph);
    ASSERT_TRUE(info.ok()) << info.status();
    // What `lanercnn-map validate` checks per map.
    auto report = (*store)->ValidateMap(request.map_id);
    ASSERT_TRUE(report.ok()) << report.status();
    EXPECT_THAT(report->errors, ::testing::IsEmpty()) << path;
    const auto successors = Successors(*graph).size();
    std::printf("| %s | %lld | %lld | %zu | %.2e | %.3f |\n", path.filename().c_str(),
                static_cast<long long>(info->lane_count), static_cast<long long>(info->segment_count),
                successors, gap, seconds);
    for (const std::string& w : graph->warnings) std::printf("    warning: %s\n", w.c_str());
  }
  auto integrity = (*store)->CheckIntegrity();
  ASSERT_TRUE(integrity.ok());
  EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
}

TEST(OpenDriveSharedMapsTest, EveryJunctionLaneLinkIsASuccessorEdgeInTheDrivingDirection) {
  LANERCNN_REQUIRE_DATA("opendrive");
  int checked = 0, skipped = 0;
  for (const auto& path : SharedXodrFiles()) {
    auto bytes = ReadFile(path.string());
    ASSERT_TRUE(bytes.ok());
    auto graph = ImportMap(*bytes, path.string(), MapFormat::kOpenDrive, {});
    ASSERT_TRUE(graph.ok()) << graph.status();
    // Lanes of a road at its ends, by "road:lane": the first and last section.
    std::map<std::string, std::vector<int32_t>> ends;
    std::map<std::string, int> last_section;
    for (const Lane& lane : graph->lanes) {
      const std::string road = lane.source_id.substr(0, lane.source_id.find(':'));
      const int section = std::stoi(lane.source_id.substr(road.size() + 1));
      last_section[road] = std::max(last_section[road], section);
    }
    for (size_t i = 0; i < graph->lanes.size(); ++i) {
      const std::string& id = graph->lanes[i].source_id;
      const std::string road = id.substr(0, id.find(':'));
      const size_t second = id.find(':', road.size() + 1);
      const int section = std::stoi(id.substr(road.size() + 1, second - road.size() - 1));
      if (section == 0 || section == last_section[road]) {
        ends[road + ":" + id.substr(second + 1)].push_back(static_cast<int32_t>(i));
      }
    }
    pugi::xml_document doc;
    ASSERT_TRUE(doc.load_buffer(bytes->data(), bytes->size()));
    for (pugi::xml_node j : doc.child("OpenDRIVE").children("junction")) {
      for (pugi::xml_node c : j.children("connection")) {
        std::string via = c.attribute("connectingRoad").value();
        if (via.empty()) via = c.attribute("linkedRoad").value();
        const std::string in = c.attribute("incomingRoad").value();
        for (pugi::xml_node ll : c.children("laneLink")) {
          const auto a = ends.find(in + ":" + ll.attribute("from").value());
          const auto b = ends.find(via + ":" + ll.attribute("to").value());
          if (a == ends.end() || b == ends.end()) {
            ++skipped;  // A skipped lane type, or a lane the file does not have.
            continue;
          }
          bool found = false;
          for (const LaneRelation& r : graph->relations) {
            if (r.type != LaneRelationType::kSuccessor) continue;
            const bool ab = std::count(a->second.begin(), a->second.end(), r.from) &&
                            std::count(b->second.begin(), b->second.end(), r.to);
            const bool ba = std::count(b->second.begin(), b->second.end(), r.from) &&
                            std::count(a->second.begin(), a->second.end(), r.to);
            if (!ab && !ba) continue;
            found = true;
            // In the driving direction: the successor starts where its
            // predecessor ends, heading the same way.
            const Polyline& from = graph->lanes[r.from].centerline;
            const Polyline& to = graph->lanes[r.to].centerline;
            EXPECT_LE(Distance(from.back(), to.front()), 0.1) << path << " " << in << " -> " << via;
            EXPECT_LT(AngleBetween(EndHeading(from), StartHeading(to)), 0.35)
                << path << " " << graph->lanes[r.from].source_id << " -> "
                << graph->lanes[r.to].source_id;
          }
          EXPECT_TRUE(found) << path << ": junction " << j.attribute("id").value()
                             << " laneLink " << in << ":" << ll.attribute("from").value() << " -> "
                             << via << ":" << ll.attribute("to").value() << " has no successor edge";
          ++checked;
        }
      }
    }
  }
  std::printf("checked %d junction laneLinks, %d to skipped or missing lanes\n", checked, skipped);
  EXPECT_GT(checked, 100);
}

TEST(OpenDriveSharedMapsTest, MultiIntersectionsImportTime) {
  LANERCNN_REQUIRE_DATA("opendrive/multi_intersections.xodr");
  auto bytes = ReadFile((lanercnn::testing::DataDir() / "opendrive/multi_intersections.xodr").string());
  ASSERT_TRUE(bytes.ok());
  // Measured and printed only (docs/importers.md reports it); no bound here.
  double best = 1e9;
  for (int i = 0; i < 3; ++i) {
    const auto start = std::chrono::steady_clock::now();
    auto graph = ImportMap(*bytes, "multi_intersections.xodr", MapFormat::kUnspecified, {});
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    ASSERT_TRUE(graph.ok()) << graph.status();
  }
  std::printf("multi_intersections.xodr: import + validation best of 3: %.3f s\n", best);
}

}  // namespace
}  // namespace lanercnn::mapdb
