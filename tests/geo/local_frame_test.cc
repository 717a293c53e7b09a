// LocalFrame: each frame kind's formula, both ways, and its refusals.
#include "lanercnn/geo/local_frame.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

namespace lanercnn::geo {
namespace {

using ::testing::HasSubstr;

constexpr double kDegreeTolerance = 1e-9;

FrameSpec Utm(int zone, bool north, double origin_x, double origin_y) {
  FrameSpec s;
  s.kind = FrameKind::kUtm;
  s.utm_zone = zone;
  s.utm_north = north;
  s.origin_x = origin_x;
  s.origin_y = origin_y;
  return s;
}

FrameSpec AtOrigin(FrameKind kind, double lat, double lon) {
  FrameSpec s;
  s.kind = kind;
  s.origin_lat = lat;
  s.origin_lon = lon;
  return s;
}

void ExpectRoundTrip(const LocalFrame& frame, LatLon p) {
  auto local = frame.FromWgs84(p);
  ASSERT_TRUE(local.ok()) << local.status();
  auto back = frame.ToWgs84(*local);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_NEAR(back->lat, p.lat, kDegreeTolerance);
  EXPECT_NEAR(back->lon, p.lon, kDegreeTolerance);
}

TEST(LocalFrameTest, NamesEveryKindBothWays) {
  for (FrameKind k : {FrameKind::kLocal, FrameKind::kUtm, FrameKind::kMgrs,
                      FrameKind::kLocalCartesian, FrameKind::kTransverseMercator}) {
    auto parsed = ParseFrameKind(FrameKindName(k));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, k);
  }
  auto bad = ParseFrameKind("lambert");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("'lambert'"));
}

TEST(LocalFrameTest, RefusesFramesItCannotTieToWgs84) {
  auto local = LocalFrame::Create(FrameSpec{});
  ASSERT_FALSE(local.ok());
  EXPECT_THAT(local.status().message(), HasSubstr("no geodetic reference"));

  auto zone = LocalFrame::Create(Utm(0, true, 0, 0));
  ASSERT_FALSE(zone.ok());
  EXPECT_THAT(zone.status().message(), HasSubstr("UTM zone 0"));

  FrameSpec no_origin;
  no_origin.kind = FrameKind::kTransverseMercator;
  auto tm = LocalFrame::Create(no_origin);
  ASSERT_FALSE(tm.ok());
  EXPECT_THAT(tm.status().message(), HasSubstr("transverse_mercator needs an origin"));

  FrameSpec nan_origin = Utm(32, true, std::nan(""), 0);
  EXPECT_FALSE(LocalFrame::Create(nan_origin).ok());
}

TEST(LocalFrameTest, UtmIsTheZoneMinusTheOrigin) {
  // On zone 32's central meridian (9 E) at the equator, UTM is (500 000, 0).
  auto frame = LocalFrame::Create(Utm(32, true, 500000.0, 0.0));
  ASSERT_TRUE(frame.ok()) << frame.status();
  auto p = frame->FromWgs84({0.0, 9.0});
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_NEAR(p->x, 0.0, 1e-6);
  EXPECT_NEAR(p->y, 0.0, 1e-6);
  // The WGS84 meridian arc from the equator to 1 N is 110 574.389 m; UTM scales it by 0.9996.
  auto north = frame->FromWgs84({1.0, 9.0});
  ASSERT_TRUE(north.ok());
  EXPECT_NEAR(north->x, 0.0, 1e-6);
  EXPECT_NEAR(north->y, 110574.389 * 0.9996, 0.01);
  ExpectRoundTrip(*frame, {1.0, 9.0});
  ExpectRoundTrip(*frame, {48.137, 11.575});  // Munich, outside the zone's own meridian.
}

TEST(LocalFrameTest, UtmStaysInTheFramesZoneAndHemisphere) {
  // A southern-hemisphere frame keeps its false northing across the equator,
  // and a frame in zone 32 keeps projecting a point of zone 33 in zone 32.
  auto frame = LocalFrame::Create(Utm(32, false, 500000.0, 10000000.0));
  ASSERT_TRUE(frame.ok());
  auto south = frame->FromWgs84({-0.0005, 9.0});
  auto north = frame->FromWgs84({0.0005, 9.0});
  ASSERT_TRUE(south.ok() && north.ok());
  EXPECT_NEAR(north->y - south->y, 110.57, 0.05);
  auto east = LocalFrame::Create(Utm(32, true, 0, 0));
  ASSERT_TRUE(east.ok());
  auto beyond = east->FromWgs84({48.0, 12.1});  // Zone 33 by longitude.
  ASSERT_TRUE(beyond.ok());
  EXPECT_GT(beyond->x, 700000.0);  // Zone 32's easting, past its edge, not zone 33's.
  ExpectRoundTrip(*east, {48.0, 12.1});
}

TEST(LocalFrameTest, LocalCartesianPutsTheOriginAtZeroOnItsHeight) {
  FrameSpec spec = AtOrigin(FrameKind::kLocalCartesian, 35.681, 139.767);
  spec.origin_alt = 40.0;
  auto frame = LocalFrame::Create(spec);
  ASSERT_TRUE(frame.ok()) << frame.status();
  auto origin = frame->FromWgs84({35.681, 139.767});
  ASSERT_TRUE(origin.ok());
  EXPECT_NEAR(origin->x, 0.0, 1e-6);
  EXPECT_NEAR(origin->y, 0.0, 1e-6);
  auto back = frame->ToWgs84({0.0, 0.0});
  ASSERT_TRUE(back.ok());
  EXPECT_NEAR(back->lat, 35.681, kDegreeTolerance);
  EXPECT_NEAR(back->lon, 139.767, kDegreeTolerance);
  // 2 km away the tangent plane drops ~0.3 m below the ellipsoid height: the
  // inverse must still land on the point projected at the origin's height.
  ExpectRoundTrip(*frame, {35.699, 139.767});
  ExpectRoundTrip(*frame, {35.681, 139.789});
}

TEST(LocalFrameTest, TransverseMercatorIsCentredOnTheOrigin) {
  auto frame = LocalFrame::Create(AtOrigin(FrameKind::kTransverseMercator, 35.0, 139.0));
  ASSERT_TRUE(frame.ok()) << frame.status();
  // The spec's origin offset is what the importer stores: TM(origin).
  FrameSpec spec = frame->spec();
  auto raw = frame->FromWgs84({35.0, 139.0});
  ASSERT_TRUE(raw.ok());
  spec.origin_x = raw->x;
  spec.origin_y = raw->y;
  auto centred = LocalFrame::Create(spec);
  ASSERT_TRUE(centred.ok());
  auto origin = centred->FromWgs84({35.0, 139.0});
  ASSERT_TRUE(origin.ok());
  EXPECT_NEAR(origin->x, 0.0, 1e-6);
  EXPECT_NEAR(origin->y, 0.0, 1e-6);
  ExpectRoundTrip(*centred, {35.01, 139.02});
}

TEST(LocalFrameTest, MgrsIsUtmFromTheSquaresCorner) {
  // 54SUE's south-west corner: zone 54 north, easting 300 000, northing 3 900 000.
  FrameSpec spec = Utm(54, true, 300000.0, 3900000.0);
  spec.kind = FrameKind::kMgrs;
  auto frame = LocalFrame::Create(spec);
  ASSERT_TRUE(frame.ok());
  auto corner = frame->ToWgs84({0.0, 0.0});
  ASSERT_TRUE(corner.ok());
  auto utm = LocalFrame::Create(Utm(54, true, 0.0, 0.0));
  ASSERT_TRUE(utm.ok());
  auto same = utm->FromWgs84(*corner);
  ASSERT_TRUE(same.ok());
  EXPECT_NEAR(same->x, 300000.0, 1e-6);
  EXPECT_NEAR(same->y, 3900000.0, 1e-6);
  ExpectRoundTrip(*frame, {35.3, 138.9});
}

TEST(LocalFrameTest, NonFinitePointsAreErrorsNotNumbers) {
  auto frame = LocalFrame::Create(Utm(32, true, 0, 0));
  ASSERT_TRUE(frame.ok());
  auto a = frame->ToWgs84({std::nan(""), 0.0});
  ASSERT_FALSE(a.ok());
  EXPECT_THAT(a.status().message(), HasSubstr("not finite"));
  auto b = frame->FromWgs84({91.0, 0.0});
  ASSERT_FALSE(b.ok());
  EXPECT_THAT(b.status().message(), HasSubstr("not a geodetic point"));
}

}  // namespace
}  // namespace lanercnn::geo
