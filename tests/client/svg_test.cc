// The SVG picture: well-formed, with lanes, histories and one path per mode,
// text escaped, bounds around everything.
#include "svg.h"

#include "gtest/gtest.h"

namespace lanercnn::client {
namespace {

size_t Count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}

TEST(Svg, DrawsLanesHistoriesAndModes) {
  v1::PredictRequest req;
  v1::Actor* a = req.add_actors();
  a->set_id("car<1>&");
  a->set_type(v1::ACTOR_TYPE_VEHICLE);
  for (int k = 0; k < 3; ++k) {
    v1::ActorState* s = a->add_states();
    s->set_x(k);
    s->set_y(0);
  }
  v1::PredictResponse resp;
  v1::ActorForecast* f = resp.add_forecasts();
  f->set_actor_id("car<1>&");
  for (int m = 0; m < 3; ++m) {
    v1::ForecastMode* mode = f->add_modes();
    mode->set_probability(1.0 / 3);
    for (int k = 1; k <= 30; ++k) {
      v1::Waypoint* w = mode->add_waypoints();
      w->set_x(2 + k);
      w->set_y(m * k * 0.2);
    }
  }
  v1::Lane lane;
  for (int x : {-20, 50}) {
    v1::Point2* p = lane.add_centerline();
    p->set_x(x);
    p->set_y(0);
  }
  const std::string svg = RenderSvg(req, resp, {lane});
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_EQ(Count(svg, "<title>car&lt;1&gt;&amp; mode"), 3u);
  EXPECT_EQ(svg.find("car<1>"), std::string::npos);
  EXPECT_NE(svg.find("stroke-dasharray"), std::string::npos);  // The lane.
  EXPECT_NE(svg.find("10 m"), std::string::npos);
  const std::vector<double> b = SceneBounds(req, resp, 15);
  EXPECT_DOUBLE_EQ(b[0], -15);
  EXPECT_DOUBLE_EQ(b[2], 32 + 15);
  EXPECT_DOUBLE_EQ(b[3], 2 * 30 * 0.2 + 15);
}

}  // namespace
}  // namespace lanercnn::client
