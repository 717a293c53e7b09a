// End to end on a real OpenDRIVE map: fabriksgatan.xodr (Gothenburg streets)
// is uploaded through MapService, cars are made to drive its lanes (tracks
// generated from the centrelines the server returns), and the shipped model
// forecasts them: every car gets the network's modes, and the most likely
// mode stays on the lane graph.
#include <algorithm>
#include <cmath>
#include <limits>

#include "e2e/e2e_support.h"

namespace lanercnn::testing {
namespace {

double Length(const v1::Lane& lane) {
  double s = 0.0;
  for (int i = 1; i < lane.centerline_size(); ++i) {
    s += std::hypot(lane.centerline(i).x() - lane.centerline(i - 1).x(),
                    lane.centerline(i).y() - lane.centerline(i - 1).y());
  }
  return s;
}

// The point at arc length s along the lane's centreline.
v1::Point2 PointAt(const v1::Lane& lane, double s) {
  for (int i = 1; i < lane.centerline_size(); ++i) {
    const v1::Point2& a = lane.centerline(i - 1);
    const v1::Point2& b = lane.centerline(i);
    const double d = std::hypot(b.x() - a.x(), b.y() - a.y());
    if (s <= d || i + 1 == lane.centerline_size()) {
      const double u = d > 0 ? std::clamp(s / d, 0.0, 1.0) : 0.0;
      v1::Point2 p;
      p.set_x(a.x() + u * (b.x() - a.x()));
      p.set_y(a.y() + u * (b.y() - a.y()));
      return p;
    }
    s -= d;
  }
  return lane.centerline(0);
}

// Distance from (x, y) to the nearest centreline segment of `lanes`.
double DistanceToLanes(const std::vector<v1::Lane>& lanes, double x, double y) {
  double best = std::numeric_limits<double>::infinity();
  for (const v1::Lane& lane : lanes) {
    for (int i = 1; i < lane.centerline_size(); ++i) {
      const double ax = lane.centerline(i - 1).x(), ay = lane.centerline(i - 1).y();
      const double dx = lane.centerline(i).x() - ax, dy = lane.centerline(i).y() - ay;
      const double len2 = dx * dx + dy * dy;
      const double u = len2 > 0 ? std::clamp(((x - ax) * dx + (y - ay) * dy) / len2, 0.0, 1.0) : 0.0;
      best = std::min(best, std::hypot(x - (ax + u * dx), y - (ay + u * dy)));
    }
  }
  return best;
}

TEST(OpenDriveE2E, CarsDrivingFabriksgatanAreForecastAlongItsLanes) {
  LANERCNN_REQUIRE_DATA("opendrive/fabriksgatan.xodr");
  const auto dir = MakeTempDir("opendrive_e2e");
  server::ServerConfig config = TestConfig(dir);
  config.weights = SourcePath("models/lanercnn_interaction.safetensors").string();
  auto ts = StartTestServer(config, dir);
  ASSERT_NE(ts, nullptr);
  client::Client& c = *ts->client;

  auto ingest = c.IngestMapFile((DataDir() / "opendrive" / "fabriksgatan.xodr").string());
  ASSERT_TRUE(ingest.ok()) << ingest.error.ToString();
  EXPECT_EQ(ingest.value.format(), v1::MAP_FORMAT_OPENDRIVE);
  const v1::MapInfo& map = ingest.value.map();

  v1::QueryLanesRequest query;
  query.set_map_id(map.map_id());
  *query.mutable_bbox() = map.bounds();
  auto lanes = c.QueryAllLanes(query);
  ASSERT_TRUE(lanes.ok()) << lanes.error.ToString();
  ASSERT_EQ(static_cast<int64_t>(lanes.value.size()), ingest.value.lane_count());

  // Up to four cars, each on its own lane long enough for 2 s at 6 m/s plus a
  // forecast, driving it from its start at 10 Hz.
  constexpr double kSpeed = 6.0;
  v1::PredictRequest request;
  request.set_map_id(map.map_id());
  request.set_reference_time_us(1'900'000);
  for (const v1::Lane& lane : lanes.value) {
    if (request.actors_size() == 4) break;
    if (Length(lane) < 2.0 * kSpeed + 10.0) continue;
    v1::Actor* actor = request.add_actors();
    actor->set_id("car-" + std::to_string(lane.lane_id()));
    actor->set_type(v1::ACTOR_TYPE_VEHICLE);
    for (int k = 0; k < 20; ++k) {
      const v1::Point2 p = PointAt(lane, 1.0 + kSpeed * 0.1 * k);
      v1::ActorState* state = actor->add_states();
      state->set_timestamp_us(int64_t{100'000} * k);
      state->set_x(p.x());
      state->set_y(p.y());
    }
  }
  ASSERT_GE(request.actors_size(), 2) << "fabriksgatan has long lanes";

  auto r = c.Predict(request);
  ASSERT_TRUE(r.ok()) << r.error.ToString();
  ASSERT_EQ(r.value.forecasts_size(), request.actors_size()) << r.value.DebugString();
  for (const v1::ActorForecast& f : r.value.forecasts()) {
    SCOPED_TRACE(f.actor_id());
    EXPECT_EQ(f.method(), v1::FORECAST_METHOD_LANERCNN);
    ASSERT_EQ(f.modes_size(), 6);
    // The most likely mode keeps to the lanes: every waypoint within a lane
    // width of some centreline, and the car keeps moving.
    const v1::ForecastMode& best = f.modes(0);
    double worst = 0.0;
    for (const v1::Waypoint& w : best.waypoints()) {
      worst = std::max(worst, DistanceToLanes(lanes.value, w.x(), w.y()));
    }
    EXPECT_LT(worst, 3.5);
    const v1::Waypoint& end = best.waypoints(best.waypoints_size() - 1);
    const v1::ActorState* now = nullptr;
    for (const v1::Actor& a : request.actors()) {
      if (a.id() == f.actor_id()) now = &a.states(a.states_size() - 1);
    }
    ASSERT_NE(now, nullptr);
    EXPECT_GT(std::hypot(end.x() - now->x(), end.y() - now->y()), 5.0);
  }
}

}  // namespace
}  // namespace lanercnn::testing
