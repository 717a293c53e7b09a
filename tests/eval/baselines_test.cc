// Tests of the baselines (constant velocity, CTRV, lane following, the
// multi-modal kinematic forecaster): exactness on hand-built windows where
// each model is exact, past-only behaviour, fallbacks, lane following on a
// hand-made forked road, and the comparisons on real INTERACTION, Argoverse 1
// and SinD windows when the data is present.
#include "baselines.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "lanercnn/eval/harness.h"
#include "lanercnn/eval/predictor.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/mapdb/region_source.h"
#include "lanercnn/scenes/readers.h"
#include "lanercnn/scenes/windows.h"
#include "test_support.h"

namespace lanercnn::eval {
namespace {

using mapdb::Point2;
using input::GridState;

constexpr double kPi = std::numbers::pi;
constexpr int kPast = 20;
constexpr int kFuture = 30;
constexpr double kDt = 0.1;

// A state at time step i of a motion given as functions of time. `fields`
// picks what the "source" reports besides x/y.
struct Fields {
  bool velocity = true;
  bool heading = true;
};

template <typename Pos, typename Vel, typename Head>
input::WindowTrack MakeTrack(const std::string& id, Pos pos, Vel vel, Head head, Fields fields) {
  input::WindowTrack t;
  t.id = id;
  t.type = input::ActorType::kVehicle;
  for (int i = 0; i < kPast + kFuture; ++i) {
    const double time = (i - (kPast - 1)) * kDt;  // 0 at the present.
    GridState s;
    s.valid = true;
    const Point2 p = pos(time);
    s.x = p.x;
    s.y = p.y;
    if (fields.velocity) {
      const Point2 v = vel(time);
      s.vx = v.x;
      s.vy = v.y;
    }
    if (fields.heading) s.heading = std::remainder(head(time), 2.0 * kPi);
    t.steps.push_back(s);
  }
  return t;
}

input::Window MakeWindow(std::vector<input::WindowTrack> tracks, std::string map_id = "") {
  input::Window w;
  w.id = "synthetic@1.9";
  w.source = "synthetic";
  w.recording_id = "synthetic";
  w.map_id = std::move(map_id);
  w.past_steps = kPast;
  w.future_steps = kFuture;
  w.dt = kDt;
  for (size_t i = 0; i < tracks.size(); ++i) w.target_indices.push_back(static_cast<int>(i));
  w.tracks = std::move(tracks);
  return w;
}

// A straight track at constant velocity v from p0 (at the present).
input::WindowTrack StraightTrack(Point2 p0, Point2 v, Fields fields = {}) {
  return MakeTrack(
      "straight", [=](double t) { return Point2{p0.x + v.x * t, p0.y + v.y * t}; },
      [=](double) { return v; }, [=](double) { return std::atan2(v.y, v.x); }, fields);
}

// A circle of radius r about c, heading h0 at the present, yaw rate w (> 0
// counter-clockwise); speed |w| r.
struct Circle {
  Point2 c;
  double r;
  double h0;
  double w;
  Point2 Pos(double t) const {
    const double h = h0 + w * t;
    const double side = w > 0 ? 1.0 : -1.0;  // Centre to the left when turning left.
    return {c.x + side * r * std::sin(h), c.y - side * r * std::cos(h)};
  }
  Point2 Vel(double t) const {
    const double h = h0 + w * t;
    const double v = std::abs(w) * r;
    return {v * std::cos(h), v * std::sin(h)};
  }
  input::WindowTrack Track(Fields fields) const {
    return MakeTrack(
        "arc", [this](double t) { return Pos(t); }, [this](double t) { return Vel(t); },
        [this](double t) { return h0 + w * t; }, fields);
  }
};

double Dist(Point2 a, Point2 b) { return std::hypot(a.x - b.x, a.y - b.y); }

std::vector<MultiModalPrediction> PredictAll(Predictor& p, const input::Window& w,
                                      mapdb::MapStore* store = nullptr, int k = 6) {
  std::optional<mapdb::StoreRegionSource> regions;
  if (store != nullptr) regions.emplace(*store);
  PredictionContext ctx;
  ctx.regions = regions ? &*regions : nullptr;
  ctx.num_modes = k;
  auto out = p.Predict(w, ctx);
  EXPECT_TRUE(out.ok()) << p.name() << ": " << out.status();
  if (!out.ok()) return {};
  EXPECT_EQ(out->size(), w.target_indices.size());
  for (const MultiModalPrediction& m : *out) {
    EXPECT_TRUE(ValidatePrediction(m, static_cast<size_t>(w.future_steps)).ok());
    EXPECT_LE(m.modes.size(), static_cast<size_t>(k));
    double sum = 0.0;
    for (double q : m.probabilities) sum += q;
    EXPECT_NEAR(sum, 1.0, 1e-12);
  }
  return *out;
}

// The future position of the window's first target at step k (0 = first future step).
Point2 Truth(const input::Window& w, int k, int target = 0) {
  const GridState& s = w.tracks[w.target_indices[target]].steps[w.past_steps + k];
  return {s.x, s.y};
}

void ExpectFollowsTruth(const Trajectory& mode, const input::Window& w, double tol) {
  ASSERT_EQ(mode.size(), static_cast<size_t>(w.future_steps));
  for (int k = 0; k < w.future_steps; ++k) {
    EXPECT_LE(Dist(mode[k], Truth(w, k)), tol) << "step " << k;
  }
}

// ---- Factory and validation ------------------------------------------------

TEST(BaselinesTest, FactoryKnowsEveryName) {
  for (const std::string& name : BaselineNames()) {
    auto p = MakeBaseline(name);
    ASSERT_TRUE(p.ok()) << p.status();
    EXPECT_EQ((*p)->name(), name);
  }
  auto bad = MakeBaseline("nearest_neighbour");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("lane_following"), std::string_view::npos);
}

TEST(BaselinesTest, RejectsBadWindowsAndOptions) {
  const input::Window good = MakeWindow({StraightTrack({0, 0}, {5, 0})});
  for (const std::string& name : BaselineNames()) {
    auto p = *MakeBaseline(name);
    PredictionContext ctx;
    ctx.num_modes = 0;
    EXPECT_EQ(p->Predict(good, ctx).status().code(), absl::StatusCode::kInvalidArgument) << name;
    ctx.num_modes = 6;
    input::Window w = good;
    w.target_indices = {3};
    EXPECT_EQ(p->Predict(w, ctx).status().code(), absl::StatusCode::kInvalidArgument) << name;
    w = good;
    for (int i = 0; i < kPast; ++i) w.tracks[0].steps[i].valid = false;
    EXPECT_EQ(p->Predict(w, ctx).status().code(), absl::StatusCode::kInvalidArgument) << name;
    w = good;
    w.dt = 0.0;
    EXPECT_EQ(p->Predict(w, ctx).status().code(), absl::StatusCode::kInvalidArgument) << name;
    w = good;
    w.future_steps = 0;
    EXPECT_EQ(p->Predict(w, ctx).status().code(), absl::StatusCode::kInvalidArgument) << name;
  }
}

TEST(BaselinesTest, NoTargetsGivesNoPredictions) {
  input::Window w = MakeWindow({StraightTrack({0, 0}, {5, 0})});
  w.target_indices.clear();
  for (const std::string& name : BaselineNames()) {
    auto p = *MakeBaseline(name);
    auto out = p->Predict(w, {});
    ASSERT_TRUE(out.ok()) << out.status();
    EXPECT_TRUE(out->empty());
  }
}

// ---- Constant velocity -----------------------------------------------------

TEST(ConstantVelocityTest, ExactOnStraightConstantSpeedTrack) {
  for (bool given : {true, false}) {
    for (int fit : {2, 5}) {
      const input::Window w = MakeWindow(
          {StraightTrack({12.0, -3.0}, {3.0, -4.0}, Fields{given, given})});
      MotionEstimateOptions o;
      o.velocity_fit_steps = fit;
      ConstantVelocityPredictor cv(o);
      const auto out = PredictAll(cv, w, nullptr, 6);
      ASSERT_EQ(out.size(), 1u);
      // One mode whatever K asks for (see baselines.h).
      ASSERT_EQ(out[0].modes.size(), 1u);
      EXPECT_EQ(out[0].probabilities[0], 1.0);
      ExpectFollowsTruth(out[0].modes[0], w, 1e-9);
    }
  }
}

TEST(ConstantVelocityTest, VelocityFromPositionsSkipsInvalidSteps) {
  input::Window w = MakeWindow({StraightTrack({0, 0}, {8.0, 1.0}, Fields{false, false})});
  w.tracks[0].steps[kPast - 2].valid = false;  // A gap just before the present.
  ConstantVelocityPredictor cv;
  const auto out = PredictAll(cv, w);
  ASSERT_EQ(out.size(), 1u);
  ExpectFollowsTruth(out[0].modes[0], w, 1e-9);
}

TEST(ConstantVelocityTest, SingleValidStepIsStationary) {
  input::Window w = MakeWindow({StraightTrack({4, 5}, {8.0, 1.0}, Fields{false, false})});
  for (int i = 0; i < kPast - 1; ++i) w.tracks[0].steps[i].valid = false;
  ConstantVelocityPredictor cv;
  const auto out = PredictAll(cv, w);
  ASSERT_EQ(out.size(), 1u);
  for (const Point2& p : out[0].modes[0]) EXPECT_EQ(p, (Point2{4, 5}));
}

// ---- CTRV ----------------------------------------------------------------------

TEST(CtrvTest, FollowsACircleExactly) {
  // Left and right turns; the left one crosses heading +-pi in the past and
  // the right one in the future.
  const std::vector<Circle> circles = {{{100.0, -50.0}, 20.0, kPi + 0.3, 0.3},
                                       {{-7.0, 3.0}, 35.0, -kPi + 0.6, -0.25}};
  for (const Circle& c : circles) {
    for (bool given : {true, false}) {
      const input::Window w = MakeWindow({c.Track(Fields{given, given})});
      auto m = EstimateMotion(w.tracks[0], kPast, kDt);
      ASSERT_TRUE(m.ok()) << m.status();
      EXPECT_NEAR(m->yaw_rate, c.w, 1e-9) << "given " << given;
      EXPECT_NEAR(std::remainder(m->heading - c.h0, 2 * kPi), 0.0, 1e-9);
      CtrvPredictor ctrv;
      const auto out = PredictAll(ctrv, w);
      ASSERT_EQ(out.size(), 1u);
      ASSERT_EQ(out[0].modes.size(), 1u);
      ExpectFollowsTruth(out[0].modes[0], w, 1e-6);
    }
  }
}

TEST(CtrvTest, StraightTrackIsStraight) {
  for (bool given : {true, false}) {
    const input::Window w = MakeWindow({StraightTrack({1, 2}, {-6.0, 0.5}, Fields{given, given})});
    CtrvPredictor ctrv;
    const auto out = PredictAll(ctrv, w);
    ASSERT_EQ(out.size(), 1u);
    ExpectFollowsTruth(out[0].modes[0], w, 1e-9);
  }
}

TEST(CtrvTest, HeadingJitterAcrossPiIsNotATurn) {
  // Driving west; the reported heading flips between +pi - e and -pi + e.
  input::Window w = MakeWindow({StraightTrack({0, 0}, {-10.0, 0.0})});
  for (int i = 0; i < kPast; ++i) {
    w.tracks[0].steps[i].heading = (i % 2 == 0) ? kPi - 0.001 : -kPi + 0.001;
  }
  auto m = EstimateMotion(w.tracks[0], kPast, kDt);
  ASSERT_TRUE(m.ok());
  EXPECT_LT(std::abs(m->yaw_rate), 0.05);
  CtrvPredictor ctrv;
  const auto out = PredictAll(ctrv, w);
  ASSERT_EQ(out.size(), 1u);
  // Off the truth only by the 0.001 rad heading error.
  ExpectFollowsTruth(out[0].modes[0], w, 0.05);
}

TEST(CtrvTest, ReversingMovesBackwards) {
  // Heading east, moving west at 2 m/s.
  input::Window w = MakeWindow({StraightTrack({0, 0}, {-2.0, 0.0})});
  for (GridState& s : w.tracks[0].steps) s.heading = 0.0;
  CtrvPredictor ctrv;
  const auto out = PredictAll(ctrv, w);
  ASSERT_EQ(out.size(), 1u);
  ExpectFollowsTruth(out[0].modes[0], w, 1e-9);
}

// ---- Stationary actors ---------------------------------------------------------

TEST(BaselinesTest, StationaryTrackDoesNotMove) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-kPi, kPi);
  for (bool given : {true, false}) {
    input::Window w =
        MakeWindow({StraightTrack({3.0, 4.0}, {0.0, 0.0}, Fields{given, given})});
    // A parked car's heading field is noise; it must not spin CTRV.
    if (given) {
      for (GridState& s : w.tracks[0].steps) s.heading = jitter(rng);
    }
    for (const std::string& name : BaselineNames()) {
      // Its other modes set a stopped actor going (KinematicMultiModalTest).
      if (name == "kinematic_multimodal") continue;
      auto p = *MakeBaseline(name);
      const auto out = PredictAll(*p, w);
      ASSERT_EQ(out.size(), 1u);
      ASSERT_EQ(out[0].modes.size(), 1u) << name;
      for (const Point2& q : out[0].modes[0]) EXPECT_LE(Dist(q, {3.0, 4.0}), 1e-12) << name;
    }
  }
}

TEST(BaselinesTest, CrawlingActorHasNoYawRate) {
  // 0.2 m/s with a heading swinging 1 rad per step: stopped for CTRV.
  input::Window w = MakeWindow({StraightTrack({0, 0}, {0.2, 0.0})});
  for (int i = 0; i < kPast; ++i) w.tracks[0].steps[i].heading = (i % 2) ? 1.0 : 0.0;
  auto m = EstimateMotion(w.tracks[0], kPast, kDt);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->stationary);
  EXPECT_EQ(m->yaw_rate, 0.0);
}

// ---- Lane following on a hand-made forked road ---------------------------------

// Lanes: "a" (0,0)->(50,0) east; "b" (50,0)->(150,0) straight on; "c" a left
// turn of radius 20 about (50,20) from (50,0) to (70,20); "d" (70,20)->(70,120)
// north after the turn; "w" (150,6)->(0,6) westbound, 6 m beside the road.
constexpr double kTurnRadius = 20.0;
const Point2 kTurnCentre{50.0, 20.0};

mapdb::LaneGraph ForkedRoad() {
  mapdb::LaneGraph g;
  auto lane = [&](const char* id, mapdb::Polyline line) {
    mapdb::Lane l;
    l.source_id = id;
    l.centerline = std::move(line);
    l.attributes.lane_type = mapdb::LaneType::kVehicle;
    g.lanes.push_back(std::move(l));
  };
  auto straight = [](Point2 a, Point2 b) {
    mapdb::Polyline p;
    for (int i = 0; i <= 20; ++i) {
      const double u = i / 20.0;
      p.push_back({a.x + u * (b.x - a.x), a.y + u * (b.y - a.y)});
    }
    return p;
  };
  mapdb::Polyline arc;
  for (int i = 0; i <= 90; ++i) {
    const double a = -kPi / 2 + (kPi / 2) * i / 90.0;
    arc.push_back({kTurnCentre.x + kTurnRadius * std::cos(a), kTurnCentre.y + kTurnRadius * std::sin(a)});
  }
  lane("a", straight({0, 0}, {50, 0}));
  lane("b", straight({50, 0}, {150, 0}));
  lane("c", arc);
  lane("d", straight({70, 20}, {70, 120}));
  lane("w", straight({150, 6}, {0, 6}));
  g.lanes[2].attributes.turn = mapdb::TurnDirection::kLeft;
  using mapdb::LaneRelationType;
  g.relations = {{0, 1, LaneRelationType::kSuccessor, true, false},
                 {0, 2, LaneRelationType::kSuccessor, true, false},
                 {2, 3, LaneRelationType::kSuccessor, true, false}};
  g.frame.kind = "local";
  g.frame.description = "baselines test fork";
  return g;
}

// Distance to the analytic centreline of the straight-on branch (a + b) and of
// the left branch (a + c + d), and the arc length along each from (0, 0).
struct Branch {
  double distance;
  double s;
};
Branch OnStraight(Point2 p) {
  return {p.x <= 150 ? std::abs(p.y) : Dist(p, {150, 0}), std::clamp(p.x, 0.0, 150.0)};
}
Branch OnLeft(Point2 p) {
  if (p.x <= 50) return {std::abs(p.y), p.x};
  if (p.y >= 20) return {std::abs(p.x - 70), 50 + kTurnRadius * kPi / 2 + (p.y - 20)};
  const double ang = std::atan2(p.y - kTurnCentre.y, p.x - kTurnCentre.x) + kPi / 2;  // 0..pi/2
  return {std::abs(Dist(p, kTurnCentre) - kTurnRadius), 50 + kTurnRadius * ang};
}

class LaneFollowingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto dir = lanercnn::testing::MakeTempDir("baselines_test");
    auto store = mapdb::MapStore::Open((dir / "maps.db").string());
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
    mapdb::IngestRequest req;
    req.map_id = "fork";
    req.source_name = "fork";
    auto info = store_->Ingest(req, ForkedRoad());
    ASSERT_TRUE(info.ok()) << info.status();
  }
  std::unique_ptr<mapdb::MapStore> store_;
};

TEST_F(LaneFollowingTest, ReturnsBothBranchesOnTheirCentrelines) {
  const double speed = 10.0;
  const input::Window w = MakeWindow({StraightTrack({38.0, 0.0}, {speed, 0.0})}, "fork");
  LaneFollowingPredictor lf;
  const auto out = PredictAll(lf, w, store_.get(), 6);
  ASSERT_EQ(out.size(), 1u);
  ASSERT_EQ(out[0].modes.size(), 2u);
  int straight = -1, left = -1;
  for (int m = 0; m < 2; ++m) {
    const Point2 end = out[0].modes[m].back();
    if (OnStraight(end).distance < 0.05) straight = m;
    if (OnLeft(end).distance < 0.05) left = m;
  }
  ASSERT_NE(straight, -1);
  ASSERT_NE(left, -1);
  ASSERT_NE(straight, left);
  for (int k = 0; k < kFuture; ++k) {
    const double t = (k + 1) * kDt;
    const Branch bs = OnStraight(out[0].modes[straight][k]);
    const Branch bl = OnLeft(out[0].modes[left][k]);
    // The store resamples the arc into 1 m chords: 6 mm of sagitta at most.
    EXPECT_LE(bs.distance, 0.05) << k;
    EXPECT_LE(bl.distance, 0.05) << k;
    EXPECT_NEAR(bs.s - 38.0, speed * t, 0.02) << k;
    EXPECT_NEAR(bl.s - 38.0, speed * t, 0.02) << k;
  }
  // Both branches are equally plausible 12 m before the fork (the yaw term
  // looks 10 m ahead).
  EXPECT_NEAR(out[0].probabilities[0], 0.5, 1e-9);
}

TEST_F(LaneFollowingTest, LateralOffsetDecaysOntoTheCentreline) {
  const double offset = 0.8;
  const input::Window w = MakeWindow({StraightTrack({30.0, offset}, {10.0, 0.0})}, "fork");
  LaneFollowingPredictor lf;
  const auto out = PredictAll(lf, w, store_.get(), 6);
  ASSERT_EQ(out.size(), 1u);
  ASSERT_EQ(out[0].modes.size(), 2u);
  for (const Trajectory& mode : out[0].modes) {
    // First step keeps almost all of the offset (linear decay over 3 s).
    EXPECT_NEAR(mode.front().y, offset * (1.0 - 0.1 / 3.0), 1e-6);
    const Point2 end = mode.back();
    EXPECT_LE(std::min(OnStraight(end).distance, OnLeft(end).distance), 0.05);
  }
}

TEST_F(LaneFollowingTest, RanksTheBranchThatMatchesTheYawRate) {
  // 3 m before the fork, driving straight: the left branch would already be
  // turning, so straight on ranks first.
  const input::Window w = MakeWindow({StraightTrack({47.0, 0.0}, {10.0, 0.0})}, "fork");
  LaneFollowingPredictor lf;
  const auto out = PredictAll(lf, w, store_.get(), 6);
  ASSERT_EQ(out.size(), 1u);
  ASSERT_EQ(out[0].modes.size(), 2u);
  EXPECT_LE(OnStraight(out[0].modes[0].back()).distance, 0.05);
  EXPECT_GT(out[0].probabilities[0], out[0].probabilities[1]);
  // Already on the arc, turning at the arc's rate: the turn ranks first
  // (lane "b", 0.9 m away and 17 degrees off, is the second mode).
  const Circle c{kTurnCentre, kTurnRadius, 0.3, 8.0 / kTurnRadius};
  const input::Window on_arc = MakeWindow({c.Track({})}, "fork");
  const auto turning = PredictAll(lf, on_arc, store_.get(), 6);
  ASSERT_EQ(turning.size(), 1u);
  ASSERT_GE(turning[0].modes.size(), 1u);
  EXPECT_LE(OnLeft(turning[0].modes[0].back()).distance, 0.05);
  if (turning[0].modes.size() > 1) {
    EXPECT_GT(turning[0].probabilities[0], turning[0].probabilities[1]);
  }
}

TEST_F(LaneFollowingTest, KLimitsTheModes) {
  const input::Window w = MakeWindow({StraightTrack({40.0, 0.0}, {10.0, 0.0})}, "fork");
  LaneFollowingPredictor lf;
  const auto out = PredictAll(lf, w, store_.get(), 1);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].modes.size(), 1u);
  EXPECT_EQ(out[0].probabilities[0], 1.0);
}

TEST_F(LaneFollowingTest, FallsBackToConstantVelocity) {
  ConstantVelocityPredictor cv;
  LaneFollowingPredictor lf;
  struct Case {
    const char* what;
    input::Window window;
    bool with_store;
  };
  const std::vector<Case> cases = {
      {"no store", MakeWindow({StraightTrack({40.0, 0.0}, {10.0, 0.0})}, "fork"), false},
      {"no map id", MakeWindow({StraightTrack({40.0, 0.0}, {10.0, 0.0})}, ""), true},
      {"unknown map", MakeWindow({StraightTrack({40.0, 0.0}, {10.0, 0.0})}, "elsewhere"), true},
      {"off the map", MakeWindow({StraightTrack({40.0, -60.0}, {10.0, 0.0})}, "fork"), true},
      // Westbound on the eastbound lane; the westbound lane is 6 m away.
      {"wrong way", MakeWindow({StraightTrack({40.0, 0.0}, {-10.0, 0.0})}, "fork"), true},
  };
  for (const Case& c : cases) {
    const auto got = PredictAll(lf, c.window, c.with_store ? store_.get() : nullptr, 6);
    const auto want = PredictAll(cv, c.window, nullptr, 6);
    ASSERT_EQ(got.size(), 1u) << c.what;
    ASSERT_EQ(got[0].modes.size(), 1u) << c.what;
    EXPECT_EQ(got[0].modes[0], want[0].modes[0]) << c.what;
  }
}

// ---- Past only -------------------------------------------------------------

TEST_F(LaneFollowingTest, OutputsIgnoreTheFuture) {
  std::vector<input::WindowTrack> tracks = {
      StraightTrack({40.0, 0.3}, {10.0, 0.0}),
      Circle{kTurnCentre, kTurnRadius, 0.3, 8.0 / kTurnRadius}.Track({}),
      Circle{{5, 5}, 30.0, 2.0, -0.2}.Track({false, false}),
      StraightTrack({3.0, 1.0}, {0.0, 0.0})};
  tracks[3].id = "parked";
  const input::Window w = MakeWindow(tracks, "fork");
  input::Window scrambled = w;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1000, 1000);
  for (input::WindowTrack& t : scrambled.tracks) {
    for (size_t i = kPast; i < t.steps.size(); ++i) {
      t.steps[i] = {true, u(rng), u(rng), u(rng), u(rng), u(rng)};
    }
  }
  const input::Window past_only = PastOnly(w);
  for (const std::string& name : BaselineNames()) {
    auto p = *MakeBaseline(name);
    const auto a = PredictAll(*p, w, store_.get());
    const auto b = PredictAll(*p, scrambled, store_.get());
    const auto c = PredictAll(*p, past_only, store_.get());
    ASSERT_EQ(a.size(), 4u);
    ASSERT_EQ(b.size(), 4u);
    ASSERT_EQ(c.size(), 4u);
    for (size_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ(a[i].modes, b[i].modes) << name << " target " << i;
      EXPECT_EQ(a[i].probabilities, b[i].probabilities) << name << " target " << i;
      EXPECT_EQ(a[i].modes, c[i].modes) << name << " target " << i;
      EXPECT_EQ(a[i].probabilities, c[i].probabilities) << name << " target " << i;
    }
  }
}

// ---- Real data -------------------------------------------------------------

struct Errors {
  double min_ade = 0.0;
  double min_fde = 0.0;
  double brier_min_fde = 0.0;  // min_fde + (1 - p_best)^2, p over the first k modes.
};

// Argoverse's minADE/minFDE over the first k modes: the best mode by final
// error, and its average error.
Errors MinErrors(const MultiModalPrediction& p, const Trajectory& gt, size_t k) {
  Errors best{0.0, std::numeric_limits<double>::infinity(), 0.0};
  const size_t used = std::min(k, p.modes.size());
  double total = 0.0;
  for (size_t m = 0; m < used; ++m) total += p.probabilities[m];
  for (size_t m = 0; m < used; ++m) {
    const double fde = Dist(p.modes[m].back(), gt.back());
    if (fde < best.min_fde) {
      double ade = 0.0;
      for (size_t t = 0; t < gt.size(); ++t) ade += Dist(p.modes[m][t], gt[t]);
      const double q = 1.0 - p.probabilities[m] / total;
      best = {ade / static_cast<double>(gt.size()), fde, fde + q * q};
    }
  }
  return best;
}

// ---- Multi-modal kinematic -------------------------------------------------------

// A table whose sets tell the types apart: pedestrians turn left, cyclists
// right, everyone else stops; each with constant velocity second.
constexpr model::KinematicMode kLeft[] = {{kPi / 2, 1.0, 0.0, 0.7}, {0.0, 1.0, 0.0, 0.3}};
constexpr model::KinematicMode kRight[] = {{-kPi / 2, 1.0, 0.0, 0.6}, {0.0, 1.0, 0.0, 0.4}};
constexpr model::KinematicMode kStop[] = {{0.0, 0.0, 0.0, 0.9}, {0.0, 1.0, 0.0, 0.1}};
const model::KinematicModeTable kByType{{kLeft, kStop}, {kRight, kStop}, {kStop, kStop}};

TEST(KinematicMultiModalTest, EachTypeGetsItsOwnModesBestFirst) {
  input::WindowTrack ped = StraightTrack({0, 0}, {1.0, 0.0});
  ped.type = input::ActorType::kPedestrian;
  input::WindowTrack bike = StraightTrack({10, 0}, {4.0, 0.0});
  bike.type = input::ActorType::kCyclist;
  input::WindowTrack car = StraightTrack({20, 0}, {8.0, 0.0});  // A vehicle: "other".
  const input::Window w = MakeWindow({ped, bike, car});
  KinematicMultiModalPredictor p({}, kByType);
  const auto out = PredictAll(p, w);
  ASSERT_EQ(out.size(), 3u);
  for (const MultiModalPrediction& m : out) {
    ASSERT_EQ(m.modes.size(), 2u);
    EXPECT_GT(m.probabilities[0], m.probabilities[1]);
  }
  EXPECT_DOUBLE_EQ(out[0].probabilities[0], 0.7);
  EXPECT_NEAR(out[0].modes[0].back().x, 0.0, 1e-12);  // 3 s north at 1 m/s.
  EXPECT_NEAR(out[0].modes[0].back().y, 3.0, 1e-12);
  EXPECT_NEAR(out[1].modes[0].back().y, -12.0, 1e-12);  // 3 s south at 4 m/s.
  for (const Point2& q : out[2].modes[0]) EXPECT_EQ(q, (Point2{20, 0}));
  // The constant-velocity mode is constant velocity's forecast, bit for bit.
  ConstantVelocityPredictor cv;
  const auto cv_out = PredictAll(cv, w);
  for (size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i].modes[1], cv_out[i].modes[0]) << i;
  // K = 1: the likeliest mode alone, with probability 1.
  const auto one = PredictAll(p, w, nullptr, 1);
  ASSERT_EQ(one[0].modes.size(), 1u);
  EXPECT_EQ(one[0].probabilities[0], 1.0);
  EXPECT_EQ(one[0].modes[0], out[0].modes[0]);
}

TEST(KinematicMultiModalTest, FittedModesGiveSixDistinctFuturesWithConstantVelocityFirst) {
  // The fitted sets' likeliest mode is constant velocity (the fit found it
  // best most often for every type), so K = 1 is constant velocity's forecast.
  for (input::ActorType type : {input::ActorType::kPedestrian, input::ActorType::kCyclist}) {
    for (Point2 v : {Point2{1.3, 0.4}, Point2{0.2, 0.1}}) {  // Walking; standing.
      input::WindowTrack t = StraightTrack({2, 3}, v);
      t.type = type;
      const input::Window w = MakeWindow({t});
      KinematicMultiModalPredictor p;
      ConstantVelocityPredictor cv;
      const auto out = PredictAll(p, w);
      const auto cv_out = PredictAll(cv, w);
      ASSERT_EQ(out.size(), 1u);
      ASSERT_EQ(out[0].modes.size(), 6u);
      EXPECT_EQ(out[0].modes[0], cv_out[0].modes[0]);
      for (size_t a = 0; a < 6; ++a) {
        if (a > 0) {
          EXPECT_LE(out[0].probabilities[a], out[0].probabilities[a - 1]);
        }
        for (size_t b = a + 1; b < 6; ++b) EXPECT_NE(out[0].modes[a], out[0].modes[b]) << a << b;
      }
    }
  }
}

TEST(KinematicMultiModalTest, AWalkerVeeringOffItsHeadingIsCloserThanConstantVelocity) {
  // At 1.4 m/s, the future turned 15 degrees left of the past: a fitted mode
  // turns that way, so the best of six lands nearer than constant velocity.
  const double turn = 15.0 * kPi / 180.0;
  input::WindowTrack t = MakeTrack(
      "veer",
      [&](double time) {
        return time <= 0 ? Point2{1.4 * time, 0.0}
                         : Point2{1.4 * time * std::cos(turn), 1.4 * time * std::sin(turn)};
      },
      [&](double time) {
        return time <= 0 ? Point2{1.4, 0.0} : Point2{1.4 * std::cos(turn), 1.4 * std::sin(turn)};
      },
      [&](double time) { return time <= 0 ? 0.0 : turn; }, Fields{});
  t.type = input::ActorType::kPedestrian;
  const input::Window w = MakeWindow({t});
  KinematicMultiModalPredictor p;
  ConstantVelocityPredictor cv;
  Trajectory gt;
  for (int k = 0; k < kFuture; ++k) gt.push_back(Truth(w, k));
  const double fde6 = MinErrors(PredictAll(p, w)[0], gt, 6).min_fde;
  const double fde_cv = MinErrors(PredictAll(cv, w)[0], gt, 1).min_fde;
  EXPECT_NEAR(fde_cv, 2.0 * 4.2 * std::sin(turn / 2), 1e-9);
  EXPECT_LT(fde6, 0.5 * fde_cv);
}

class InteractionBaselinesTest : public ::testing::Test {
 protected:
  static constexpr const char* kMap = "DR_USA_Intersection_MA";

  void SetUp() override {
    const auto data = lanercnn::testing::DataDir() / "interaction";
    const auto osm = data / "maps" / (std::string(kMap) + ".osm");
    const auto track_dir = data / "recorded_trackfiles" / kMap;
    if (!std::filesystem::exists(osm) || !std::filesystem::exists(track_dir)) {
      GTEST_SKIP() << "real data not present: " << osm << " / " << track_dir
                   << " (set LANERCNN_DATA to a folder laid out like shared/data)";
    }
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(track_dir)) {
      if (e.path().filename().string().starts_with("vehicle_tracks_")) files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    ASSERT_FALSE(files.empty());

    auto bytes = mapdb::ReadFile(osm.string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    auto graph = mapdb::ImportMap(*bytes, osm.filename().string(), mapdb::MapFormat::kLanelet2Osm,
                                  {});
    ASSERT_TRUE(graph.ok()) << graph.status();
    const auto dir = lanercnn::testing::MakeTempDir("baselines_interaction");
    auto store = mapdb::MapStore::Open((dir / "maps.db").string());
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
    mapdb::IngestRequest req;
    req.map_id = kMap;
    req.format = mapdb::MapFormat::kLanelet2Osm;
    req.source_name = osm.filename().string();
    auto info = store_->Ingest(req, *graph);
    ASSERT_TRUE(info.ok()) << info.status();

    files_ = std::move(files);
  }

  // Windows (2 s past, 3 s future, a present every 1 s) of the first
  // `num_files` recordings, thinned evenly to about `max_targets` targets so
  // the sample spans each recording rather than its first minute.
  void LoadWindows(size_t num_files, size_t max_targets) {
    std::vector<input::Window> all;
    size_t all_targets = 0;
    for (size_t f = 0; f < std::min(num_files, files_.size()); ++f) {
      const std::string track_file = files_[f].string();
      auto tracks = mapdb::ReadFile(track_file);
      ASSERT_TRUE(tracks.ok()) << tracks.status();
      auto read = scenes::ReadInteractionTracks(*tracks, track_file, kMap);
      ASSERT_TRUE(read.ok()) << read.status();
      for (input::Window& w : scenes::MakeWindows(read->scene, scenes::WindowOptions{})) {
        all_targets += w.target_indices.size();
        all.push_back(std::move(w));
      }
    }
    const size_t every = std::max<size_t>(1, all_targets / max_targets);
    size_t targets = 0;
    windows_.clear();
    for (size_t i = 0; i < all.size(); i += every) {
      targets += all[i].target_indices.size();
      windows_.push_back(std::move(all[i]));
    }
    std::printf("INTERACTION %s: %zu recording(s) from %s, every %zu-th of %zu windows: "
                "%zu windows, %zu targets\n",
                kMap, std::min(num_files, files_.size()),
                files_.front().filename().string().c_str(), every, all.size(), windows_.size(),
                targets);
  }

  // Means over targets of minADE/minFDE at K = 1 and K = 6, and MR6 (2 m).
  struct Means {
    double ade1 = 0, fde1 = 0, ade6 = 0, fde6 = 0, mr6 = 0, brier6 = 0;
    size_t targets = 0;
    double modes = 0;  // Mean modes returned.
  };
  Means Evaluate(Predictor& p) {
    Means m;
    for (const input::Window& w : windows_) {
      mapdb::StoreRegionSource regions(*store_);
      PredictionContext ctx;
      ctx.regions = &regions;
      ctx.num_modes = 6;
      auto out = p.Predict(PastOnly(w), ctx);
      EXPECT_TRUE(out.ok()) << out.status();
      if (!out.ok()) continue;
      for (size_t i = 0; i < w.target_indices.size(); ++i) {
        const MultiModalPrediction& pred = (*out)[i];
        EXPECT_TRUE(ValidatePrediction(pred, static_cast<size_t>(w.future_steps)).ok());
        Trajectory gt;
        for (int k = 0; k < w.future_steps; ++k) gt.push_back(Truth(w, k, static_cast<int>(i)));
        const Errors e1 = MinErrors(pred, gt, 1);
        const Errors e6 = MinErrors(pred, gt, 6);
        m.ade1 += e1.min_ade;
        m.fde1 += e1.min_fde;
        m.ade6 += e6.min_ade;
        m.fde6 += e6.min_fde;
        m.mr6 += e6.min_fde > 2.0 ? 1.0 : 0.0;
        m.brier6 += e6.brier_min_fde;
        m.modes += static_cast<double>(pred.modes.size());
        ++m.targets;
      }
    }
    const double n = std::max<double>(1.0, static_cast<double>(m.targets));
    m.ade1 /= n;
    m.fde1 /= n;
    m.ade6 /= n;
    m.fde6 /= n;
    m.mr6 /= n;
    m.brier6 /= n;
    m.modes /= n;
    return m;
  }
  static void Print(const std::string& name, const Means& m) {
    std::printf("  %-38s targets %4zu  minADE1 %6.3f  minFDE1 %6.3f  minADE6 %6.3f  "
                "minFDE6 %6.3f  MR6 %5.3f  brier-minFDE6 %6.3f  modes %4.2f\n",
                name.c_str(), m.targets, m.ade1, m.fde1, m.ade6, m.fde6, m.mr6, m.brier6, m.modes);
  }

  void RunLaneFollowingSweep() {
    std::printf("Lane following:\n");
    auto run = [&](const std::string& what, auto change) {
      LaneFollowingOptions o;
      change(o);
      LaneFollowingPredictor lf(o);
      Print(what, Evaluate(lf));
    };
    run("defaults", [](LaneFollowingOptions&) {});
    for (double d : {1.0, 2.0}) {
      run("offset decay " + std::to_string(d).substr(0, 3) + " s",
          [d](LaneFollowingOptions& o) { o.offset_decay_s = d; });
    }
    run("offset kept (decay 1e9 s)", [](LaneFollowingOptions& o) { o.offset_decay_s = 1e9; });
    for (double tau : {0.5, 1.0, 2.0}) {
      run("lateral velocity tau " + std::to_string(tau).substr(0, 3),
          [tau](LaneFollowingOptions& o) { o.lateral_velocity_tau_s = tau; });
      run("offset kept + lateral velocity tau " + std::to_string(tau).substr(0, 3),
          [tau](LaneFollowingOptions& o) {
            o.offset_decay_s = 1e9;
            o.lateral_velocity_tau_s = tau;
          });
    }
    for (double d : {6.0, 9.0}) {
      run("offset decay " + std::to_string(d).substr(0, 3) + " s",
          [d](LaneFollowingOptions& o) { o.offset_decay_s = d; });
    }
    for (double dist : {2.0, 3.0, 4.0}) {
      run("max start distance " + std::to_string(dist).substr(0, 3),
          [dist](LaneFollowingOptions& o) { o.max_start_distance_m = dist; });
    }
    run("no past term", [](LaneFollowingOptions& o) { o.past_weight = 0.0; });
    run("no yaw term", [](LaneFollowingOptions& o) { o.yaw_weight = 0.0; });
    run("no heading term", [](LaneFollowingOptions& o) { o.heading_weight = 0.0; });
    run("past weight 3", [](LaneFollowingOptions& o) { o.past_weight = 3.0; });
    run("yaw weight 5", [](LaneFollowingOptions& o) { o.yaw_weight = 5.0; });
    run("dedupe 1 m", [](LaneFollowingOptions& o) { o.duplicate_end_distance_m = 1.0; });
    run("dedupe 3 m", [](LaneFollowingOptions& o) { o.duplicate_end_distance_m = 3.0; });
    run("start candidates 32", [](LaneFollowingOptions& o) { o.start_candidates = 32; });
    for (double temp : {0.25, 0.5, 2.0, 4.0}) {
      run("temperature " + std::to_string(temp).substr(0, 4),
          [temp](LaneFollowingOptions& o) { o.temperature = temp; });
    }
  }

  std::unique_ptr<mapdb::MapStore> store_;
  std::vector<std::filesystem::path> files_;
  std::vector<input::Window> windows_;
};

TEST_F(InteractionBaselinesTest, LaneFollowingBeatsConstantVelocity) {
  LoadWindows(1, 500);
  ASSERT_FALSE(windows_.empty());
  ConstantVelocityPredictor cv;
  CtrvPredictor ctrv;
  LaneFollowingPredictor lf;
  const Means m_cv = Evaluate(cv);
  const Means m_ctrv = Evaluate(ctrv);
  const Means m_lf = Evaluate(lf);
  Print("constant_velocity", m_cv);
  Print("ctrv", m_ctrv);
  Print("lane_following", m_lf);
  EXPECT_GE(m_cv.targets, 200u);
  EXPECT_LT(m_lf.fde6, m_cv.fde6);
  EXPECT_GT(m_lf.modes, 1.0);  // It did find lanes, not only fall back.
}

// Argoverse 1: the 46 shared sequences on the two city maps (centrelines
// only; the importer infers successors). Sequences are 5 s: one window each.
class Argoverse1BaselinesTest : public InteractionBaselinesTest {
 protected:
  void SetUp() override {
    const auto data = lanercnn::testing::DataDir() / "argoverse1";
    if (!std::filesystem::exists(data / "forecasting") ||
        !std::filesystem::exists(data / "map_centerlines")) {
      GTEST_SKIP() << "real data not present: " << data;
    }
    const auto dir = lanercnn::testing::MakeTempDir("baselines_argoverse1");
    auto store = mapdb::MapStore::Open((dir / "maps.db").string());
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
    for (const auto& e : std::filesystem::directory_iterator(data / "map_centerlines")) {
      auto bytes = mapdb::ReadFile(e.path().string());
      ASSERT_TRUE(bytes.ok()) << bytes.status();
      auto graph = mapdb::ImportMap(*bytes, e.path().filename().string(),
                                    mapdb::MapFormat::kArgoverse1Csv, {});
      ASSERT_TRUE(graph.ok()) << graph.status();
      mapdb::IngestRequest req;
      req.map_id = mapdb::FileStem(e.path().string());
      req.format = mapdb::MapFormat::kArgoverse1Csv;
      req.source_name = e.path().filename().string();
      auto info = store_->Ingest(req, *graph);
      ASSERT_TRUE(info.ok()) << info.status();
    }
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(data / "forecasting")) {
      files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    size_t targets = 0;
    for (const auto& f : files) {
      auto bytes = mapdb::ReadFile(f.string());
      ASSERT_TRUE(bytes.ok()) << bytes.status();
      auto read = scenes::ReadArgoverse1Csv(*bytes, f.string());
      ASSERT_TRUE(read.ok()) << read.status();
      for (input::Window& w : scenes::MakeWindows(read->scene, scenes::WindowOptions{})) {
        targets += w.target_indices.size();
        windows_.push_back(std::move(w));
      }
    }
    std::printf("Argoverse 1: %zu sequences, %zu windows, %zu targets\n", files.size(),
                windows_.size(), targets);
  }
};

TEST_F(Argoverse1BaselinesTest, LaneFollowingBeatsConstantVelocity) {
  ASSERT_FALSE(windows_.empty());
  ConstantVelocityPredictor cv;
  CtrvPredictor ctrv;
  LaneFollowingPredictor lf;
  const Means m_cv = Evaluate(cv);
  const Means m_ctrv = Evaluate(ctrv);
  const Means m_lf = Evaluate(lf);
  Print("constant_velocity", m_cv);
  Print("ctrv", m_ctrv);
  Print("lane_following", m_lf);
  EXPECT_GE(m_cv.targets, 200u);
  EXPECT_LT(m_lf.fde6, m_cv.fde6);
  EXPECT_GT(m_lf.modes, 1.0);
}

// Not run by default (see DISABLED_ParameterComparison below).
TEST_F(Argoverse1BaselinesTest, DISABLED_ParameterComparison) {
  ASSERT_FALSE(windows_.empty());
  for (int fit : {2, 3, 5, 7, 10}) {
    MotionEstimateOptions o;
    o.velocity_fit_steps = fit;
    ConstantVelocityPredictor cv(o);
    Print("cv fit " + std::to_string(fit), Evaluate(cv));
    for (int yaw : {3, 5, 10, 15}) {
      o.yaw_fit_blocks = yaw;
      CtrvPredictor ctrv(o);
      Print("ctrv fit " + std::to_string(fit) + " blocks " + std::to_string(yaw), Evaluate(ctrv));
    }
  }
  RunLaneFollowingSweep();
}

// Not run by default: the measurements behind the defaults in baselines.h
// (docs/evaluation.md, "Baselines"). Run with --gtest_also_run_disabled_tests.
TEST_F(InteractionBaselinesTest, DISABLED_ParameterComparison) {
  LoadWindows(4, 4000);
  ASSERT_FALSE(windows_.empty());
  std::printf("Velocity estimate (constant velocity):\n");
  {
    ConstantVelocityPredictor given;
    Print("given vx/vy", Evaluate(given));
    for (int fit : {2, 3, 5, 10}) {
      MotionEstimateOptions o;
      o.use_given_velocity = false;
      o.velocity_fit_steps = fit;
      ConstantVelocityPredictor cv(o);
      Print("positions, fit " + std::to_string(fit), Evaluate(cv));
    }
  }
  std::printf("CTRV:\n");
  for (bool given : {true, false}) {
    for (int yaw_steps : {3, 5, 10}) {
      for (double max_yaw : {0.5, 1.0}) {
        MotionEstimateOptions o;
        o.use_given_velocity = given;
        o.use_given_heading = given;
        o.yaw_fit_steps = yaw_steps;
        o.yaw_fit_blocks = yaw_steps;
        o.max_yaw_rate = max_yaw;
        CtrvPredictor ctrv(o);
        Print(std::string(given ? "given" : "positions") + ", yaw " + std::to_string(yaw_steps) +
                  ", max " + std::to_string(max_yaw).substr(0, 3),
              Evaluate(ctrv));
      }
    }
  }
  RunLaneFollowingSweep();
}

// SinD's val split through the harness, every fully observed actor a target:
// the fitted modes beat constant velocity at K = 6 for pedestrians and
// cyclists, and are constant velocity at K = 1.
TEST(KinematicMultiModalTest, BeatsConstantVelocityAtSixOnSindVal) {
  LANERCNN_REQUIRE_DATA("commonroad_sind");
  EvaluationOptions o;
  o.data_dir = lanercnn::testing::DataDir();
  o.sources = {scenes::Source::kCommonRoadSind};
  o.split = scenes::Split::kVal;
  o.windows.targets = scenes::TargetRule::kAllFullyObserved;
  ConstantVelocityPredictor cv;
  KinematicMultiModalPredictor km;
  auto a = Evaluate(cv, o);
  auto b = Evaluate(km, o);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  auto row = [](const EvaluationResult& r, const std::string& type) {
    for (const MetricsRow& row : r.by_actor_type.Rows()) {
      if (row.name == type) return row;
    }
    return MetricsRow{};
  };
  for (const std::string type : {"pedestrian", "cyclist"}) {
    const MetricsRow c = row(*a, type), k = row(*b, type);
    ASSERT_GE(c.targets, 1000u) << type;
    ASSERT_EQ(k.targets, c.targets);
    ASSERT_EQ(c.by_k.size(), 2u);
    ASSERT_EQ(k.by_k.size(), 2u);
    std::printf("%s, %zu targets: minFDE6 %.3f (constant velocity %.3f), MR6 %.3f (%.3f)\n",
                type.c_str(), c.targets, k.by_k[1].min_fde, c.by_k[1].min_fde,
                k.by_k[1].miss_rate, c.by_k[1].miss_rate);
    EXPECT_LT(k.by_k[1].min_fde, 0.8 * c.by_k[1].min_fde) << type;
    EXPECT_LE(k.by_k[1].miss_rate, c.by_k[1].miss_rate) << type;
    EXPECT_DOUBLE_EQ(k.by_k[0].min_fde, c.by_k[0].min_fde) << type;
  }
}

}  // namespace
}  // namespace lanercnn::eval
