// BuildSceneRequest: resampling onto the 10 Hz grid that ends at the
// reference time, masking, extrapolation within the allowed age, and the
// ForecastPolicy's skip reasons.
#include "scene_request.h"

#include <cmath>

#include "gtest/gtest.h"

namespace lanercnn::server {
namespace {

v1::Actor Track(const std::string& id, v1::ActorType type, int64_t t0_us, int64_t step_us, int n,
                double vx, double x0 = 0.0) {
  v1::Actor a;
  a.set_id(id);
  a.set_type(type);
  for (int k = 0; k < n; ++k) {
    v1::ActorState* s = a.add_states();
    s->set_timestamp_us(t0_us + k * step_us);
    s->set_x(x0 + vx * 1e-6 * static_cast<double>(k * step_us));
    s->set_y(2.0);
  }
  return a;
}

TEST(SceneRequest, IrregularStatesAreInterpolatedOntoTheGrid) {
  v1::PredictRequest r;
  r.set_map_id("m");
  // 7 Hz-ish states from t = 10 s to 12.1 s, moving at 5 m/s; reference 12.1 s.
  *r.add_actors() = Track("a", v1::ACTOR_TYPE_VEHICLE, 10'000'000, 150'000, 15, 5.0);
  r.set_reference_time_us(12'100'000);
  const SceneRequest s = BuildSceneRequest(r, ForecastPolicy{}, GridSpec{});
  EXPECT_EQ(s.reference_time_us, 12'100'000);
  ASSERT_EQ(s.window.tracks.size(), 1u);
  const input::WindowTrack& t = s.window.tracks[0];
  ASSERT_EQ(t.steps.size(), 50u);
  for (int i = 0; i < 20; ++i) {
    SCOPED_TRACE(i);
    const double g = 12.1 - 0.1 * (19 - i);  // Grid time, s.
    ASSERT_TRUE(t.steps[i].valid);
    EXPECT_NEAR(t.steps[i].x, 5.0 * (g - 10.0), 1e-9);
    EXPECT_DOUBLE_EQ(t.steps[i].y, 2.0);
  }
  for (int i = 20; i < 50; ++i) EXPECT_FALSE(t.steps[i].valid);
  EXPECT_EQ(s.targets, std::vector<int32_t>{0});
  EXPECT_TRUE(s.skipped.empty());
}

TEST(SceneRequest, TheDefaultReferenceIsTheLatestStateAndEarlyStepsAreMasked) {
  v1::PredictRequest r;
  r.set_map_id("m");
  *r.add_actors() = Track("a", v1::ACTOR_TYPE_VEHICLE, 0, 100'000, 5, 10.0);  // 0 .. 0.4 s.
  *r.add_actors() = Track("b", v1::ACTOR_TYPE_BUS, 0, 100'000, 8, 1.0);       // 0 .. 0.7 s.
  const SceneRequest s = BuildSceneRequest(r, ForecastPolicy{}, GridSpec{});
  EXPECT_EQ(s.reference_time_us, 700'000);
  // "a" was last seen 300 ms before the reference: stale, not a window track.
  ASSERT_EQ(s.window.tracks.size(), 1u);
  EXPECT_EQ(s.track_of_actor[0], -1);
  EXPECT_EQ(s.track_of_actor[1], 0);
  const input::WindowTrack& b = s.window.tracks[0];
  for (int i = 0; i < 12; ++i) EXPECT_FALSE(b.steps[i].valid) << i;  // Before its first state.
  for (int i = 12; i < 20; ++i) EXPECT_TRUE(b.steps[i].valid) << i;
  ASSERT_EQ(s.skipped.size(), 1u);
  EXPECT_EQ(s.skipped[0].actor, 0);
  EXPECT_EQ(s.skipped[0].reason, v1::FORECAST_SKIP_REASON_STALE_TRACK);
}

TEST(SceneRequest, ARecentLastStateIsExtrapolatedToThePresent) {
  v1::PredictRequest r;
  r.set_map_id("m");
  *r.add_actors() = Track("a", v1::ACTOR_TYPE_VEHICLE, 0, 100'000, 10, 10.0);  // Last at 0.9 s.
  r.mutable_actors(0)->mutable_states(9)->set_vx(10.0);
  r.mutable_actors(0)->mutable_states(9)->set_vy(0.0);
  r.mutable_actors(0)->mutable_states(9)->set_heading(0.25);
  r.set_reference_time_us(1'000'000);  // 100 ms later.
  const SceneRequest s = BuildSceneRequest(r, ForecastPolicy{}, GridSpec{});
  ASSERT_EQ(s.window.tracks.size(), 1u);
  const input::GridState& now = s.window.tracks[0].steps[19];
  ASSERT_TRUE(now.valid);
  EXPECT_NEAR(now.x, 10.0, 1e-9);
  ASSERT_TRUE(now.heading.has_value());
  EXPECT_DOUBLE_EQ(*now.heading, 0.25);
  EXPECT_EQ(s.targets.size(), 1u);
}

TEST(SceneRequest, SkipReasonsFollowThePolicyInOrder) {
  v1::PredictRequest r;
  r.set_map_id("m");
  *r.add_actors() = Track("ped", v1::ACTOR_TYPE_PEDESTRIAN, 0, 100'000, 20, 1.0);
  *r.add_actors() = Track("once", v1::ACTOR_TYPE_VEHICLE, 1'900'000, 100'000, 1, 0.0);
  *r.add_actors() = Track("parked", v1::ACTOR_TYPE_TRUCK, 0, 100'000, 20, 0.0);
  *r.add_actors() = Track("moving", v1::ACTOR_TYPE_VEHICLE, 0, 100'000, 20, 8.0);
  *r.add_actors() = Track("other", v1::ACTOR_TYPE_VEHICLE, 0, 100'000, 20, 8.0);
  r.add_target_actor_ids("ped");
  r.add_target_actor_ids("once");
  r.add_target_actor_ids("parked");
  r.add_target_actor_ids("moving");
  ForecastPolicy policy;
  policy.skip_stationary = true;
  policy.kinematic_forecasts.clear();  // Pedestrians are context only.
  const SceneRequest s = BuildSceneRequest(r, policy, GridSpec{});
  EXPECT_EQ(s.window.tracks.size(), 5u);  // Every actor is context.
  std::map<int, v1::ForecastSkipReason> reasons;
  for (const SkipDecision& d : s.skipped) reasons[d.actor] = d.reason;
  EXPECT_EQ(reasons.at(0), v1::FORECAST_SKIP_REASON_ACTOR_TYPE_NOT_FORECAST);
  EXPECT_EQ(reasons.at(1), v1::FORECAST_SKIP_REASON_TOO_FEW_STATES);
  EXPECT_EQ(reasons.at(2), v1::FORECAST_SKIP_REASON_STATIONARY);
  EXPECT_EQ(reasons.at(4), v1::FORECAST_SKIP_REASON_NOT_REQUESTED);
  EXPECT_EQ(reasons.count(3), 0u);
  ASSERT_EQ(s.targets.size(), 1u);
  EXPECT_EQ(s.actor_of_track[s.targets[0]], 3);
}

TEST(SceneRequest, RoadUsersOffTheLaneGraphGoToTheirKinematicForecaster) {
  v1::PredictRequest r;
  r.set_map_id("m");
  *r.add_actors() = Track("ped", v1::ACTOR_TYPE_PEDESTRIAN, 0, 100'000, 20, 1.0);
  *r.add_actors() = Track("car", v1::ACTOR_TYPE_VEHICLE, 0, 100'000, 20, 8.0);
  *r.add_actors() = Track("moto", v1::ACTOR_TYPE_MOTORCYCLIST, 0, 100'000, 20, 6.0);
  *r.add_actors() = Track("bike", v1::ACTOR_TYPE_CYCLIST, 0, 100'000, 20, 4.0);
  *r.add_actors() = Track("thing", v1::ACTOR_TYPE_UNKNOWN, 0, 100'000, 20, 4.0);
  *r.add_actors() = Track("new-ped", v1::ACTOR_TYPE_PEDESTRIAN, 1'900'000, 100'000, 1, 1.0);
  const SceneRequest s = BuildSceneRequest(r, ForecastPolicy{}, GridSpec{});
  ASSERT_EQ(s.targets.size(), 1u);
  EXPECT_EQ(s.actor_of_track[s.targets[0]], 1);
  ASSERT_EQ(s.kinematic_targets.size(), 3u);
  EXPECT_EQ(s.actor_of_track[s.kinematic_targets[0].track], 0);
  EXPECT_EQ(s.kinematic_targets[0].method, v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL);
  EXPECT_EQ(s.actor_of_track[s.kinematic_targets[1].track], 2);
  EXPECT_EQ(s.kinematic_targets[1].method, v1::FORECAST_METHOD_CTRV);
  EXPECT_EQ(s.actor_of_track[s.kinematic_targets[2].track], 3);
  EXPECT_EQ(s.kinematic_targets[2].method, v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL);
  std::map<int, v1::ForecastSkipReason> reasons;
  for (const SkipDecision& d : s.skipped) reasons[d.actor] = d.reason;
  EXPECT_EQ(reasons.at(4), v1::FORECAST_SKIP_REASON_ACTOR_TYPE_NOT_FORECAST);
  EXPECT_EQ(reasons.at(5), v1::FORECAST_SKIP_REASON_TOO_FEW_STATES) << "the same history rule";
  // A type in both lists goes to the network.
  ForecastPolicy both;
  both.forecast_actor_types.push_back(v1::ACTOR_TYPE_CYCLIST);
  const SceneRequest b = BuildSceneRequest(r, both, GridSpec{});
  EXPECT_EQ(b.targets.size(), 2u);
  EXPECT_EQ(b.kinematic_targets.size(), 2u);
}

TEST(SceneRequest, ARequestsOwnActorTypesNarrowThePolicy) {
  v1::PredictRequest r;
  r.set_map_id("m");
  *r.add_actors() = Track("ped", v1::ACTOR_TYPE_PEDESTRIAN, 0, 100'000, 20, 1.0);
  *r.add_actors() = Track("car", v1::ACTOR_TYPE_VEHICLE, 0, 100'000, 20, 8.0);
  r.add_forecast_actor_types(v1::ACTOR_TYPE_PEDESTRIAN);
  const SceneRequest s = BuildSceneRequest(r, ForecastPolicy{}, GridSpec{});
  EXPECT_EQ(s.window.tracks.size(), 2u) << "the car is still context";
  EXPECT_TRUE(s.targets.empty());
  ASSERT_EQ(s.kinematic_targets.size(), 1u);
  EXPECT_EQ(s.actor_of_track[s.kinematic_targets[0].track], 0);
  ASSERT_EQ(s.skipped.size(), 1u);
  EXPECT_EQ(s.skipped[0].actor, 1);
  EXPECT_EQ(s.skipped[0].reason, v1::FORECAST_SKIP_REASON_ACTOR_TYPE_NOT_FORECAST);
  EXPECT_NE(s.skipped[0].message.find("forecast_actor_types"), std::string::npos);
}

TEST(SceneRequest, StatesOlderThanTheHistoryWindowAreIgnored) {
  v1::PredictRequest r;
  r.set_map_id("m");
  *r.add_actors() = Track("a", v1::ACTOR_TYPE_VEHICLE, 0, 1'000'000, 6, 1.0);  // 0, 1, ... 5 s.
  const SceneRequest s = BuildSceneRequest(r, ForecastPolicy{}, GridSpec{});
  // Only the states at 3, 4 and 5 s are inside [3.0, 5.0]; grid 3.1 .. 5.0 is covered.
  ASSERT_EQ(s.window.tracks.size(), 1u);
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(s.window.tracks[0].steps[i].valid);
  EXPECT_NEAR(s.window.tracks[0].steps[0].x, 3.1, 1e-9);
  EXPECT_EQ(s.targets.size(), 1u);
}

TEST(SceneRequest, HeadingsInterpolateAlongTheShorterArc) {
  v1::PredictRequest r;
  r.set_map_id("m");
  v1::Actor a = Track("a", v1::ACTOR_TYPE_VEHICLE, 0, 200'000, 2, 1.0);
  a.mutable_states(0)->set_heading(3.0);
  a.mutable_states(1)->set_heading(-3.0);  // 0.28 rad further, across +-pi.
  *r.add_actors() = a;
  r.set_reference_time_us(200'000);
  const SceneRequest s = BuildSceneRequest(r, ForecastPolicy{}, GridSpec{});
  const input::GridState& mid = s.window.tracks[0].steps[18];  // t = 0.1 s.
  ASSERT_TRUE(mid.heading.has_value());
  EXPECT_NEAR(std::remainder(*mid.heading - (3.0 + (2 * M_PI - 6.0) / 2), 2 * M_PI), 0.0, 1e-9);
}

}  // namespace
}  // namespace lanercnn::server

namespace lanercnn::server {
namespace {

TEST(SceneRequest, ExtremeTimestampsDoNotOverflow) {
  v1::PredictRequest r;
  r.set_map_id("m");
  v1::Actor* a = r.add_actors();
  a->set_id("old");
  a->set_type(v1::ACTOR_TYPE_VEHICLE);
  a->add_states()->set_timestamp_us(INT64_MIN + 1);
  a->add_states()->set_timestamp_us(INT64_MAX - 1);
  r.set_reference_time_us(INT64_MAX);
  const SceneRequest s = BuildSceneRequest(r, ForecastPolicy{}, GridSpec{});
  ASSERT_EQ(s.skipped.size(), 1u);
  EXPECT_EQ(s.skipped[0].reason, v1::FORECAST_SKIP_REASON_TOO_FEW_STATES);
}

}  // namespace
}  // namespace lanercnn::server
