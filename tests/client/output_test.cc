// Output formats: the table names actors, modes and skip reasons; JSON and
// GeoJSON parse and hold what they should.
#include "output.h"

#include <nlohmann/json.hpp>

#include "gtest/gtest.h"

namespace lanercnn::client {
namespace {

void Fill(v1::PredictRequest& req, v1::PredictResponse& resp) {
  v1::Actor* a = req.add_actors();
  a->set_id("veh-1");
  a->set_type(v1::ACTOR_TYPE_VEHICLE);
  v1::ActorState* s = a->add_states();
  s->set_x(0);
  s->set_y(0);
  v1::Actor* p = req.add_actors();
  p->set_id("ped-2");
  p->set_type(v1::ACTOR_TYPE_PEDESTRIAN);
  p->add_states()->set_x(5);
  resp.set_map_id("m");
  resp.set_map_version(2);
  v1::ActorForecast* f = resp.add_forecasts();
  f->set_actor_id("veh-1");
  f->set_actor_type(v1::ACTOR_TYPE_VEHICLE);
  for (int m = 0; m < 2; ++m) {
    v1::ForecastMode* mode = f->add_modes();
    mode->set_probability(m == 0 ? 0.7 : 0.3);
    for (int k = 1; k <= 30; ++k) {
      v1::Waypoint* w = mode->add_waypoints();
      w->set_t(0.1 * k);
      w->set_x(1.0 * k);
      w->set_y(m * 0.1 * k);
    }
  }
  v1::SkippedActor* sk = resp.add_skipped_actors();
  sk->set_actor_id("ped-2");
  sk->set_reason(v1::FORECAST_SKIP_REASON_ACTOR_TYPE_NOT_FORECAST);
  sk->set_message("ACTOR_TYPE_PEDESTRIAN is not a forecast type");
}

TEST(Output, Table) {
  v1::PredictRequest req;
  v1::PredictResponse resp;
  Fill(req, resp);
  const std::string t = FormatTable(req, resp);
  EXPECT_NE(t.find("veh-1"), std::string::npos) << t;
  EXPECT_NE(t.find("0.700"), std::string::npos);
  EXPECT_NE(t.find("30.00"), std::string::npos);  // End x.
  EXPECT_NE(t.find("ped-2                skipped: actor_type_not_forecast"), std::string::npos)
      << t;
  EXPECT_NE(t.find("timings (ms)"), std::string::npos);
  EXPECT_NE(t.find("model  v0, request"), std::string::npos) << t;  // No label: none shown.
  resp.mutable_model()->set_name("lanercnn");
  resp.mutable_model()->set_version(2);
  resp.set_model_label("highways");
  EXPECT_NE(FormatTable(req, resp).find("model lanercnn v2 (highways), request"),
            std::string::npos);
}

TEST(Output, JsonAndGeoJson) {
  v1::PredictRequest req;
  v1::PredictResponse resp;
  Fill(req, resp);
  const nlohmann::json j = nlohmann::json::parse(ToJson(resp));
  EXPECT_EQ(j["mapVersion"], "2");  // int64 as a string.
  EXPECT_EQ(j["forecasts"][0]["modes"].size(), 2u);
  auto text = ToGeoJson(req, resp);
  ASSERT_TRUE(text.ok()) << text.status();
  const nlohmann::json g = nlohmann::json::parse(*text);
  EXPECT_EQ(g["type"], "FeatureCollection");
  EXPECT_EQ(g["lanercnn"]["coordinates"],
            "local metres of the map frame (x east, y north), not WGS84");
  EXPECT_EQ(g["features"][2]["geometry"]["coordinates"][30][0], 30.0);
  ASSERT_EQ(g["features"].size(), 4u);  // 2 histories + 2 modes.
  EXPECT_EQ(g["features"][2]["properties"]["kind"], "forecast");
  EXPECT_EQ(g["features"][2]["geometry"]["coordinates"].size(), 31u);  // Present + 30.
  EXPECT_EQ(g["features"][1]["geometry"]["coordinates"].size(), 2u);   // One state, doubled.
}

TEST(Output, GeoJsonOfAGeoReferencedMapIsWgs84LongitudeFirst) {
  v1::PredictRequest req;
  v1::PredictResponse resp;
  Fill(req, resp);
  // UTM zone 32 north with the origin on the zone's meridian at the equator
  // (easting 500 000): local (0, 0) is 0 N 9 E, and 30 m east is lon > 9.
  v1::MapFrame frame;
  frame.set_kind(v1::MAP_FRAME_KIND_UTM);
  frame.set_utm_zone(32);
  frame.set_utm_north(true);
  frame.set_origin_x(500000.0);
  auto wgs84 = Wgs84FrameOf(frame);
  ASSERT_TRUE(wgs84.ok()) << wgs84.status();
  auto text = ToGeoJson(req, resp, &*wgs84);
  ASSERT_TRUE(text.ok()) << text.status();
  const nlohmann::json g = nlohmann::json::parse(*text);
  EXPECT_EQ(g["lanercnn"]["coordinates"], "WGS84 longitude, latitude (RFC 7946)");
  const nlohmann::json& start = g["features"][0]["geometry"]["coordinates"][0];
  EXPECT_NEAR(start[0].get<double>(), 9.0, 1e-12);  // Longitude first.
  EXPECT_NEAR(start[1].get<double>(), 0.0, 1e-12);
  const nlohmann::json& end = g["features"][2]["geometry"]["coordinates"][30];
  // 30 m east at the equator, scaled by UTM's 0.9996: 30 / 0.9996 / 111 319.49 degrees.
  EXPECT_NEAR(end[0].get<double>(), 9.0 + 30.0 / 0.9996 / 111319.4908, 1e-9);
  EXPECT_NEAR(end[1].get<double>(), 0.0, 1e-9);
}

TEST(Output, MapFramesWithoutAGeodeticTieStayLocal) {
  v1::MapFrame local;
  local.set_kind(v1::MAP_FRAME_KIND_LOCAL);
  auto none = Wgs84FrameOf(local);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("MAP_FRAME_KIND_LOCAL"), std::string::npos);
  v1::MapFrame tm;
  tm.set_kind(v1::MAP_FRAME_KIND_TRANSVERSE_MERCATOR);  // Without its origin.
  EXPECT_FALSE(Wgs84FrameOf(tm).ok());
}

TEST(Output, GeoJsonNamesAPointItCannotProject) {
  v1::PredictRequest req;
  v1::PredictResponse resp;
  Fill(req, resp);
  resp.mutable_forecasts(0)->mutable_modes(0)->mutable_waypoints(0)->set_x(1e12);
  v1::MapFrame frame;
  frame.set_kind(v1::MAP_FRAME_KIND_UTM);
  frame.set_utm_zone(32);
  auto wgs84 = Wgs84FrameOf(frame);
  ASSERT_TRUE(wgs84.ok());
  auto text = ToGeoJson(req, resp, &*wgs84);
  ASSERT_FALSE(text.ok());
  EXPECT_NE(text.status().message().find("--local-coordinates"), std::string::npos)
      << text.status();
}

TEST(Output, MapTables) {
  v1::MapInfo m;
  m.set_map_id("demo");
  m.set_version(3);
  m.mutable_stats()->set_lane_count(20);
  EXPECT_NE(FormatMapTable({m}).find("demo"), std::string::npos);
  EXPECT_NE(FormatMapTable({m}).find("1 maps"), std::string::npos);
  EXPECT_NE(FormatMapInfo(m).find("lanes      20"), std::string::npos);
  v1::Lane l;
  l.set_lane_id(4);
  l.set_source_id("3002");
  l.set_distance(0.25);
  EXPECT_NE(FormatLaneTable({l}).find("3002"), std::string::npos);
  EXPECT_NE(FormatLaneTable({l}).find("0.25"), std::string::npos);
}

}  // namespace
}  // namespace lanercnn::client
