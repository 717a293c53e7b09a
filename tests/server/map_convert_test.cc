// map_convert: store metadata as the API's MapInfo (frame kind, format
// numbers, ingest time, warning count).
#include "map_convert.h"

#include "gtest/gtest.h"

namespace lanercnn::server {
namespace {

TEST(MapConvert, MapInfo) {
  mapdb::MapInfo m;
  m.map_id = "x";
  m.version = 4;
  m.format = mapdb::MapFormat::kCommonRoadXml;
  m.frame.kind = "utm";
  m.frame.utm_zone = 32;
  m.frame.origin_x = 100;
  m.frame.origin_lat = 49.0;
  m.bbox = {-1, -2, 3, 4};
  m.lane_count = 5;
  m.warnings = {"w1", "w2"};
  m.ingested_at = "2026-12-13T10:54:12Z";
  const v1::MapInfo p = ToProto(m, 123.5, 999);
  EXPECT_EQ(p.version(), 4);
  EXPECT_EQ(p.source_format(), v1::MAP_FORMAT_COMMONROAD_XML);
  EXPECT_EQ(p.frame().kind(), v1::MAP_FRAME_KIND_UTM);
  EXPECT_EQ(p.frame().utm_zone(), 32);
  EXPECT_DOUBLE_EQ(p.frame().origin_lat(), 49.0);
  EXPECT_FALSE(p.frame().has_origin_lon());
  EXPECT_DOUBLE_EQ(p.bounds().max_y(), 4);
  EXPECT_DOUBLE_EQ(p.stats().total_lane_length(), 123.5);
  EXPECT_EQ(p.source_size_bytes(), 999);
  EXPECT_EQ(p.warning_count(), 2);
  EXPECT_EQ(p.ingest_time().seconds() % 60, 12);
  m.frame.kind = "local";
  EXPECT_EQ(ToProto(m).frame().kind(), v1::MAP_FRAME_KIND_LOCAL);
  EXPECT_EQ(ToProto(m).frame().utm_zone(), 0);
  for (int f = 0; f <= 5; ++f) {  // Up to OpenDRIVE.
    EXPECT_EQ(static_cast<int>(FromProto(ToProto(static_cast<mapdb::MapFormat>(f)))), f);
  }
}

TEST(MapConvert, AutowareProjectorFrames) {
  mapdb::MapInfo m;
  m.frame.kind = "mgrs";
  m.frame.utm_zone = 54;
  m.frame.mgrs_grid = "54SUE";
  m.frame.vertical_datum = "WGS84";
  v1::MapFrame f = ToProto(m).frame();
  EXPECT_EQ(f.kind(), v1::MAP_FRAME_KIND_MGRS);
  EXPECT_EQ(f.utm_zone(), 54);
  EXPECT_EQ(f.mgrs_grid(), "54SUE");
  EXPECT_EQ(f.vertical_datum(), "WGS84");
  EXPECT_FALSE(f.has_origin_alt());
  m.frame = {};
  m.frame.kind = "local_cartesian";
  m.frame.origin_alt = 12.5;
  f = ToProto(m).frame();
  EXPECT_EQ(f.kind(), v1::MAP_FRAME_KIND_LOCAL_CARTESIAN);
  EXPECT_DOUBLE_EQ(f.origin_alt(), 12.5);
  EXPECT_EQ(f.utm_zone(), 0);
  m.frame.kind = "transverse_mercator";
  EXPECT_EQ(ToProto(m).frame().kind(), v1::MAP_FRAME_KIND_TRANSVERSE_MERCATOR);
}

}  // namespace
}  // namespace lanercnn::server
