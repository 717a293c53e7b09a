// Tests of the GeographicLib projectors (mapdb/src/geo_projector.h): each
// frame's forward equals GeographicLib's own, inverse undoes it, and bad
// grids / missing origins fail naming the field.
#include "geo_projector.h"

#include <GeographicLib/LocalCartesian.hpp>
#include <GeographicLib/MGRS.hpp>
#include <GeographicLib/TransverseMercatorExact.hpp>
#include <GeographicLib/UTMUPS.hpp>

#include <cmath>
#include <utility>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace lanercnn::mapdb::geo {
namespace {

using ::testing::HasSubstr;

// Points around Tokyo (MGRS square 54SUE and its neighbours) and one far off.
const std::vector<std::pair<double, double>> kTokyo = {
    {35.6762, 139.6503}, {35.6812, 139.7671}, {35.62, 139.78}, {35.70, 139.60}};

TEST(GeoProjectorTest, MgrsIsUtmMinusTheSquaresCornerLikeAutowaresFmod) {
  auto frame = MakeGeoFrame(Projector::kMgrs, std::nullopt, std::nullopt, std::nullopt, "54SUE");
  ASSERT_TRUE(frame.ok()) << frame.status();
  EXPECT_EQ(frame->kind, "mgrs");
  EXPECT_EQ(frame->mgrs_grid, "54SUE");
  EXPECT_EQ(frame->utm_zone, 54);
  EXPECT_TRUE(frame->utm_north);
  auto projector = GeoProjector::Create(*frame);
  ASSERT_TRUE(projector.ok()) << projector.status();
  // Points inside the square: their local x, y are the MGRS easting/northing
  // within it, i.e. Autoware's fmod(UTM, 100 km).
  int zone = 0;
  bool north = true;
  double cx = 0, cy = 0;
  int prec = 0;
  GeographicLib::MGRS::Reverse("54SUE5000050000", zone, north, cx, cy, prec, false);
  for (const auto& [dx, dy] : std::vector<std::pair<double, double>>{{0, 0}, {-30000, 20000}, {40000, -45000}}) {
    double lat = 0, lon = 0;
    GeographicLib::UTMUPS::Reverse(54, true, cx + dx, cy + dy, lat, lon);
    double x = 0, y = 0;
    GeographicLib::UTMUPS::Forward(lat, lon, zone, north, x, y);
    ASSERT_EQ(zone, 54);
    auto local = projector->Forward(lat, lon);
    ASSERT_TRUE(local.ok()) << local.status();
    EXPECT_NEAR(local->x, std::fmod(x, 1e5), 1e-6);
    EXPECT_NEAR(local->y, std::fmod(y, 1e5), 1e-6);
    std::string grid;
    GeographicLib::MGRS::Forward(zone, north, x, y, lat, 0, grid);
    EXPECT_EQ(grid, "54SUE");
    auto back = projector->Inverse(*local);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_NEAR(back->lat, lat, 1e-10);
    EXPECT_NEAR(back->lon, lon, 1e-10);
  }
}

TEST(GeoProjectorTest, MgrsGridOfAPointIsGeographicLibs) {
  auto grid = MgrsGridOf(35.6762, 139.6503);
  ASSERT_TRUE(grid.ok()) << grid.status();
  int zone = 0;
  bool north = true;
  double x = 0, y = 0;
  GeographicLib::UTMUPS::Forward(35.6762, 139.6503, zone, north, x, y);
  std::string expected;
  GeographicLib::MGRS::Forward(zone, north, x, y, 35.6762, 0, expected);
  EXPECT_EQ(*grid, expected);
  EXPECT_FALSE(MgrsGridOf(89.5, 0.0).ok());  // UPS
}

TEST(GeoProjectorTest, LocalCartesianIsGeographicLibsEastNorth) {
  auto frame = MakeGeoFrame(Projector::kLocalCartesian, 35.6762, 139.6503, 40.0, "");
  ASSERT_TRUE(frame.ok()) << frame.status();
  EXPECT_EQ(frame->kind, "local_cartesian");
  ASSERT_TRUE(frame->origin_alt.has_value());
  EXPECT_EQ(*frame->origin_alt, 40.0);
  auto projector = GeoProjector::Create(*frame);
  ASSERT_TRUE(projector.ok()) << projector.status();
  const GeographicLib::LocalCartesian lc(35.6762, 139.6503, 40.0);
  for (const auto& [lat, lon] : kTokyo) {
    double x = 0, y = 0, z = 0;
    lc.Forward(lat, lon, 40.0, x, y, z);
    auto local = projector->Forward(lat, lon);
    ASSERT_TRUE(local.ok()) << local.status();
    EXPECT_NEAR(local->x, x, 1e-9);
    EXPECT_NEAR(local->y, y, 1e-9);
    // Inverse restores the point although z was dropped (up to 12 km here).
    auto back = projector->Inverse(*local);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_NEAR(back->lat, lat, 1e-10);
    EXPECT_NEAR(back->lon, lon, 1e-10);
  }
}

TEST(GeoProjectorTest, TransverseMercatorIsAutowaresExactTmMinusTheOrigin) {
  auto frame = MakeGeoFrame(Projector::kTransverseMercator, 35.6762, 139.6503, std::nullopt, "");
  ASSERT_TRUE(frame.ok()) << frame.status();
  auto projector = GeoProjector::Create(*frame);
  ASSERT_TRUE(projector.ok()) << projector.status();
  const auto& tm = GeographicLib::TransverseMercatorExact::UTM();
  double ox = 0, oy = 0;
  tm.Forward(139.6503, 35.6762, 139.6503, ox, oy);
  for (const auto& [lat, lon] : kTokyo) {
    double x = 0, y = 0;
    tm.Forward(139.6503, lat, lon, x, y);
    auto local = projector->Forward(lat, lon);
    ASSERT_TRUE(local.ok()) << local.status();
    EXPECT_NEAR(local->x, x - ox, 1e-9);
    EXPECT_NEAR(local->y, y - oy, 1e-9);
    auto back = projector->Inverse(*local);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_NEAR(back->lat, lat, 1e-10);
    EXPECT_NEAR(back->lon, lon, 1e-10);
  }
  auto origin = projector->Forward(35.6762, 139.6503);
  ASSERT_TRUE(origin.ok());
  EXPECT_NEAR(origin->x, 0.0, 1e-9);
  EXPECT_NEAR(origin->y, 0.0, 1e-9);
}

TEST(GeoProjectorTest, BadGridsAndMissingOriginsNameTheField) {
  for (const char* bad : {"54SUE12", "99ZZZ", "54S", "hello", "54SUI"}) {
    auto f = MakeGeoFrame(Projector::kMgrs, std::nullopt, std::nullopt, std::nullopt, bad);
    ASSERT_FALSE(f.ok()) << bad;
    EXPECT_THAT(f.status().message(), HasSubstr("mgrs_grid")) << bad;
  }
  auto empty = MakeGeoFrame(Projector::kMgrs, std::nullopt, std::nullopt, std::nullopt, "");
  EXPECT_THAT(empty.status().message(), HasSubstr("mgrs_grid"));
  for (Projector p : {Projector::kLocalCartesian, Projector::kTransverseMercator}) {
    auto f = MakeGeoFrame(p, std::nullopt, std::nullopt, std::nullopt, "");
    ASSERT_FALSE(f.ok());
    EXPECT_THAT(f.status().message(), HasSubstr("origin"));
    auto g = MakeGeoFrame(p, 95.0, 10.0, std::nullopt, "");
    EXPECT_THAT(g.status().message(), HasSubstr("origin"));
  }
  auto alt = MakeGeoFrame(Projector::kLocalCartesian, 35.0, 139.0, 1e9, "");
  EXPECT_THAT(alt.status().message(), HasSubstr("altitude"));
}

TEST(GeoProjectorTest, ParseProjectorAcceptsCliAndAutowareNames) {
  EXPECT_EQ(*ParseProjector("mgrs", "f"), Projector::kMgrs);
  EXPECT_EQ(*ParseProjector("MGRS", "f"), Projector::kMgrs);
  EXPECT_EQ(*ParseProjector("LocalCartesianUTM", "f"), Projector::kUtm);
  EXPECT_EQ(*ParseProjector("LocalCartesian", "f"), Projector::kLocalCartesian);
  EXPECT_EQ(*ParseProjector("transverse_mercator", "f"), Projector::kTransverseMercator);
  auto bad = ParseProjector("lambert", "--projector");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("--projector: unknown projector 'lambert'"));
  EXPECT_THAT(ParseProjector("Local", "projector_type").status().message(),
              HasSubstr("not supported"));
}

}  // namespace
}  // namespace lanercnn::mapdb::geo
