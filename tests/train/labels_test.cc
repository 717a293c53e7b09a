// Labels, OHEM selection, the sample cache, and that training inputs never
// see the future.
#include <cmath>
#include <fstream>
#include <random>
#include <set>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/model/decode.h"
#include "lanercnn/train/labels.h"
#include "lanercnn/train/loss.h"
#include "lanercnn/train/sample.h"
#include "sample_cache.h"
#include "train/train_test_support.h"

namespace lanercnn::train {
namespace {

using lanercnn::testing::AllTracks;

struct Fixture {
  lanercnn::testing::TestScene scene;
  TrainingSample sample;
};

Fixture MakeFixture(const std::string& name, const SampleOptions& options = {}) {
  Fixture f{lanercnn::testing::FixtureScene(name), {}};
  f.scene.window = lanercnn::testing::WithConstantVelocityFuture(f.scene.window);
  auto s = BuildSample(*f.scene.region, f.scene.window, model::ModelConfig{}, options);
  EXPECT_TRUE(s.ok()) << s.status();
  f.sample = *std::move(s);
  return f;
}

model::Vec2 EndInActorFrame(const model::SceneInput& in, const input::Window& w, int actor) {
  const model::EncodedActor& a = in.actors[actor];
  const input::GridState& g = w.tracks[a.track_index].steps.back();
  const double c = std::cos(a.frame.heading), s = std::sin(a.frame.heading);
  const double dx = g.x - a.frame.x, dy = g.y - a.frame.y;
  return {c * dx + s * dy, -s * dx + c * dy};
}

TEST(LabelsTest, PositiveIsTheClosestNodeAndNegativesAreFartherThanSixMetres) {
  Fixture f = MakeFixture("labels_positive");
  const model::SceneInput& in = f.sample.input;
  // "far" has no LaneRoI; the other four targets are labelled.
  ASSERT_EQ(f.sample.labels.size(), 4u);
  EXPECT_EQ(f.sample.stats.unlabelled, 1);
  for (const ActorLabel& l : f.sample.labels) {
    const model::EncodedActor& a = in.actors[l.actor];
    const model::Vec2 end = EndInActorFrame(in, f.scene.window, l.actor);
    EXPECT_NEAR((l.future.back() - end).norm(), 0.0, 1e-9);
    double best = INFINITY;
    for (int i = 0; i < a.num_nodes; ++i) {
      const model::PoolVector& n = in.node_geometry[a.first_node + i];
      best = std::min(best, std::hypot(n.x - end.x(), n.y - end.y()));
    }
    const model::PoolVector& pos = in.node_geometry[a.first_node + l.positive];
    EXPECT_DOUBLE_EQ(std::hypot(pos.x - end.x(), pos.y - end.y()), best);
    EXPECT_NEAR(l.positive_distance_m, best, 1e-5);
    const std::vector<int32_t> negatives = NegativeNodes(in, l, 6.0);
    EXPECT_FALSE(negatives.empty());
    std::set<int32_t> neg(negatives.begin(), negatives.end());
    EXPECT_EQ(neg.count(l.positive), 0u);
    for (int i = 0; i < a.num_nodes; ++i) {
      const model::PoolVector& n = in.node_geometry[a.first_node + i];
      const double d = std::hypot(n.x - end.x(), n.y - end.y());
      EXPECT_EQ(neg.count(i) == 1, d > 6.0) << "node " << i << " at " << d << " m";
    }
  }
}

TEST(LabelsTest, GoalTargetDecodesToTheGroundTruthEndAndHeading) {
  Fixture f = MakeFixture("labels_decode");
  const model::SceneInput& in = f.sample.input;
  model::NetworkOutput out;
  out.goal_logits = Eigen::VectorXf::Zero(in.num_nodes());
  out.goal_residuals = model::RowMatrix::Zero(in.num_nodes(), 4);
  for (const ActorLabel& l : f.sample.labels) {
    const int row = in.actors[l.actor].first_node + l.positive;
    for (int k = 0; k < 4; ++k) out.goal_residuals(row, k) = l.goal_target[k];
  }
  for (const ActorLabel& l : f.sample.labels) {
    const model::Goal g = model::GoalOfNode(in, l.actor, l.positive, out);
    EXPECT_NEAR((g.position - l.future.back()).norm(), 0.0, 1e-5);
    const model::EncodedActor& a = in.actors[l.actor];
    const input::WindowTrack& t = f.scene.window.tracks[a.track_index];
    const double gt = GroundTruthFinalHeading(f.scene.window, t, 30, a.frame.heading);
    EXPECT_NEAR(model::HeadingDifference(g.heading + a.frame.heading, gt), 0.0, 1e-5) << t.id;
  }
}

TEST(LabelsTest, FinalHeadingPrefersTheRecordedOneThenTheLastDisplacement) {
  input::Window w;
  w.past_steps = 2;
  w.future_steps = 3;
  input::WindowTrack t;
  t.steps.resize(5);
  for (int i = 0; i < 5; ++i) t.steps[i] = {true, 0.0, 0.5 * i, std::nullopt, std::nullopt, std::nullopt};
  EXPECT_NEAR(GroundTruthFinalHeading(w, t, 3, 0.3), M_PI / 2, 1e-12);  // Moving +y.
  t.steps[4].heading = 1.0;
  EXPECT_DOUBLE_EQ(GroundTruthFinalHeading(w, t, 3, 0.3), 1.0);
  for (int i = 0; i < 5; ++i) t.steps[i] = {true, 2.0, 2.0, std::nullopt, std::nullopt, std::nullopt};
  EXPECT_DOUBLE_EQ(GroundTruthFinalHeading(w, t, 3, 0.3), 0.3);  // Parked: the fallback.
}

TEST(LabelsTest, ActorsWithoutAFullFutureOrFarFromTheirRoiAreNotLabelled) {
  Fixture f = MakeFixture("labels_unlabelled");
  input::Window w = f.scene.window;
  const int32_t east = f.sample.input.actors[0].track_index;
  w.tracks[east].steps[25].valid = false;
  auto missing = MakeActorLabel(f.sample.input, w, 0, {});
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kFailedPrecondition);
  w = f.scene.window;
  w.tracks[east].steps.back().y += 50.0;  // 50 m off its lanes at the end.
  auto far = MakeActorLabel(f.sample.input, w, 0, {});
  EXPECT_EQ(far.status().code(), absl::StatusCode::kNotFound);
}

TEST(LabelsTest, CappedSelectionKeepsTheTargetsNearestOnePivot) {
  Fixture f = MakeFixture("labels_capped");
  SampleOptions capped;
  capped.max_supervised_actors = 2;
  capped.context_radius_m = 5.0;
  const ActorSelection s = SelectActors(f.scene.window, capped);
  EXPECT_EQ(s.supervised.size(), 2u);
  for (int32_t t : s.supervised) {
    EXPECT_TRUE(std::binary_search(s.context.begin(), s.context.end(), t));
  }
  EXPECT_LT(s.context.size(), f.scene.window.tracks.size());
  // Same options, same choice.
  EXPECT_EQ(SelectActors(f.scene.window, capped).supervised, s.supervised);
  const ActorSelection all = SelectActors(f.scene.window, {});
  EXPECT_EQ(all.context, AllTracks(f.scene.window));
  EXPECT_EQ(all.supervised.size(), f.scene.window.target_indices.size());
}

TEST(OhemTest, TakesTheHardestOfARandomQuarter) {
  std::vector<float> logits(1000);
  std::vector<int64_t> candidates;
  for (int i = 0; i < 1000; ++i) {
    logits[i] = static_cast<float>((i * 7919) % 1000) / 100.f;
    candidates.push_back(i);
  }
  std::mt19937_64 rng(3);
  // Everything drawn: exactly the 100 highest logits, hardest first.
  const std::vector<int64_t> all = SelectHardNegatives(candidates, logits, 1.0, 100, rng);
  ASSERT_EQ(all.size(), 100u);
  for (size_t i = 1; i < all.size(); ++i) EXPECT_GE(logits[all[i - 1]], logits[all[i]]);
  EXPECT_FLOAT_EQ(logits[all.back()], 9.0f);  // Logits 9.00 .. 9.99.
  // A quarter drawn: 100 distinct candidates, about a quarter of them among
  // the global hardest 100, and the same draw for the same seed.
  std::mt19937_64 a(5), b(5);
  const std::vector<int64_t> q = SelectHardNegatives(candidates, logits, 0.25, 100, a);
  EXPECT_EQ(q, SelectHardNegatives(candidates, logits, 0.25, 100, b));
  ASSERT_EQ(q.size(), 100u);
  EXPECT_EQ(std::set<int64_t>(q.begin(), q.end()).size(), 100u);
  int top = 0;
  for (int64_t i : q) top += logits[i] >= 9.0f;
  EXPECT_GT(top, 10);
  EXPECT_LT(top, 45);
  // Few negatives: ceil(n / 4), at least one.
  std::mt19937_64 c(1);
  EXPECT_EQ(SelectHardNegatives(std::span(candidates).first(8), logits, 0.25, 100, c).size(), 2u);
  EXPECT_EQ(SelectHardNegatives(std::span(candidates).first(1), logits, 0.25, 100, c).size(), 1u);
  EXPECT_TRUE(SelectHardNegatives({}, logits, 0.25, 100, c).empty());
}

TEST(SampleCacheTest, RoundTripKeepsEverythingTheNetworkAndLabelsUse) {
  Fixture f = MakeFixture("cache_roundtrip");
  const std::string bytes = SerializeSample(f.sample);
  auto back = ParseSample(bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  const model::SceneInput& a = f.sample.input;
  const model::SceneInput& b = back->input;
  EXPECT_EQ(SerializeSample(*back), bytes);
  EXPECT_TRUE(a.node_features == b.node_features);
  ASSERT_EQ(a.actors.size(), b.actors.size());
  for (size_t i = 0; i < a.actors.size(); ++i) {
    EXPECT_EQ(a.actors[i].roi.nodes, b.actors[i].roi.nodes);
    EXPECT_EQ(a.actors[i].frame.heading, b.actors[i].frame.heading);
  }
  ASSERT_EQ(a.skipped.size(), b.skipped.size());
  EXPECT_EQ(a.skipped[0].reason, b.skipped[0].reason);
  EXPECT_EQ(a.scatter_pairs.source, b.scatter_pairs.source);
  EXPECT_TRUE(a.gather_pairs.pose == b.gather_pairs.pose);
  ASSERT_EQ(back->labels.size(), f.sample.labels.size());
  EXPECT_EQ(back->labels[0].goal_target, f.sample.labels[0].goal_target);
  EXPECT_EQ(back->window.tracks[0].steps[45].x, f.scene.window.tracks[0].steps[45].x);
  const auto w = model::NetworkWeights::Random(model::ModelConfig{}, 2);
  auto oa = model::NetworkForward(w, a);
  auto ob = model::NetworkForward(w, b);
  ASSERT_TRUE(oa.ok() && ob.ok());
  EXPECT_TRUE(oa->goal_logits == ob->goal_logits);
  // Truncation anywhere is DataLoss, never a crash.
  for (size_t cut : {size_t{0}, size_t{10}, bytes.size() / 3, bytes.size() - 1}) {
    EXPECT_EQ(ParseSample(std::string_view(bytes).substr(0, cut)).status().code(),
              absl::StatusCode::kDataLoss)
        << cut;
  }
}

TEST(SampleCacheTest, ShardsAreCheckedAgainstTheirKey) {
  Fixture f = MakeFixture("cache_shard");
  const auto dir = lanercnn::testing::MakeTempDir("cache_shard_files");
  const std::filesystem::path path = ShardPath(dir, 42, "interaction", "LOC/vehicle_tracks_000");
  EXPECT_EQ(path.filename(), "LOC__vehicle_tracks_000.samples");
  ASSERT_TRUE(WriteShard(path, 42, {SerializeSample(f.sample), SerializeSample(f.sample)}).ok());
  auto shard = Shard::Open(path, 42);
  ASSERT_TRUE(shard.ok()) << shard.status();
  EXPECT_EQ(shard->size(), 2u);
  EXPECT_EQ(*shard->WindowId(1), f.scene.window.id);
  auto s = shard->Read(1);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->labels.size(), f.sample.labels.size());
  EXPECT_EQ(Shard::Open(path, 43).status().code(), absl::StatusCode::kDataLoss);
  // A flipped byte inside a compressed sample is DataLoss (zlib's checksum).
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    const auto size = std::filesystem::file_size(path);
    f.seekp(static_cast<std::streamoff>(size - 100));
    char c = 0;
    f.read(&c, 1);
    f.seekp(static_cast<std::streamoff>(size - 100));
    c = static_cast<char>(c ^ 0x5a);
    f.write(&c, 1);
  }
  auto reopened = Shard::Open(path, 42);
  ASSERT_TRUE(reopened.ok());
  EXPECT_TRUE(reopened->Read(0).ok());
  EXPECT_EQ(reopened->Read(1).status().code(), absl::StatusCode::kDataLoss);
  // The key changes with anything a sample depends on, not with ablations.
  model::ModelConfig c;
  const uint64_t k = CacheKey(c, {}, {});
  c.use_interactor = false;
  EXPECT_EQ(CacheKey(c, {}, {}), k);
  c.num_modes = 3;
  c.goal_dedup_m = 4.0;
  c.goal_nms_across_m = 0.5;
  c.goal_nms_along_m = 3.0;
  c.goal_nms_along_fast_m = 5.0;
  c.stay_speed_mps = 1.0;
  c.stay_radius_m = 2.0;
  EXPECT_EQ(CacheKey(c, {}, {}), k) << "a decoding field changed the sample cache key";
  c.roi_buffer_m = 25.0;
  EXPECT_NE(CacheKey(c, {}, {}), k);
  SampleOptions capped;
  capped.max_supervised_actors = 3;
  EXPECT_NE(CacheKey({}, {}, capped), k);
}

TEST(SampleTest, InputsDoNotDependOnTheFuture) {
  Fixture f = MakeFixture("sample_no_future");
  input::Window changed = f.scene.window;
  for (input::WindowTrack& t : changed.tracks) {
    for (int k = changed.past_steps; k < changed.past_steps + changed.future_steps; ++k) {
      t.steps[k].x += 13.0 * k;
      t.steps[k].y -= 7.0;
      t.steps[k].heading = 2.0;
    }
  }
  auto other = BuildSample(*f.scene.region, changed, model::ModelConfig{}, {});
  ASSERT_TRUE(other.ok());
  const model::SceneInput& a = f.sample.input;
  const model::SceneInput& b = other->input;
  EXPECT_TRUE(a.node_features == b.node_features);
  EXPECT_TRUE(a.shortcut_pairs.pose == b.shortcut_pairs.pose);
  EXPECT_TRUE(a.gather_pairs.pose == b.gather_pairs.pose);
  ASSERT_EQ(a.actors.size(), b.actors.size());
  for (size_t i = 0; i < a.actors.size(); ++i) {
    EXPECT_EQ(a.actors[i].speed_mps, b.actors[i].speed_mps);
    EXPECT_EQ(a.actors[i].frame.heading, b.actors[i].frame.heading);
  }
}

TEST(SampleTest, RealInteractionWindowsGetLabels) {
  LANERCNN_REQUIRE_DATA("interaction/recorded_trackfiles");
  std::string why;
  auto scene = lanercnn::testing::InteractionScene("sample_interaction", &why);
  if (!scene) GTEST_SKIP() << why;
  auto s = BuildSample(*scene->region, scene->window, model::ModelConfig{}, {});
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_GT(s->labels.size(), 0u);
  for (const ActorLabel& l : s->labels) {
    EXPECT_LE(l.positive_distance_m, 6.0f);
    EXPECT_NEAR(l.goal_target[2] * l.goal_target[2] + l.goal_target[3] * l.goal_target[3], 1.0, 1e-5);
  }
}

}  // namespace
}  // namespace lanercnn::train
