#include "lanercnn/model/network.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "gtest/gtest.h"
#include "lanercnn/model/scene_input.h"
#include "model/gradient_check.h"
#include "model/model_test_scene.h"

namespace lanercnn::model {
namespace {

struct Scene {
  std::unique_ptr<mapdb::MapStore> store;
  std::unique_ptr<mapdb::RegionGraph> region;
  input::Window window;
};

Scene MakeScene(const char* name) {
  Scene s;
  s.store = lanercnn::testing::StoreWithMovedMap({}, name);
  s.window = lanercnn::testing::MovedScene({});
  const std::vector<int32_t> all = {0, 1, 2, 3, 4};
  auto region = s.store->LoadRegion("m", SceneRegion(s.window, all, ModelConfig{}));
  EXPECT_TRUE(region.ok()) << region.status();
  s.region = std::make_unique<mapdb::RegionGraph>(std::move(*region));
  return s;
}

// Goal logits of each encoded actor, keyed by track index.
std::map<int32_t, Eigen::VectorXf> LogitsByTrack(const NetworkWeights& w, const Scene& s,
                                                 const std::vector<int32_t>& tracks) {
  auto input = EncodeScene(*s.region, s.window, tracks, w.config);
  EXPECT_TRUE(input.ok()) << input.status();
  auto out = NetworkForward(w, *input);
  EXPECT_TRUE(out.ok()) << out.status();
  std::map<int32_t, Eigen::VectorXf> by_track;
  for (const EncodedActor& a : input->actors) {
    by_track[a.track_index] = out->goal_logits.segment(a.first_node, a.num_nodes);
  }
  return by_track;
}

TEST(NetworkTest, StackedRoisAreIndependentWithoutTheInteractor) {
  ModelConfig config;
  config.use_interactor = false;
  const NetworkWeights w = NetworkWeights::Random(config, 21);
  const Scene s = MakeScene("network_independent");
  const auto together = LogitsByTrack(w, s, {0, 1, 2, 4});
  for (int32_t t : {0, 1, 2, 4}) {
    const auto alone = LogitsByTrack(w, s, {t});
    ASSERT_EQ(alone.at(t).size(), together.at(t).size());
    EXPECT_LT((alone.at(t) - together.at(t)).cwiseAbs().maxCoeff(), 1e-5f) << "track " << t;
  }
}

TEST(NetworkTest, TheInteractorCouplesActorsThatShareLanes) {
  const NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 21);
  const Scene s = MakeScene("network_interactor");
  const auto with_left = LogitsByTrack(w, s, {0, 1});
  const auto without_left = LogitsByTrack(w, s, {0});
  // "left" drives on lane c, the left neighbour of "east"'s lane: its RoI
  // overlaps east's, so the interactor carries it into east's embeddings.
  EXPECT_GT((with_left.at(0) - without_left.at(0)).cwiseAbs().maxCoeff(), 1e-3f);
}

TEST(NetworkTest, OutputsDoNotDependOnTrackOrder) {
  const NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 22);
  const Scene s = MakeScene("network_order");
  const auto forward = LogitsByTrack(w, s, {0, 1, 2, 4});
  const auto backward = LogitsByTrack(w, s, {4, 2, 1, 0});
  for (int32_t t : {0, 1, 2, 4}) {
    EXPECT_LT((forward.at(t) - backward.at(t)).cwiseAbs().maxCoeff(), 1e-5f) << "track " << t;
  }
}

TEST(NetworkTest, RejectsInputOfAnotherConfig) {
  const Scene s = MakeScene("network_mismatch");
  ModelConfig small;
  small.past_steps = 10;
  auto input = EncodeScene(*s.region, s.window, std::vector<int32_t>{0}, small);
  ASSERT_TRUE(input.ok()) << input.status();
  const NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 1);
  auto out = NetworkForward(w, *input);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(NetworkTest, GradientHolderListsTheWeightsTensorsZeroed) {
  NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 23);
  NetworkWeights grad = ZerosLike(w);
  const std::vector<ParamRef> weights = w.Parameters(), grads = grad.Parameters();
  ASSERT_EQ(weights.size(), grads.size());
  for (size_t i = 0; i < weights.size(); ++i) {
    EXPECT_EQ(weights[i].name, grads[i].name);
    EXPECT_EQ(weights[i].torch_shape, grads[i].torch_shape);
    if (grads[i].vector != nullptr) {
      EXPECT_EQ(grads[i].vector->size(), weights[i].vector->size()) << grads[i].name;
      EXPECT_TRUE(grads[i].vector->isZero(0.f)) << grads[i].name;
    } else {
      EXPECT_EQ(grads[i].matrix->rows(), weights[i].matrix->rows()) << grads[i].name;
      EXPECT_EQ(grads[i].matrix->cols(), weights[i].matrix->cols()) << grads[i].name;
      EXPECT_TRUE(grads[i].matrix->isZero(0.f)) << grads[i].name;
    }
  }
}

TEST(NetworkTest, FlopCountGrowsWithTheScene) {
  const Scene s = MakeScene("network_flops");
  const ModelConfig c;
  auto one = EncodeScene(*s.region, s.window, std::vector<int32_t>{0}, c);
  auto four = EncodeScene(*s.region, s.window, std::vector<int32_t>{0, 1, 2, 4}, c);
  ASSERT_TRUE(one.ok() && four.ok());
  const int64_t f1 = NetworkFlops(c, *one), f4 = NetworkFlops(c, *four);
  // The fused LaneConv GEMMs alone: 8 RoI layers of 2 N (15 C) C.
  EXPECT_GT(f1, 8LL * 2 * one->num_nodes() * 15 * 64 * 64);
  EXPECT_GT(f4, f1);
}

namespace gc = gradient_check;
using lanercnn::testing::RandomRefinePairs;
using lanercnn::testing::RandomSceneInput;

// Every block once or twice, at 8 channels and 6 relations, with two
// stride-2 layers in the past shortcut (9 -> 5 -> 3) and one in refinement.
ModelConfig SmallConfig() {
  ModelConfig c;
  c.channels = 8;
  c.num_scales = 2;
  c.encoder_blocks = 1;
  c.decoder_blocks = 1;
  c.convs_per_block = 2;
  c.interactor_convs = 2;
  c.past_steps = 10;
  c.future_steps = 6;
  return c;
}

void AppendPattern(const LaneConvTape<double>& t, std::vector<uint8_t>& pattern) {
  gc::AppendPositive(t.hidden, pattern);
  gc::AppendPositive(t.output, pattern);
}
void AppendPattern(const LanePoolTape<double>& t, std::vector<uint8_t>& pattern) {
  gc::AppendPositive(t.hidden, pattern);
  gc::AppendPositive(t.b.hidden, pattern);
}
void AppendPattern(const ShortcutTape<double>& t, std::vector<uint8_t>& pattern) {
  AppendPattern(t.pool, pattern);
  for (const Conv1dTape<double>& c : t.cnn) gc::AppendPositive(c.output, pattern);
}
void AppendPattern(const std::vector<NetworkBlockTape<double>>& blocks, bool shortcut,
                   std::vector<uint8_t>& pattern) {
  for (const NetworkBlockTape<double>& b : blocks) {
    for (const LaneConvTape<double>& c : b.convs) AppendPattern(c, pattern);
    if (shortcut) AppendPattern(b.shortcut, pattern);
  }
}
// Every ReLU of the network, in forward order.
void AppendPattern(const NetworkTape<double>& t, const ModelConfig& c,
                   std::vector<uint8_t>& pattern) {
  gc::AppendPositive(t.input_hidden, pattern);
  gc::AppendPositive(t.input_output, pattern);
  AppendPattern(t.encoder, c.use_shortcut, pattern);
  if (t.ran_interactor) {
    AppendPattern(t.gather, pattern);
    for (const LaneConvTape<double>& conv : t.interactor) AppendPattern(conv, pattern);
    AppendPattern(t.scatter, pattern);
  }
  AppendPattern(t.decoder, c.use_shortcut, pattern);
  gc::AppendPositive(t.cls_head.hidden, pattern);
  gc::AppendPositive(t.reg_head.hidden, pattern);
}

// A scene, proposals on it, and the loss L = sum(R * outputs) over the goal
// logits, the goal residuals and (with use_refinement) the refined residuals.
struct LossProblem {
  SceneInput input;
  PoolPairs refine_pairs;
  int items = 0;
  VectorT<double> r_logits;
  gc::Matrix r_residuals;
  gc::Matrix r_refined;

  bool refines(const ModelConfig& c) const { return c.use_refinement && items > 0; }

  gc::Evaluation Evaluate(const NetworkWeightsT<double>& w) const {
    NetworkTape<double> tape;
    auto out = NetworkForward(w, input, &tape);
    EXPECT_TRUE(out.ok()) << out.status();
    gc::Evaluation e;
    e.loss = out->goal_logits.dot(r_logits) + gc::Dot(out->goal_residuals, r_residuals);
    AppendPattern(tape, w.config, e.relu_pattern);
    if (refines(w.config)) {
      RefineTape<double> refine;
      e.loss +=
          gc::Dot(RefineForward(w, out->node_features, refine_pairs, items, &refine), r_refined);
      AppendPattern(refine.shortcut, e.relu_pattern);
      gc::AppendPositive(refine.head.hidden, e.relu_pattern);
    }
    return e;
  }

  // dL/dw through RefineBackward and NetworkBackward, added into `grad`.
  void Gradients(const NetworkWeightsT<double>& w, NetworkWeightsT<double>& grad) const {
    NetworkTape<double> tape;
    auto out = NetworkForward(w, input, &tape);
    ASSERT_TRUE(out.ok()) << out.status();
    gc::Matrix d_node_features;
    if (refines(w.config)) {
      RefineTape<double> refine;
      RefineForward(w, out->node_features, refine_pairs, items, &refine);
      auto d = RefineBackward(w, out->node_features, refine_pairs, items, refine, r_refined, grad);
      ASSERT_TRUE(d.ok()) << d.status();
      d_node_features = *std::move(d);
    }
    ASSERT_TRUE(NetworkBackward(w, input, tape, r_logits, r_residuals, d_node_features, grad).ok());
  }
};

LossProblem MakeProblem(const ModelConfig& c, const std::vector<int>& roi_sizes, int items,
                        uint32_t seed) {
  LossProblem p;
  p.input = RandomSceneInput(c, roi_sizes, seed);
  p.items = items;
  p.refine_pairs = RandomRefinePairs(p.input, items, seed + 1);
  std::mt19937 rng(seed + 2);
  const Eigen::Index n = p.input.num_nodes();
  const gc::Matrix logits = gc::RandomMatrix(n, 1, rng);
  p.r_logits = Eigen::Map<const VectorT<double>>(logits.data(), n);
  p.r_residuals = gc::RandomMatrix(n, 4, rng);
  p.r_refined = gc::RandomMatrix(items, 2 * c.future_steps, rng);
  return p;
}

NetworkWeightsT<double> RandomDoubleWeights(const ModelConfig& c, uint32_t seed) {
  NetworkWeightsT<double> w = NetworkWeightsT<double>::Allocate(c);
  std::vector<ParamRefT<double>> refs = w.Parameters();
  std::mt19937 rng(seed);
  gc::RandomFill(refs, rng);
  return w;
}

// Central differences for every tensor of the network (up to `max_entries`
// random entries of each; only the matrices with `matrices_only`), and no
// tensor left without a gradient.
void ExpectNetworkGradientsMatch(const ModelConfig& c, const LossProblem& p, uint32_t seed,
                                 int max_entries, bool matrices_only = false) {
  NetworkWeightsT<double> w = RandomDoubleWeights(c, seed);
  NetworkWeightsT<double> grad = ZerosLike(w);
  p.Gradients(w, grad);
  std::vector<ParamRefT<double>> weights = w.Parameters(), grads = grad.Parameters();
  for (const ParamRefT<double>& g : grads) {
    const double largest =
        g.vector != nullptr ? g.vector->cwiseAbs().maxCoeff() : g.matrix->cwiseAbs().maxCoeff();
    EXPECT_GT(largest, 0.0) << g.name << " got no gradient";
  }
  if (matrices_only) {
    std::erase_if(weights, [](const ParamRefT<double>& r) { return r.matrix == nullptr; });
    std::erase_if(grads, [](const ParamRefT<double>& r) { return r.matrix == nullptr; });
  }
  gc::ExpectGradientsMatch([&] { return p.Evaluate(w); }, gc::Of(weights, grads), max_entries);
}

// The layers' own tests check every entry of their tensors; what is left to
// the network's is the wiring (skips, the shortcut's sums over RoIs, the
// interactor, the heads, the order of the passes), and a wiring error shows
// in every tensor upstream of it. So a few random entries of every tensor
// suffice, which keeps the checks to seconds in the Debug sanitizer build.
TEST(NetworkGradientTest, AllOptionsOn) {
  // Actor 1 has no LaneRoI node: its shortcut embedding reaches no node.
  const ModelConfig c = SmallConfig();
  ExpectNetworkGradientsMatch(c, MakeProblem(c, {7, 0, 5, 9}, 3, 101), 103, /*max_entries=*/4);
}

// One LaneConv per stage: the wiring checked with each option off.
ModelConfig SmallerConfig() {
  ModelConfig c = SmallConfig();
  c.convs_per_block = 1;
  c.interactor_convs = 1;
  return c;
}

TEST(NetworkGradientTest, EachOptionOff) {
  for (int off = 0; off < 3; ++off) {
    ModelConfig c = SmallerConfig();
    c.use_shortcut = off != 0;
    c.use_interactor = off != 1;
    c.use_refinement = off != 2;
    SCOPED_TRACE(::testing::Message() << "option " << off << " off");
    ExpectNetworkGradientsMatch(c, MakeProblem(c, {6, 8}, 2, 111 + off), 121 + off, 2);
  }
}

TEST(NetworkGradientTest, FirstActorWithoutLaneRoi) {
  // The RoI-less actor first: the next one's nodes start at row 0 as well.
  const ModelConfig c = SmallerConfig();
  ExpectNetworkGradientsMatch(c, MakeProblem(c, {0, 6}, 1, 131), 132, 2);
}

TEST(NetworkGradientTest, SeveralRowChunks) {
  // 1100 nodes: two of the linear maps' 1024-row chunks, five of LaneConv's
  // 256 and three of LanePool's 256 targets in the gather. The weight
  // matrices are the gradients summed over the chunks' partials (the vectors'
  // are plain column sums), so they are what this checks; 4 channels, no
  // decoder and two entries each keep it cheap (the chunked kernels have
  // their own checks). The chunks do not depend on the thread count
  // (GradientsAreTheSameBitsAtAnyThreadCount), and one thread spares the
  // differences' thousands of parallel regions, which on a busy machine wait
  // for descheduled threads (30x slower measured).
  ModelConfig c = SmallerConfig();
  c.channels = 4;
  c.decoder_blocks = 0;
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  ExpectNetworkGradientsMatch(c, MakeProblem(c, {400, 0, 700}, 2, 141), 142, /*max_entries=*/2,
                              /*matrices_only=*/true);
  omp_set_num_threads(threads);
}

TEST(NetworkGradientTest, ScenesWithoutNodes) {
  // Actors without LaneRoI nodes, and no actors at all: the interactor is
  // skipped, every output is empty, and every gradient stays zero.
  const ModelConfig c = SmallConfig();
  for (const std::vector<int>& sizes : {std::vector<int>{0, 0}, std::vector<int>{}}) {
    const LossProblem p = MakeProblem(c, sizes, 0, 151);
    const NetworkWeightsT<double> w = RandomDoubleWeights(c, 152);
    NetworkTape<double> tape;
    auto out = NetworkForward(w, p.input, &tape);
    ASSERT_TRUE(out.ok()) << out.status();
    EXPECT_EQ(out->goal_logits.size(), 0);
    EXPECT_EQ(out->node_features.rows(), 0);
    EXPECT_FALSE(tape.ran_interactor);
    NetworkWeightsT<double> grad = ZerosLike(w);
    ASSERT_TRUE(NetworkBackward(w, p.input, tape, p.r_logits, p.r_residuals, {}, grad).ok());
    RefineTape<double> refine;
    EXPECT_EQ(RefineForward(w, out->node_features, p.refine_pairs, 0, &refine).rows(), 0);
    auto d = RefineBackward(w, out->node_features, p.refine_pairs, 0, refine, p.r_refined, grad);
    ASSERT_TRUE(d.ok()) << d.status();
    EXPECT_EQ(d->rows(), 0);
    for (const ParamRefT<double>& g : grad.Parameters()) {
      EXPECT_TRUE(g.vector != nullptr ? g.vector->isZero(0.0) : g.matrix->isZero(0.0)) << g.name;
    }
  }
}

template <typename T>
bool SameBits(const VectorT<T>& a, const VectorT<T>& b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), sizeof(T) * static_cast<size_t>(a.size())) == 0;
}

void ExpectSameBits(const NetworkOutput& a, const NetworkOutput& b) {
  EXPECT_TRUE(SameBits(a.goal_logits, b.goal_logits));
  EXPECT_TRUE(gc::SameBits(a.goal_residuals, b.goal_residuals));
  EXPECT_TRUE(gc::SameBits(a.node_features, b.node_features));
}

TEST(NetworkTrainingTest, TapedForwardIsTheServingForward) {
  {
    // The product's config on a real scene.
    const NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 161);
    const Scene s = MakeScene("network_taped");
    auto input = EncodeScene(*s.region, s.window, std::vector<int32_t>{0, 1, 2, 4}, w.config);
    ASSERT_TRUE(input.ok()) << input.status();
    auto served = NetworkForward(w, *input);
    NetworkTape<float> tape;
    auto taped = NetworkForward(w, *input, &tape);
    ASSERT_TRUE(served.ok() && taped.ok());
    ExpectSameBits(*served, *taped);
    EXPECT_TRUE(tape.ran_interactor);
  }
  // Several row chunks everywhere, and the refinement head.
  ModelConfig c = SmallConfig();
  c.channels = 16;
  const NetworkWeights w = NetworkWeights::Random(c, 162);
  const SceneInput input = RandomSceneInput(c, {500, 0, 700}, 163);
  auto served = NetworkForward(w, input);
  NetworkTape<float> tape;
  auto taped = NetworkForward(w, input, &tape);
  ASSERT_TRUE(served.ok() && taped.ok());
  ExpectSameBits(*served, *taped);
  // A tape used before records the new pass alone.
  auto again = NetworkForward(w, input, &tape);
  ASSERT_TRUE(again.ok());
  ExpectSameBits(*served, *again);
  const PoolPairs pairs = RandomRefinePairs(input, 60, 164);  // 360 targets: two chunks.
  RefineTape<float> refine;
  EXPECT_TRUE(gc::SameBits(RefineForward(w, served->node_features, pairs, 60),
                           RefineForward(w, served->node_features, pairs, 60, &refine)));
}

// Every tensor's gradient, flattened in Parameters() order.
std::vector<std::vector<float>> Flatten(NetworkWeights& grad) {
  std::vector<std::vector<float>> out;
  for (const ParamRef& p : grad.Parameters()) {
    const float* data = p.vector != nullptr ? p.vector->data() : p.matrix->data();
    const Eigen::Index size = p.vector != nullptr ? p.vector->size() : p.matrix->size();
    out.emplace_back(data, data + size);
  }
  return out;
}

TEST(NetworkTrainingTest, GradientsAreTheSameBitsAtAnyThreadCount) {
  ModelConfig c = SmallConfig();
  c.channels = 16;
  const NetworkWeights w = NetworkWeights::Random(c, 171);
  const SceneInput input = RandomSceneInput(c, {500, 0, 700}, 172);
  const PoolPairs pairs = RandomRefinePairs(input, 60, 173);
  std::mt19937 rng(174);
  const auto random = [&](Eigen::Index rows, Eigen::Index cols) {
    return gc::RandomMatrix(rows, cols, rng).cast<float>().eval();
  };
  const RowMatrix r_logits = random(input.num_nodes(), 1);
  const Eigen::VectorXf d_logits =
      Eigen::Map<const Eigen::VectorXf>(r_logits.data(), r_logits.rows());
  const RowMatrix d_residuals = random(input.num_nodes(), 4),
                  d_refined = random(60, 2 * c.future_steps);

  std::vector<std::vector<std::vector<float>>> runs;
  const int default_threads = omp_get_max_threads();
  const int threads = std::max(default_threads, 4);
  for (int run_threads : {threads, threads, 1}) {
    omp_set_num_threads(run_threads);
    NetworkTape<float> tape;
    auto out = NetworkForward(w, input, &tape);
    ASSERT_TRUE(out.ok());
    RefineTape<float> refine;
    RefineForward(w, out->node_features, pairs, 60, &refine);
    NetworkWeights grad = ZerosLike(w);
    auto d_nodes = RefineBackward(w, out->node_features, pairs, 60, refine, d_refined, grad);
    ASSERT_TRUE(d_nodes.ok()) << d_nodes.status();
    ASSERT_TRUE(NetworkBackward(w, input, tape, d_logits, d_residuals, *d_nodes, grad).ok());
    runs.push_back(Flatten(grad));
  }
  omp_set_num_threads(default_threads);
  for (size_t run : {1u, 2u}) {
    ASSERT_EQ(runs[run].size(), runs[0].size());
    for (size_t i = 0; i < runs[0].size(); ++i) {
      EXPECT_EQ(
          std::memcmp(runs[0][i].data(), runs[run][i].data(), runs[0][i].size() * sizeof(float)), 0)
          << "tensor " << i << ", run " << run;
    }
  }
}

TEST(NetworkTrainingTest, FloatGradientsAreTheDoubleOnesToFloatPrecision) {
  const ModelConfig c = SmallConfig();
  const LossProblem p = MakeProblem(c, {7, 0, 5, 9}, 3, 181);
  NetworkWeightsT<double> wd = RandomDoubleWeights(c, 182);
  NetworkWeights wf = NetworkWeights::Allocate(c);
  std::vector<ParamRefT<double>> from = wd.Parameters();
  std::vector<ParamRef> to = wf.Parameters();
  ASSERT_EQ(from.size(), to.size());
  for (size_t i = 0; i < from.size(); ++i) {
    if (from[i].vector != nullptr) {
      *to[i].vector = from[i].vector->cast<float>();
      *from[i].vector = to[i].vector->cast<double>();  // Both on the float grid.
    } else {
      *to[i].matrix = from[i].matrix->cast<float>();
      *from[i].matrix = to[i].matrix->cast<double>();
    }
  }
  NetworkWeightsT<double> grad_d = ZerosLike(wd);
  p.Gradients(wd, grad_d);

  NetworkTape<float> tape;
  auto out = NetworkForward(wf, p.input, &tape);
  ASSERT_TRUE(out.ok());
  RefineTape<float> refine;
  RefineForward(wf, out->node_features, p.refine_pairs, p.items, &refine);
  NetworkWeights grad_f = ZerosLike(wf);
  auto d_nodes = RefineBackward(wf, out->node_features, p.refine_pairs, p.items, refine,
                                RowMatrix(p.r_refined.cast<float>()), grad_f);
  ASSERT_TRUE(d_nodes.ok());
  ASSERT_TRUE(NetworkBackward(wf, p.input, tape, Eigen::VectorXf(p.r_logits.cast<float>()),
                              RowMatrix(p.r_residuals.cast<float>()), *d_nodes, grad_f)
                  .ok());
  const std::vector<ParamRefT<double>> gd = grad_d.Parameters();
  const std::vector<ParamRef> gf = grad_f.Parameters();
  for (size_t i = 0; i < gd.size(); ++i) {
    const auto relative = [](const auto& a, const auto& b) {
      return (a - b).norm() / std::max(a.norm() + b.norm(), 1e-12);
    };
    const double e = gd[i].vector != nullptr
                         ? relative(gd[i].vector->eval(), gf[i].vector->cast<double>().eval())
                         : relative(gd[i].matrix->eval(), gf[i].matrix->cast<double>().eval());
    EXPECT_LT(e, 1e-4) << gd[i].name;
  }
}

TEST(NetworkTrainingTest, BackwardRejectsTapesAndHoldersThatDoNotFit) {
  const ModelConfig c = SmallConfig();
  const NetworkWeights w = NetworkWeights::Random(c, 191);
  const SceneInput input = RandomSceneInput(c, {5, 6}, 192);
  const SceneInput other = RandomSceneInput(c, {5, 7}, 193);
  NetworkTape<float> tape;
  auto out = NetworkForward(w, input, &tape);
  ASSERT_TRUE(out.ok());
  NetworkWeights grad = ZerosLike(w);
  const Eigen::VectorXf d_logits = Eigen::VectorXf::Ones(input.num_nodes());
  EXPECT_TRUE(NetworkBackward(w, input, tape, d_logits, {}, {}, grad).ok());
  EXPECT_EQ(NetworkBackward(w, other, tape, Eigen::VectorXf::Ones(other.num_nodes()), {}, {}, grad)
                .code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(NetworkBackward(w, input, tape, Eigen::VectorXf::Ones(3), {}, {}, grad).code(),
            absl::StatusCode::kInvalidArgument);
  ModelConfig no_shortcut = c;
  no_shortcut.use_shortcut = false;
  NetworkWeights wrong = NetworkWeights::Allocate(no_shortcut);
  EXPECT_EQ(NetworkBackward(w, input, tape, d_logits, {}, {}, wrong).code(),
            absl::StatusCode::kInvalidArgument);

  const PoolPairs pairs = RandomRefinePairs(input, 2, 194);
  RefineTape<float> refine;
  RefineForward(w, out->node_features, pairs, 2, &refine);
  const RowMatrix d_refined = RowMatrix::Ones(2, 2 * c.future_steps);
  EXPECT_TRUE(RefineBackward(w, out->node_features, pairs, 2, refine, d_refined, grad).ok());
  EXPECT_EQ(
      RefineBackward(w, out->node_features, pairs, 3, refine, d_refined, grad).status().code(),
      absl::StatusCode::kInvalidArgument);
  ModelConfig no_refinement = c;
  no_refinement.use_refinement = false;
  const NetworkWeights plain = NetworkWeights::Random(no_refinement, 195);
  NetworkWeights plain_grad = ZerosLike(plain);
  EXPECT_EQ(RefineBackward(plain, out->node_features, pairs, 2, refine, d_refined, plain_grad)
                .status()
                .code(),
            absl::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace lanercnn::model
