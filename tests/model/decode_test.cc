#include "lanercnn/model/decode.h"

#include <cmath>
#include <numbers>

#include "gtest/gtest.h"
#include "model/model_test_scene.h"

namespace lanercnn::model {
namespace {

struct Fixture {
  std::unique_ptr<mapdb::MapStore> store;
  std::unique_ptr<mapdb::RegionGraph> region;
  input::Window window;
  SceneInput input;
  NetworkOutput output;
};

// "east" alone, with hand-set heads: every node logit -10 except chosen ones,
// zero residuals (goal = node centre, goal heading = node heading).
Fixture Make(const char* name, const ModelConfig& config = {}) {
  Fixture f;
  f.store = lanercnn::testing::StoreWithMovedMap({}, name);
  f.window = lanercnn::testing::MovedScene({});
  const std::vector<int32_t> tracks = {0, 3};
  auto region = f.store->LoadRegion("m", SceneRegion(f.window, tracks, config));
  EXPECT_TRUE(region.ok());
  f.region = std::make_unique<mapdb::RegionGraph>(std::move(*region));
  auto input = EncodeScene(*f.region, f.window, tracks, config);
  EXPECT_TRUE(input.ok());
  f.input = std::move(*input);
  const int n = f.input.num_nodes();
  f.output.node_features = RowMatrix::Zero(n, config.channels);
  f.output.goal_logits = Eigen::VectorXf::Constant(n, -10.f);
  f.output.goal_residuals = RowMatrix::Zero(n, 4);
  f.output.goal_residuals.col(3).setOnes();  // cos = 1: the node's heading.
  return f;
}

// The local node of actor 0 whose centre (actor frame) is nearest to (x, y).
int32_t NodeNear(const Fixture& f, double x, double y) {
  int32_t best = 0;
  double best_d = INFINITY;
  for (int32_t k = 0; k < f.input.actors[0].num_nodes; ++k) {
    const PoolVector& g = f.input.node_geometry[k];
    const double d = std::hypot(g.x - x, g.y - y);
    if (d < best_d) best_d = d, best = k;
  }
  return best;
}

TEST(DecodeTest, GoalResidualsAreInTheNodeFrame) {
  Fixture f = Make("decode_goal");
  const int32_t k = NodeNear(f, 8.0, 3.3);  // On lane c, heading east like the actor.
  f.output.goal_residuals.row(k) << 1.0f, 0.5f, std::sin(0.2f), std::cos(0.2f);
  const Goal g = GoalOfNode(f.input, 0, k, f.output);
  const PoolVector& node = f.input.node_geometry[k];
  EXPECT_NEAR(g.position.x(), node.x + std::cos(node.heading) - 0.5 * std::sin(node.heading), 1e-6);
  EXPECT_NEAR(g.position.y(), node.y + std::sin(node.heading) + 0.5 * std::cos(node.heading), 1e-6);
  EXPECT_NEAR(g.heading, node.heading + 0.2, 1e-6);
}

TEST(DecodeTest, DropsTheLowerScoredOfTwoCloseGoalsAndFillsFromTheDropped) {
  Fixture f = Make("decode_dedup");
  const int32_t a = NodeNear(f, 10.0, -0.2), b = NodeNear(f, 11.0, -0.2), c = NodeNear(f, 14.0, 3.3);
  f.output.goal_logits[a] = 3.f;
  f.output.goal_logits[b] = 2.f;  // 1 m from a: dropped while others remain.
  f.output.goal_logits[c] = 1.f;
  const std::vector<Goal> two = SelectGoals(f.input, 0, f.output, 2, GoalSelection{.dedup_m = 2.0});
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].node, a);
  EXPECT_EQ(two[1].node, c);
  // Without de-duplication the top two are a and b.
  const std::vector<Goal> plain =
      SelectGoals(f.input, 0, f.output, 2, GoalSelection{.dedup_m = 0.0});
  EXPECT_EQ(plain[1].node, b);
  // Asking for every node: all are returned, best first, none twice.
  const std::vector<Goal> all =
      SelectGoals(f.input, 0, f.output, 10000, GoalSelection{.dedup_m = 2.0});
  EXPECT_EQ(static_cast<int32_t>(all.size()), f.input.actors[0].num_nodes);
  for (size_t i = 1; i < all.size(); ++i) EXPECT_GE(all[i - 1].logit, all[i].logit);
}

// Sets node `k`'s residual so that its goal lies at `p` (actor frame) with
// heading `heading`.
void PlaceGoal(Fixture& f, int32_t k, const Vec2& p, double heading = 0.0) {
  const PoolVector& node = f.input.node_geometry[k];
  const double c = std::cos(node.heading), s = std::sin(node.heading);
  const Vec2 d = p - Vec2(node.x, node.y);
  const double dh = heading - node.heading;
  f.output.goal_residuals.row(k) << static_cast<float>(c * d.x() + s * d.y()),
      static_cast<float>(-s * d.x() + c * d.y()), static_cast<float>(std::sin(dh)),
      static_cast<float>(std::cos(dh));
}

TEST(DecodeTest, HeadingFrameNmsKeepsALateralAlternativeAndDropsAnAlongPathNeighbour) {
  Fixture f = Make("decode_nms_frame");
  const int32_t a = NodeNear(f, 10.0, -0.2), b = NodeNear(f, 12.0, -0.2),
                c = NodeNear(f, 11.0, -0.2);
  f.output.goal_logits[a] = 3.f;
  f.output.goal_logits[b] = 2.f;
  f.output.goal_logits[c] = 1.f;
  PlaceGoal(f, a, Vec2(10.0, 0.0));
  PlaceGoal(f, b, Vec2(12.5, 0.0));  // 2.5 m ahead of a, on its path.
  PlaceGoal(f, c, Vec2(10.0, 1.5));  // 1.5 m beside a: another path.
  // Isotropic 2 m: b stays (2.5 m), c goes (1.5 m).
  const std::vector<Goal> iso = SelectGoals(f.input, 0, f.output, 2, GoalSelection{.dedup_m = 2.0});
  ASSERT_EQ(iso.size(), 2u);
  EXPECT_EQ(iso[1].node, b);
  // Across 1 m, along 3 m: b is inside the ellipse along a's heading, c
  // outside it across.
  const GoalSelection frame{.across_m = 1.0, .along_m = 3.0, .along_fast_m = 3.0};
  const std::vector<Goal> two = SelectGoals(f.input, 0, f.output, 2, frame);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].node, a);
  EXPECT_EQ(two[1].node, c);
  // The ellipse turns with the accepted goal: a facing north (across is
  // then x) keeps b, 2.5 m across it, and drops c, 1.5 m along it.
  PlaceGoal(f, a, Vec2(10.0, 0.0), std::numbers::pi / 2);
  const std::vector<Goal> turned = SelectGoals(f.input, 0, f.output, 2, frame);
  ASSERT_EQ(turned.size(), 2u);
  EXPECT_EQ(turned[1].node, b);
}

TEST(DecodeTest, AlongRadiusFollowsTheInteractionThresholdsShape) {
  const GoalSelection s{.across_m = 1.0, .along_m = 1.0, .along_fast_m = 3.0};
  EXPECT_EQ(s.AlongRadius(0.0), 1.0);
  EXPECT_EQ(s.AlongRadius(1.4), 1.0);
  EXPECT_DOUBLE_EQ(s.AlongRadius(6.2), 2.0);  // Half way from 1.4 to 11 m/s.
  EXPECT_EQ(s.AlongRadius(11.0), 3.0);
  EXPECT_EQ(s.AlongRadius(30.0), 3.0);
  // The same pair of goals 1.5 m apart along the path: kept apart at a
  // crawl, one hypothesis at 11 m/s.
  Goal first, second;
  second.position = Vec2(1.5, 0.0);
  EXPECT_FALSE(s.Suppresses(first, second, s.AlongRadius(1.0)));
  EXPECT_TRUE(s.Suppresses(first, second, s.AlongRadius(11.0)));
  // Isotropic when across_m is 0: the distance against dedup_m only.
  const GoalSelection iso{.dedup_m = 2.0};
  EXPECT_TRUE(iso.Suppresses(first, second, 100.0));
  second.position = Vec2(0.0, 2.0);
  EXPECT_FALSE(iso.Suppresses(first, second, 100.0));
}

TEST(DecodeTest, StayRuleReplacesGoalsAtThePresentOfASlowActor) {
  Fixture f = Make("decode_stay");
  const int32_t near1 = NodeNear(f, 1.0, -0.2), near2 = NodeNear(f, 2.0, -0.2),
                ahead = NodeNear(f, 10.0, -0.2), left = NodeNear(f, 12.0, 3.3);
  f.output.goal_logits[near1] = 1.f;
  f.output.goal_logits[ahead] = 2.f;
  f.output.goal_logits[near2] = 0.5f;
  f.output.goal_logits[left] = 0.f;
  PlaceGoal(f, near1, Vec2(0.6, 0.0));
  PlaceGoal(f, near2, Vec2(-0.3, 0.4));
  // A 0.5 m NMS keeps both near goals among the three selected (only selected
  // goals are replaced).
  const GoalSelection stay{.dedup_m = 0.5, .stay_speed_mps = 0.5, .stay_radius_m = 1.0};
  const auto sigmoid = [](float x) { return 1.0 / (1.0 + std::exp(-static_cast<double>(x))); };

  f.input.actors[0].speed_mps = 0.2;
  const std::vector<Goal> slow = SelectGoals(f.input, 0, f.output, 3, stay);
  ASSERT_EQ(slow.size(), 3u);
  // near1 and near2 (both within 1 m of the present) become one stay goal at
  // the present with their summed score, first; the freed slot goes to the
  // next goal.
  EXPECT_TRUE(slow[0].stay);
  EXPECT_EQ(slow[0].node, -1);
  EXPECT_EQ(slow[0].position, Vec2(0, 0));
  EXPECT_NEAR(slow[0].score, sigmoid(1.f) + sigmoid(0.5f), 1e-6);
  EXPECT_EQ(slow[1].node, ahead);
  EXPECT_EQ(slow[2].node, left);

  // Only one goal near the present, and not the top one: the stay goal
  // takes its score and is still first.
  f.output.goal_logits[near2] = -10.f;
  const std::vector<Goal> one = SelectGoals(f.input, 0, f.output, 3, stay);
  ASSERT_EQ(one.size(), 3u);
  EXPECT_TRUE(one[0].stay);
  EXPECT_NEAR(one[0].score, sigmoid(1.f), 1e-6);
  EXPECT_EQ(one[1].node, ahead);
  // A goal within the radius that the first selection did not take (0.5 m
  // NMS: near2 0.45 m from near1) is replaced too, not selected again.
  f.output.goal_logits[near2] = 0.5f;
  PlaceGoal(f, near2, Vec2(0.2, 0.2));
  for (const Goal& g : SelectGoals(f.input, 0, f.output, 3, stay)) EXPECT_NE(g.node, near2);

  // At or above stay_speed_mps, or with the rule off, the goals are the
  // network's.
  f.input.actors[0].speed_mps = 0.5;
  for (const Goal& g : SelectGoals(f.input, 0, f.output, 3, stay)) EXPECT_FALSE(g.stay);
  f.input.actors[0].speed_mps = 0.2;
  for (const Goal& g : SelectGoals(f.input, 0, f.output, 3, GoalSelection{.dedup_m = 2.0})) {
    EXPECT_FALSE(g.stay);
  }
  // No selected goal near the present: no stay goal.
  f.output.goal_logits[near1] = f.output.goal_logits[near2] = -10.f;
  for (const Goal& g : SelectGoals(f.input, 0, f.output, 3, stay)) EXPECT_FALSE(g.stay);
}

TEST(DecodeTest, AStayModeStaysAtThePresentPosition) {
  ModelConfig config;
  config.use_refinement = false;
  config.stay_speed_mps = 0.5;
  Fixture f = Make("decode_stay_mode", config);
  const int32_t near = NodeNear(f, 1.0, -0.2), ahead = NodeNear(f, 10.0, -0.2);
  f.output.goal_logits[near] = 2.f;
  f.output.goal_logits[ahead] = 1.f;
  PlaceGoal(f, near, Vec2(0.5, 0.0));
  f.input.actors[0].speed_mps = 0.0;
  const NetworkWeights w = NetworkWeights::Allocate(config);
  auto decoded = Decode(w, f.input, f.output, f.window, std::vector<int32_t>{0}, 2);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  const ActorForecast& a = (*decoded)[0];
  ASSERT_EQ(a.modes.size(), 2u);
  EXPECT_EQ(a.modes[0].goal_node, -1);
  // The actor's present pose is (6, 0.2) in the map frame.
  for (const Vec2& p : a.modes[0].positions) {
    EXPECT_NEAR(p.x(), 6.0, 1e-9);
    EXPECT_NEAR(p.y(), 0.2, 1e-9);
  }
  const double p0 = 1 / (1 + std::exp(-2.0)), p1 = 1 / (1 + std::exp(-1.0));
  EXPECT_NEAR(a.modes[0].probability, p0 / (p0 + p1), 1e-6);
  EXPECT_GE(a.modes[1].goal_node, 0);
}

TEST(DecodeTest, UnrefinedModesFollowTheProposalsAndProbabilitiesSumToOne) {
  ModelConfig config;
  config.use_refinement = false;
  Fixture f = Make("decode_unrefined", config);
  const int32_t ahead = NodeNear(f, 13.0, -0.2), left = NodeNear(f, 12.0, 3.3);
  f.output.goal_logits[ahead] = 2.f;
  f.output.goal_logits[left] = 0.f;
  const NetworkWeights w = NetworkWeights::Allocate(config);
  const std::vector<int32_t> targets = {0, 3};
  auto decoded = Decode(w, f.input, f.output, f.window, targets, 2);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  ASSERT_EQ(decoded->size(), 2u);
  const ActorForecast& east = (*decoded)[0];
  ASSERT_EQ(east.modes.size(), 2u);
  const double p0 = 1 / (1 + std::exp(-2.0)), p1 = 0.5;
  EXPECT_NEAR(east.modes[0].probability, p0 / (p0 + p1), 1e-6);
  EXPECT_NEAR(east.modes[1].probability, p1 / (p0 + p1), 1e-6);
  // The first mode ends at the goal node's centre (map frame; the actor's
  // frame is its present pose (6, 0.2) heading east).
  const PoolVector& g = f.input.node_geometry[ahead];
  EXPECT_NEAR(east.modes[0].positions.back().x(), 6.0 + g.x, 1e-6);
  EXPECT_NEAR(east.modes[0].positions.back().y(), 0.2 + g.y, 1e-6);
  // Constant acceleration from 5 m/s: monotone progress, no reversal.
  double last_x = 6.0;
  for (const Vec2& p : east.modes[0].positions) {
    EXPECT_GE(p.x(), last_x - 1e-9);
    last_x = p.x();
  }
  // The off-map actor: constant velocity with its reason.
  EXPECT_EQ((*decoded)[1].status.code(), absl::StatusCode::kNotFound);
  ASSERT_EQ((*decoded)[1].modes.size(), 1u);
  EXPECT_EQ((*decoded)[1].modes[0].probability, 1.0);
  // Every mode, the fallback's too, carries one heading per waypoint.
  for (const ActorForecast& a : *decoded) {
    const input::GridState& present = f.window.present(f.window.tracks[a.track_index]);
    for (const ModeForecast& m : a.modes) {
      EXPECT_EQ(m.headings, WaypointHeadings(present, m.positions));
    }
  }
}

TEST(DecodeTest, WaypointHeadingsFollowTheDirectionOfTravel) {
  input::GridState present{true, 0.0, 0.0, 0.3, std::nullopt, std::nullopt};
  // Standing still for a step (the present heading), then north, then west
  // (pi, not -pi), then a sub-millimetre creep that keeps the last heading.
  const std::vector<Vec2> path = {Vec2(0.0, 0.0), Vec2(0.0, 1.0), Vec2(-1.0, 1.0),
                                  Vec2(-1.0005, 1.0)};
  const std::vector<double> h = WaypointHeadings(present, path);
  ASSERT_EQ(h.size(), 4u);
  EXPECT_EQ(h[0], 0.3);
  EXPECT_DOUBLE_EQ(h[1], std::numbers::pi / 2);
  EXPECT_DOUBLE_EQ(h[2], std::numbers::pi);
  EXPECT_DOUBLE_EQ(h[3], std::numbers::pi);
  // No heading of its own and not moving yet: the path's first motion.
  present.heading.reset();
  EXPECT_DOUBLE_EQ(WaypointHeadings(present, path)[0], std::numbers::pi / 2);
  // Never moving and no heading: 0.
  EXPECT_EQ(WaypointHeadings(present, std::vector<Vec2>(3, Vec2(0.0, 0.0))),
            std::vector<double>(3, 0.0));
}

TEST(DecodeTest, ZeroResidualsReproduceTheProposal) {
  Fixture f = Make("decode_refined");
  f.output.goal_logits[NodeNear(f, 13.0, -0.2)] = 2.f;
  NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 5);
  w.refine_head.fc2.weight.setZero();
  w.refine_head.fc2.bias.setZero();
  auto with = Decode(w, f.input, f.output, f.window, std::vector<int32_t>{0}, 1);
  ModelConfig unrefined;
  unrefined.use_refinement = false;
  const NetworkWeights plain = NetworkWeights::Allocate(unrefined);
  auto without = Decode(plain, f.input, f.output, f.window, std::vector<int32_t>{0}, 1);
  ASSERT_TRUE(with.ok() && without.ok());
  const auto& a = (*with)[0].modes[0].positions;
  const auto& b = (*without)[0].modes[0].positions;
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) EXPECT_LT((a[k] - b[k]).norm(), 1e-3) << k;
}

TEST(DecodeTest, WaypointVectorsChainFromTheOrigin) {
  auto p = ProposeTrajectory(Vec2(20, 0), 0.0, 5.0, ModelConfig{});
  ASSERT_TRUE(p.ok()) << p.status();
  const std::vector<PoolVector> v = WaypointVectors(p->rollout);
  ASSERT_EQ(v.size(), 30u);
  EXPECT_NEAR(v[0].x, 0.5 * p->rollout.positions[0].x(), 1e-9);
  double total = 0;
  for (const PoolVector& s : v) total += s.length;
  EXPECT_NEAR(total, 20.0, 1e-6);
  // A stationary proposal keeps the curve's heading on its zero-length steps.
  auto still = ProposeTrajectory(Vec2(0, 0), 0.0, 0.0, ModelConfig{});
  ASSERT_TRUE(still.ok());
  for (const PoolVector& s : WaypointVectors(still->rollout)) {
    EXPECT_EQ(s.length, 0.0);
    EXPECT_EQ(s.heading, 0.0);
  }
}

}  // namespace
}  // namespace lanercnn::model
