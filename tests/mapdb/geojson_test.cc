// Tests of the GeoJSON export (mapdb/src/geojson.cc) for the GeographicLib
// frames: a tiny Lanelet2 map whose nodes carry lat/lon is imported with
// MGRS, LocalCartesian and TransverseMercator; its local x, y must equal
// GeographicLib's forward, and the export's lon/lat the nodes' lat/lon.
#include "lanercnn/mapdb/geojson.h"

#include <GeographicLib/LocalCartesian.hpp>
#include <GeographicLib/TransverseMercatorExact.hpp>
#include <GeographicLib/UTMUPS.hpp>

#include <cmath>
#include <limits>
#include <tuple>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"

namespace lanercnn::mapdb {
namespace {

struct Node {
  int id;
  double lat;
  double lon;
};

// Two lanelets in a row near Tokyo (MGRS 54SUE), bounds ways 10/11 and 12/13.
const std::vector<Node> kNodes = {
    {1, 35.6800, 139.7000}, {2, 35.6800, 139.7004}, {3, 35.68003, 139.7000},
    {4, 35.68003, 139.7004}, {5, 35.6800, 139.7008}, {6, 35.68003, 139.7008}};

std::string TinyOsm() {
  std::string xml = "<?xml version='1.0'?>\n<osm version='0.6'>\n";
  for (const Node& n : kNodes) {
    xml += absl::StrFormat("  <node id='%d' lat='%.9f' lon='%.9f' />\n", n.id, n.lat, n.lon);
  }
  auto way = [](int id, int a, int b) {
    return absl::StrFormat("  <way id='%d'><nd ref='%d' /><nd ref='%d' /></way>\n", id, a, b);
  };
  xml += way(10, 3, 4) + way(11, 1, 2) + way(12, 4, 6) + way(13, 2, 5);
  for (const auto& [id, l, r] : {std::tuple{7, 10, 11}, std::tuple{8, 12, 13}}) {
    xml += absl::StrFormat(
        "  <relation id='%d'><member type='way' ref='%d' role='left' />"
        "<member type='way' ref='%d' role='right' /><tag k='type' v='lanelet' />"
        "<tag k='subtype' v='road' /></relation>\n",
        id, l, r);
  }
  return xml + "</osm>\n";
}

// Every boundary point of the graph is the expected x, y of some node.
void ExpectBoundariesAreNodes(const LaneGraph& g, const std::vector<Point2>& expected) {
  for (const Lane& lane : g.lanes) {
    for (const Polyline* line : {&lane.left_boundary, &lane.right_boundary}) {
      ASSERT_GE(line->size(), 2u);
      for (const Point2& p : *line) {
        double best = std::numeric_limits<double>::infinity();
        for (const Point2& e : expected) best = std::min(best, std::hypot(p.x - e.x, p.y - e.y));
        EXPECT_LT(best, 1e-6) << lane.source_id << " (" << p.x << ", " << p.y << ")";
      }
    }
  }
}

// Every boundary coordinate of the export is some node's lon/lat to 1e-7 deg.
void ExpectExportIsOnTheNodes(const LaneGraph& g) {
  MapInfo info;
  info.map_id = "tiny";
  GeoJsonOptions options;
  options.include_boundaries = true;
  auto text = LaneGraphToGeoJson(info, g, options);
  ASSERT_TRUE(text.ok()) << text.status();
  const auto doc = nlohmann::json::parse(*text);
  EXPECT_EQ(doc["lanercnn"]["coordinates"], "WGS84 lon/lat");
  int boundary_points = 0;
  for (const auto& f : doc["features"]) {
    for (const auto& c : f["geometry"]["coordinates"]) {
      const double lon = c[0];
      const double lat = c[1];
      double best = std::numeric_limits<double>::infinity();
      for (const Node& n : kNodes) best = std::min(best, std::max(std::abs(lat - n.lat), std::abs(lon - n.lon)));
      if (f["properties"]["kind"] != "centerline") {
        ++boundary_points;
        EXPECT_LT(best, 1e-7) << lat << ", " << lon;
      } else {
        EXPECT_LT(best, 1e-3);  // Centrelines lie between the bounds.
      }
    }
  }
  EXPECT_EQ(boundary_points, 8);
}

TEST(GeoJsonTest, MgrsMapExportsBackToTheNodesLatLon) {
  ImportOptions o;
  o.projector = Projector::kMgrs;
  o.mgrs_grid = "54SUE";
  auto g = ImportMap(TinyOsm(), "tiny.osm", MapFormat::kLanelet2Osm, o);
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(g->frame.kind, "mgrs");
  EXPECT_EQ(g->frame.mgrs_grid, "54SUE");
  std::vector<Point2> expected;
  for (const Node& n : kNodes) {
    int zone = 0;
    bool north = true;
    double x = 0, y = 0;
    GeographicLib::UTMUPS::Forward(n.lat, n.lon, zone, north, x, y);
    ASSERT_EQ(zone, 54);
    expected.push_back({std::fmod(x, 1e5), std::fmod(y, 1e5)});  // Autoware's MGRS x, y.
  }
  ExpectBoundariesAreNodes(*g, expected);
  ExpectExportIsOnTheNodes(*g);
}

TEST(GeoJsonTest, LocalCartesianMapExportsBackToTheNodesLatLon) {
  ImportOptions o;
  o.projector = Projector::kLocalCartesian;
  o.origin_lat = 35.679;
  o.origin_lon = 139.699;
  o.origin_alt = 30.0;
  auto g = ImportMap(TinyOsm(), "tiny.osm", MapFormat::kLanelet2Osm, o);
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(g->frame.kind, "local_cartesian");
  const GeographicLib::LocalCartesian lc(35.679, 139.699, 30.0);
  std::vector<Point2> expected;
  for (const Node& n : kNodes) {
    double x = 0, y = 0, z = 0;
    lc.Forward(n.lat, n.lon, 30.0, x, y, z);
    expected.push_back({x, y});
  }
  ExpectBoundariesAreNodes(*g, expected);
  ExpectExportIsOnTheNodes(*g);
}

TEST(GeoJsonTest, TransverseMercatorMapExportsBackToTheNodesLatLon) {
  ImportOptions o;
  o.projector = Projector::kTransverseMercator;
  o.origin_lat = 35.679;
  o.origin_lon = 139.699;
  auto g = ImportMap(TinyOsm(), "tiny.osm", MapFormat::kLanelet2Osm, o);
  ASSERT_TRUE(g.ok()) << g.status();
  const auto& tm = GeographicLib::TransverseMercatorExact::UTM();
  double ox = 0, oy = 0;
  tm.Forward(139.699, 35.679, 139.699, ox, oy);
  std::vector<Point2> expected;
  for (const Node& n : kNodes) {
    double x = 0, y = 0;
    tm.Forward(139.699, n.lat, n.lon, x, y);
    expected.push_back({x - ox, y - oy});
  }
  ExpectBoundariesAreNodes(*g, expected);
  ExpectExportIsOnTheNodes(*g);
}

TEST(GeoJsonTest, ProjectorErrorsNameTheFileAndField) {
  ImportOptions mgrs;
  mgrs.projector = Projector::kMgrs;
  mgrs.mgrs_grid = "54SUE99";
  auto g = ImportMap(TinyOsm(), "tiny.osm", MapFormat::kLanelet2Osm, mgrs);
  ASSERT_FALSE(g.ok());
  EXPECT_THAT(g.status().message(), ::testing::HasSubstr("tiny.osm: mgrs_grid: '54SUE99'"));
  ImportOptions lc;
  lc.projector = Projector::kLocalCartesian;
  g = ImportMap(TinyOsm(), "tiny.osm", MapFormat::kLanelet2Osm, lc);
  ASSERT_FALSE(g.ok());
  EXPECT_THAT(g.status().message(), ::testing::HasSubstr("tiny.osm: origin: projector local_cartesian"));
  // MGRS without a grid takes the square of the nodes.
  ImportOptions derived;
  derived.projector = Projector::kMgrs;
  g = ImportMap(TinyOsm(), "tiny.osm", MapFormat::kLanelet2Osm, derived);
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(g->frame.mgrs_grid, "54SUE");
}

}  // namespace
}  // namespace lanercnn::mapdb
