// The libtorch twin and the Eigen engine give the same outputs from the same
// weights: logits, goal residuals, final embeddings and the decoded
// trajectories (refinement included), max abs difference < 1e-4; and the
// native training step gives autograd's loss (relative 1e-5) and gradients
// (1e-4 of each tensor's largest) on the same batch and seed.
#include <cmath>
#include <cstdio>

#include <torch/torch.h>

#include "gtest/gtest.h"
#include "lanercnn/model/decode.h"
#include "lanercnn/model/engine.h"
#include "lanercnn/model/network.h"
#include "lanercnn/train/native_step.h"
#include "objective.h"
#include "lanercnn/train/scene_tensors.h"
#include "lanercnn/train/torch_network.h"
#include "train/train_test_support.h"

namespace lanercnn::train {
namespace {

using lanercnn::testing::AllTracks;

constexpr double kTolerance = 1e-4;

double MaxAbsDiff(const torch::Tensor& t, const float* eigen, int64_t n) {
  const torch::Tensor c = t.detach().contiguous();
  double worst = 0.0;
  for (int64_t i = 0; i < n; ++i) worst = std::max(worst, std::abs(double(c.data_ptr<float>()[i]) - eigen[i]));
  return worst;
}

model::NetworkOutput ToEigen(const TorchOutput& t) {
  model::NetworkOutput o;
  const torch::Tensor f = t.node_features.detach().contiguous();
  const torch::Tensor l = t.goal_logits.detach().contiguous();
  const torch::Tensor r = t.goal_residuals.detach().contiguous();
  o.node_features = Eigen::Map<const model::RowMatrix>(f.data_ptr<float>(), f.size(0), f.size(1));
  o.goal_logits = Eigen::Map<const Eigen::VectorXf>(l.data_ptr<float>(), l.size(0));
  o.goal_residuals = Eigen::Map<const model::RowMatrix>(r.data_ptr<float>(), r.size(0), 4);
  return o;
}

model::Vec2 ToMap(const model::ActorFrame& f, const model::Vec2& p) {
  const double c = std::cos(f.heading), s = std::sin(f.heading);
  return model::Vec2(f.x + c * p.x() - s * p.y(), f.y + s * p.x() + c * p.y());
}

// The twin's decoding: the engine's goal selection and proposals on the twin's
// head outputs, the twin's refinement head, the engine's Frenet decoding.
std::vector<std::vector<std::vector<model::Vec2>>> TwinTrajectories(
    const TorchNetwork& net, const model::SceneInput& in, const TorchOutput& out, int modes) {
  const model::ModelConfig& c = net.config();
  const model::NetworkOutput eo = ToEigen(out);
  std::vector<int> actors;
  std::vector<std::vector<model::Proposal>> proposals;
  for (size_t a = 0; a < in.actors.size(); ++a) {
    actors.push_back(static_cast<int>(a));
    std::vector<model::Proposal> ps;
    for (const model::Goal& g :
         model::SelectGoals(in, a, eo, modes, model::GoalSelection::Of(c))) {
      auto p = model::ProposeTrajectory(g.position, g.heading, in.actors[a].speed_mps, c);
      EXPECT_TRUE(p.ok()) << p.status();
      ps.push_back(*p);
    }
    proposals.push_back(std::move(ps));
  }
  const model::PoolPairs pairs = model::BuildRefinePairs(in, actors, proposals);
  const int t = c.future_steps;
  auto refined = net.Refine(out.node_features, ToPoolTensors(pairs), pairs.num_targets / t);
  EXPECT_TRUE(refined.ok()) << refined.status();
  const torch::Tensor r = refined->detach().contiguous();
  std::vector<std::vector<std::vector<model::Vec2>>> result;
  int64_t item = 0;
  for (size_t a = 0; a < in.actors.size(); ++a) {
    std::vector<std::vector<model::Vec2>> modes_out;
    for (const model::Proposal& p : proposals[a]) {
      std::vector<model::Vec2> sd(t);
      for (int k = 0; k < t; ++k) {
        sd[k] = model::Vec2(r[item][2 * k].item<float>(), r[item][2 * k + 1].item<float>());
      }
      ++item;
      auto pts = model::ApplyFrenetResiduals(p.frame, p.rollout.arc_lengths, sd);
      EXPECT_TRUE(pts.ok());
      std::vector<model::Vec2> map;
      for (const model::Vec2& q : *pts) map.push_back(ToMap(in.actors[a].frame, q));
      modes_out.push_back(std::move(map));
    }
    result.push_back(std::move(modes_out));
  }
  return result;
}

void ExpectParity(const model::NetworkWeights& weights, const model::SceneInput& in,
                  const input::Window& window) {
  ASSERT_GT(in.num_nodes(), 0);
  auto net = TorchNetwork::FromWeights(weights);
  ASSERT_TRUE(net.ok()) << net.status();
  auto eigen = model::NetworkForward(weights, in);
  ASSERT_TRUE(eigen.ok()) << eigen.status();
  const model::SceneInput* inputs[] = {&in};
  auto tensors = StackScenes(inputs);
  ASSERT_TRUE(tensors.ok()) << tensors.status();
  auto twin = net->Forward(*tensors);
  ASSERT_TRUE(twin.ok()) << twin.status();

  const int64_t n = in.num_nodes();
  const double logits = MaxAbsDiff(twin->goal_logits, eigen->goal_logits.data(), n);
  const double residuals = MaxAbsDiff(twin->goal_residuals, eigen->goal_residuals.data(), n * 4);
  const double features =
      MaxAbsDiff(twin->node_features, eigen->node_features.data(), n * weights.config.channels);
  EXPECT_LT(logits, kTolerance);
  EXPECT_LT(residuals, kTolerance);
  EXPECT_LT(features, kTolerance);

  // Trajectories: the engine's Decode against the twin's decoding.
  std::vector<int32_t> tracks;
  for (const model::EncodedActor& a : in.actors) tracks.push_back(a.track_index);
  const int modes = weights.config.num_modes;
  auto decoded = model::Decode(weights, in, *eigen, window, tracks, modes);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  const auto twin_trajectories = TwinTrajectories(*net, in, *twin, modes);
  ASSERT_EQ(decoded->size(), twin_trajectories.size());
  double worst = 0.0;
  int compared = 0;
  for (size_t a = 0; a < decoded->size(); ++a) {
    const model::ActorForecast& f = (*decoded)[a];
    ASSERT_EQ(f.modes.size(), twin_trajectories[a].size()) << a;
    for (size_t m = 0; m < f.modes.size(); ++m) {
      ASSERT_EQ(f.modes[m].positions.size(), twin_trajectories[a][m].size());
      for (size_t k = 0; k < f.modes[m].positions.size(); ++k) {
        worst = std::max(worst, (f.modes[m].positions[k] - twin_trajectories[a][m][k]).norm());
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 0);
  EXPECT_LT(worst, kTolerance) << "over " << compared << " waypoints";
  std::printf("  %zu actors, %lld nodes: max |twin - engine| logits %.2e, residuals %.2e, "
              "embeddings %.2e, trajectories %.2e m (%d waypoints)\n",
              in.actors.size(), static_cast<long long>(n), logits, residuals, features, worst,
              compared);
}

TEST(ParityTest, TensorNamesAndShapesAreExpectedTensors) {
  for (bool ablate : {false, true}) {
    model::ModelConfig c;
    c.use_shortcut = !ablate;
    c.use_interactor = !ablate;
    c.use_refinement = !ablate;
    auto net = TorchNetwork::Create(c, 1);
    ASSERT_TRUE(net.ok()) << net.status();
    const std::vector<model::TensorSpec> specs = model::ExpectedTensors(c);
    ASSERT_EQ(net->parameters().size(), specs.size());
    for (size_t i = 0; i < specs.size(); ++i) {
      EXPECT_EQ(net->parameters()[i].name, specs[i].name);
      const auto sizes = net->parameters()[i].tensor.sizes();
      EXPECT_EQ(std::vector<int64_t>(sizes.begin(), sizes.end()), specs[i].shape) << specs[i].name;
      EXPECT_TRUE(net->parameters()[i].tensor.requires_grad());
    }
  }
}

TEST(ParityTest, FixtureSceneMatchesTheEngine) {
  auto scene = lanercnn::testing::FixtureScene("parity_fixture");
  const model::ModelConfig config;
  auto in = model::EncodeScene(*scene.region, scene.window, AllTracks(scene.window), config);
  ASSERT_TRUE(in.ok()) << in.status();
  ASSERT_EQ(in->actors.size(), 4u);
  ExpectParity(model::NetworkWeights::Random(config, 7), *in, scene.window);
}

TEST(ParityTest, AblatedNetworksMatchTheEngine) {
  auto scene = lanercnn::testing::FixtureScene("parity_ablated");
  for (int which = 0; which < 2; ++which) {
    model::ModelConfig config;
    if (which == 0) config.use_shortcut = false;
    if (which == 1) config.use_interactor = false;
    auto in = model::EncodeScene(*scene.region, scene.window, AllTracks(scene.window), config);
    ASSERT_TRUE(in.ok()) << in.status();
    ExpectParity(model::NetworkWeights::Random(config, 11 + which), *in, scene.window);
  }
}

TEST(ParityTest, RealInteractionSceneMatchesTheEngine) {
  LANERCNN_REQUIRE_DATA("interaction/recorded_trackfiles");
  std::string why;
  auto scene = lanercnn::testing::InteractionScene("parity_interaction", &why);
  if (!scene) GTEST_SKIP() << why;
  const model::ModelConfig config;
  auto in = model::EncodeScene(*scene->region, scene->window, AllTracks(scene->window), config);
  ASSERT_TRUE(in.ok()) << in.status();
  ASSERT_GE(in->actors.size(), 3u);
  ExpectParity(model::NetworkWeights::Random(config, 3), *in, scene->window);
}

TEST(ParityTest, TorchInitialisedNetworkExportsToTheEngine) {
  auto scene = lanercnn::testing::FixtureScene("parity_export");
  const model::ModelConfig config;
  auto net = TorchNetwork::Create(config, 5);
  ASSERT_TRUE(net.ok()) << net.status();
  const std::string path = (lanercnn::testing::MakeTempDir("parity_export_w") / "w.safetensors").string();
  ASSERT_TRUE(net->Export(path).ok());
  auto engine = model::Engine::Load(path);
  ASSERT_TRUE(engine.ok()) << engine.status();
  auto in = model::EncodeScene(*scene.region, scene.window, AllTracks(scene.window), config);
  ASSERT_TRUE(in.ok());
  ExpectParity(engine->weights(), *in, scene.window);
  // And the exported weights are the twin's own: forward passes agree.
  auto eigen = model::NetworkForward(engine->weights(), *in);
  const model::SceneInput* inputs[] = {&*in};
  auto twin = net->Forward(*StackScenes(inputs));
  ASSERT_TRUE(twin.ok());
  EXPECT_LT(MaxAbsDiff(twin->goal_logits, eigen->goal_logits.data(), in->num_nodes()), kTolerance);
  // Engine::Predict runs end to end on the exported file.
  auto p = engine->Predict(scene.window, *scene.store, AllTracks(scene.window));
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->actors.size(), scene.window.tracks.size());
}


// The batch's loss and every parameter's gradient, native against autograd.
void ExpectTrainingParity(const model::ModelConfig& config,
                          const std::vector<const TrainingSample*>& batch, uint64_t seed) {
  auto net = TorchNetwork::Create(config, 11);
  ASSERT_TRUE(net.ok()) << net.status();
  const model::NetworkWeights w = net->ToWeights();
  auto terms = ComputeLoss(*net, batch, {}, seed);
  ASSERT_TRUE(terms.ok()) << terms.status();
  terms->total.backward();
  model::NetworkWeights grad = model::ZerosLike(w);
  auto native = NativeLossAndGradient(w, batch, {}, seed, 2, grad);
  ASSERT_TRUE(native.ok()) << native.status();
  const double torch_loss = terms->total.item<double>();
  EXPECT_NEAR(native->loss.total, torch_loss, 1e-5 * std::max(1.0, std::abs(torch_loss)));
  EXPECT_NEAR(native->loss.cls, terms->cls, 1e-5 * std::max(1.0, std::abs(terms->cls)));
  EXPECT_NEAR(native->loss.reg, terms->reg, 1e-5 * std::max(1.0, std::abs(terms->reg)));
  EXPECT_NEAR(native->loss.refine, terms->refine, 1e-5 * std::max(1.0, std::abs(terms->refine)));
  EXPECT_EQ(native->counts.positives, terms->positives);
  EXPECT_EQ(native->counts.negatives, terms->negatives);
  EXPECT_EQ(native->counts.refine_items, terms->refined);
  std::vector<model::ParamRef> refs = grad.Parameters();
  ASSERT_EQ(refs.size(), net->parameters().size());
  double worst_relative = 0;
  for (size_t k = 0; k < refs.size(); ++k) {
    const torch::Tensor g = net->parameters()[k].tensor.grad();
    ASSERT_TRUE(g.defined()) << refs[k].name;
    const torch::Tensor c = g.detach().contiguous();
    const std::vector<float> mine = model::WriteTorchLayout(refs[k]);
    ASSERT_EQ(static_cast<int64_t>(mine.size()), c.numel()) << refs[k].name;
    double scale = 0, diff = 0;
    for (int64_t i = 0; i < c.numel(); ++i) {
      scale = std::max(scale, std::abs(double(c.data_ptr<float>()[i])));
      diff = std::max(diff, std::abs(double(c.data_ptr<float>()[i]) - mine[i]));
    }
    EXPECT_LE(diff, 1e-4 * std::max(scale, 1e-3)) << refs[k].name << " (largest " << scale << ")";
    worst_relative = std::max(worst_relative, diff / std::max(scale, 1e-3));
  }
  std::printf("  loss %.6f (native %.6f); %zu gradients, worst |native - autograd| %.2e of the "
              "tensor's largest\n",
              torch_loss, native->loss.total, refs.size(), worst_relative);
}

TEST(ParityTest, NativeLossAndGradientsMatchAutogradOnTheFixture) {
  model::ModelConfig config;
  const TrainingSample a = lanercnn::testing::FixtureSample("parity_grad_a", config);
  const TrainingSample b = lanercnn::testing::FixtureSample("parity_grad_b", config);
  ExpectTrainingParity(config, {&a, &b}, 5);
  model::ModelConfig ablated;
  ablated.use_interactor = false;
  ablated.use_shortcut = false;
  const TrainingSample c = lanercnn::testing::FixtureSample("parity_grad_c", ablated);
  ExpectTrainingParity(ablated, {&c}, 6);
}

TEST(ParityTest, NativeLossAndGradientsMatchAutogradOnARealWindow) {
  std::string why;
  model::ModelConfig config;
  auto scene = lanercnn::testing::InteractionScene("parity_grad_real", &why, config);
  if (!scene) GTEST_SKIP() << why;
  auto s = BuildSample(*scene->region, scene->window, config, {});
  ASSERT_TRUE(s.ok()) << s.status();
  if (s->labels.empty()) GTEST_SKIP() << "the busiest window supervises no actor";
  ExpectTrainingParity(config, {&*s}, 7);
}

}  // namespace
}  // namespace lanercnn::train
