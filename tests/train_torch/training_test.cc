// The objective, the optimiser, checkpoints and the training loop.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include <torch/torch.h>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/model/engine.h"
#include "lanercnn/model/safetensors.h"
#include "adam.h"
#include "checkpoint.h"
#include "initial_weights.h"
#include "native_backend.h"
#include "objective.h"
#include "lanercnn/train/torch_network.h"
#include "train_config.h"
#include "trainer.h"
#include "train/train_test_support.h"

namespace lanercnn::train {
namespace {

using lanercnn::testing::FixtureSample;

std::vector<torch::Tensor> Tensors(const TorchNetwork& net) {
  std::vector<torch::Tensor> out;
  for (const NamedTensor& p : net.parameters()) out.push_back(p.tensor);
  return out;
}

double Step(const TorchNetwork& net, Adam& adam, const TrainingSample& s, uint64_t seed,
            double lr = 1e-3) {
  const TrainingSample* batch[] = {&s};
  auto terms = ComputeLoss(net, batch, {}, seed);
  EXPECT_TRUE(terms.ok()) << terms.status();
  adam.ZeroGrad();
  terms->total.backward();
  adam.Step(lr);
  return terms->total.item<double>();
}

TEST(ObjectiveTest, TermsAreFiniteAndCountTheSupervisedActors) {
  const TrainingSample s = FixtureSample("objective_terms");
  auto net = TorchNetwork::Create(model::ModelConfig{}, 1);
  ASSERT_TRUE(net.ok());
  const TrainingSample* batch[] = {&s, &s};  // A batch stacks its windows.
  auto terms = ComputeLoss(*net, batch, {}, 9);
  ASSERT_TRUE(terms.ok()) << terms.status();
  EXPECT_EQ(terms->positives, 2 * static_cast<int64_t>(s.labels.size()));
  EXPECT_EQ(terms->refined, terms->positives);
  EXPECT_GT(terms->negatives, 0);
  EXPECT_EQ(terms->nodes, 2 * s.input.num_nodes());
  for (double v : {terms->cls, terms->reg, terms->refine}) {
    EXPECT_TRUE(std::isfinite(v));
    EXPECT_GT(v, 0.0);
  }
  EXPECT_NEAR(terms->total.item<double>(), terms->cls + 0.5 * terms->reg + 0.2 * terms->refine,
              1e-4);
  // Without the refinement head there is no refinement term.
  model::ModelConfig c;
  c.use_refinement = false;
  auto plain = TorchNetwork::Create(c, 1);
  ASSERT_TRUE(plain.ok());
  auto t2 = ComputeLoss(*plain, batch, {}, 9);
  ASSERT_TRUE(t2.ok()) << t2.status();
  EXPECT_EQ(t2->refined, 0);
  EXPECT_EQ(t2->refine, 0.0);
}

TEST(ObjectiveTest, AFewAdamStepsReduceTheLossOnOneWindow) {
  const TrainingSample s = FixtureSample("objective_steps");
  auto net = TorchNetwork::Create(model::ModelConfig{}, 2);
  ASSERT_TRUE(net.ok());
  Adam adam(Tensors(*net));
  const double first = Step(*net, adam, s, 0);
  double last = first;
  for (int i = 1; i < 40; ++i) last = Step(*net, adam, s, 0);
  EXPECT_LT(last, 0.5 * first) << "first " << first << " last " << last;
}

TEST(AdamTest, MatchesTorchOptimAdam) {
  torch::manual_seed(0);
  torch::Tensor a = torch::randn({5, 3}).set_requires_grad(true);
  torch::Tensor b = a.detach().clone().set_requires_grad(true);
  Adam ours({a});
  torch::optim::Adam theirs({b}, torch::optim::AdamOptions(0.01));
  for (int i = 0; i < 5; ++i) {
    ours.ZeroGrad();
    (a * a * a).sum().backward();
    ours.Step(0.01);
    theirs.zero_grad();
    (b * b * b).sum().backward();
    theirs.step();
  }
  EXPECT_LT((a - b).abs().max().item<float>(), 1e-6);
}

TEST(CheckpointTest, SaveAndResumeGiveTheSameContinuation) {
  const TrainingSample s = FixtureSample("checkpoint_resume");
  const std::string path =
      (lanercnn::testing::MakeTempDir("checkpoint_resume_files") / "ckpt.safetensors").string();
  // Straight through: 6 steps.
  auto straight = TorchNetwork::Create(model::ModelConfig{}, 4);
  ASSERT_TRUE(straight.ok());
  Adam adam_a(Tensors(*straight));
  for (int i = 0; i < 6; ++i) Step(*straight, adam_a, s, 100 + i);
  // 3 steps, checkpoint, a fresh network and optimiser, resume, 3 more.
  auto first = TorchNetwork::Create(model::ModelConfig{}, 4);
  ASSERT_TRUE(first.ok());
  Adam adam_b(Tensors(*first));
  for (int i = 0; i < 3; ++i) Step(*first, adam_b, s, 100 + i);
  TrainerState state;
  state.step = 3;
  state.epoch = 1;
  state.position = 12;
  state.best_val = 2.5;
  ASSERT_TRUE(SaveCheckpoint(path, *first, adam_b, state).ok());
  auto resumed = TorchNetwork::Create(model::ModelConfig{}, 99);  // Different initial weights.
  ASSERT_TRUE(resumed.ok());
  Adam adam_c(Tensors(*resumed));
  TrainerState loaded;
  ASSERT_TRUE(LoadCheckpoint(path, *resumed, adam_c, loaded).ok());
  EXPECT_EQ(loaded.step, 3);
  EXPECT_EQ(loaded.epoch, 1);
  EXPECT_EQ(loaded.position, 12);
  EXPECT_EQ(loaded.best_val, 2.5);
  EXPECT_EQ(adam_c.steps(), 3);
  for (int i = 3; i < 6; ++i) Step(*resumed, adam_c, s, 100 + i);
  EXPECT_EQ(ParameterValues(*resumed), ParameterValues(*straight));
  // A checkpoint of another config is refused.
  model::ModelConfig other;
  other.use_interactor = false;
  auto wrong = TorchNetwork::Create(other, 1);
  Adam adam_d(Tensors(*wrong));
  EXPECT_EQ(LoadCheckpoint(path, *wrong, adam_d, loaded).code(),
            absl::StatusCode::kInvalidArgument);
}


TEST(CheckpointTest, BothBackendsStartFromTheSameWeightsAndReadEachOthersCheckpoints) {
  const model::ModelConfig config;
  auto twin = TorchNetwork::Create(config, 21);
  ASSERT_TRUE(twin.ok());
  model::NetworkWeights a = twin->ToWeights(), b = InitialWeights(config, 21);
  std::vector<model::ParamRef> pa = a.Parameters(), pb = b.Parameters();
  for (size_t k = 0; k < pa.size(); ++k) {
    EXPECT_EQ(model::WriteTorchLayout(pa[k]), model::WriteTorchLayout(pb[k])) << pa[k].name;
  }
  const TrainingSample s = FixtureSample("checkpoint_cross");
  Adam adam(Tensors(*twin));
  for (int i = 0; i < 2; ++i) Step(*twin, adam, s, 40 + i);
  const std::string path =
      (lanercnn::testing::MakeTempDir("checkpoint_cross") / "ckpt.safetensors").string();
  TrainerState state;
  state.step = 2;
  ASSERT_TRUE(SaveCheckpoint(path, *twin, adam, state).ok());
  auto native = MakeNativeBackend(config, 1, 1);
  ASSERT_TRUE(native.ok());
  TrainerState loaded;
  ASSERT_TRUE((*native)->LoadCheckpoint(path, loaded).ok());
  EXPECT_EQ(loaded.step, 2);
  model::NetworkWeights from_torch = twin->ToWeights(), from_native = (*native)->Weights();
  std::vector<model::ParamRef> pt = from_torch.Parameters(), pn = from_native.Parameters();
  for (size_t k = 0; k < pt.size(); ++k) {
    EXPECT_EQ(model::WriteTorchLayout(pt[k]), model::WriteTorchLayout(pn[k])) << pt[k].name;
  }
}

}  // namespace
}  // namespace lanercnn::train
