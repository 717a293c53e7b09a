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
#include "lanercnn/train/adam.h"
#include "lanercnn/train/checkpoint.h"
#include "lanercnn/train/objective.h"
#include "lanercnn/train/torch_network.h"
#include "lanercnn/train/train_config.h"
#include "lanercnn/train/trainer.h"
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

TEST(TrainConfigTest, StrictJsonWithDefaults) {
  auto c = TrainConfig::FromJson(R"({"epochs": 3, "lr_decay_epochs": [2], "model": {"use_interactor": false}})");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->epochs, 3);
  EXPECT_FALSE(c->model.use_interactor);
  EXPECT_DOUBLE_EQ(c->LearningRateAt(1), 1e-3);
  EXPECT_DOUBLE_EQ(c->LearningRateAt(2), 1e-4);
  auto again = TrainConfig::FromJson(c->ToJson());
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->ToJson(), c->ToJson());
  EXPECT_EQ(TrainConfig::FromJson(R"({"epoch": 3})").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(TrainConfig::FromJson(R"({"epochs": "3"})").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(TrainConfig::FromJson(R"({"model": {"chanels": 3}})").status().code(),
            absl::StatusCode::kInvalidArgument);
}

// A data folder holding one INTERACTION recording (linked), and split files
// that put it in both splits, for an end-to-end run of the training loop.
struct TinyData {
  std::filesystem::path data, splits, work;
};
std::optional<TinyData> MakeTinyData(const std::string& name) {
  auto recordings = scenes::ListRecordings(lanercnn::testing::DataDir(), scenes::Source::kInteraction);
  if (!recordings.ok() || recordings->empty()) return std::nullopt;
  const scenes::Recording& r = recordings->front();
  TinyData t;
  t.work = lanercnn::testing::MakeTempDir(name);
  t.data = t.work / "data";
  t.splits = t.work / "splits";
  const auto location = r.path.parent_path().filename();
  std::filesystem::create_directories(t.data / "interaction/recorded_trackfiles" / location);
  std::filesystem::create_directories(t.data / "interaction/maps");
  std::filesystem::create_directories(t.splits);
  std::filesystem::create_symlink(r.path, t.data / "interaction/recorded_trackfiles" / location / r.path.filename());
  std::filesystem::create_symlink(r.map_path, t.data / "interaction/maps" / r.map_path.filename());
  // SplitTable: one "<split> <id>" per line; listing it as train is enough,
  // and the val set is drawn from the same recording through its own file.
  std::ofstream(t.splits / "interaction.txt") << "train " << r.recording_id << "\n";
  return t;
}

TEST(TrainerTest, ResumedRunEqualsAnUninterruptedOne) {
  LANERCNN_REQUIRE_DATA("interaction/recorded_trackfiles");
  auto tiny = MakeTinyData("trainer_resume");
  if (!tiny) GTEST_SKIP() << "no INTERACTION recording";
  TrainConfig c;
  c.data_dir = tiny->data.string();
  c.splits_dir = tiny->splits.string();
  c.map_store = (tiny->work / "maps.db").string();
  c.cache_dir = (tiny->work / "cache").string();
  c.max_train_windows = 6;
  c.val_windows = 0;
  c.epochs = 2;
  c.batch_windows = 2;
  c.threads = 1;
  c.checkpoint_minutes = 0;
  c.log_every_steps = 1;
  // The whole run: 2 epochs x 3 steps.
  c.out_dir = (tiny->work / "straight").string();
  RunOptions straight;
  ASSERT_TRUE(RunTraining(c, straight).ok());
  // Stopped after 4 steps (inside epoch 1), then resumed.
  c.out_dir = (tiny->work / "resumed").string();
  RunOptions part;
  part.max_steps = 4;
  ASSERT_TRUE(RunTraining(c, part).ok());
  RunOptions rest;
  rest.resume = true;
  std::vector<std::string> lines;
  rest.log = [&](const std::string& l) { lines.push_back(l); };
  ASSERT_TRUE(RunTraining(c, rest).ok());
  bool said = false;
  for (const std::string& l : lines) said = said || l.find("resumed from") != std::string::npos;
  EXPECT_TRUE(said);
  auto a = model::SafetensorsFile::Load((tiny->work / "straight/final.safetensors").string());
  auto b = model::SafetensorsFile::Load((tiny->work / "resumed/final.safetensors").string());
  ASSERT_TRUE(a.ok() && b.ok());
  for (const model::TensorSpec& spec : model::ExpectedTensors(model::ModelConfig{})) {
    EXPECT_EQ(*a->ReadFloats(spec.name, spec.shape), *b->ReadFloats(spec.name, spec.shape))
        << spec.name;
  }
  // The exported weights serve.
  EXPECT_TRUE(model::Engine::Load((tiny->work / "resumed/final.safetensors").string()).ok());
}

TEST(TrainerTest, ValidatesOncePerStepUnderTheEpochItEnds) {
  LANERCNN_REQUIRE_DATA("interaction/recorded_trackfiles");
  auto tiny = MakeTinyData("trainer_val");
  if (!tiny) GTEST_SKIP() << "no INTERACTION recording";
  // The same recording once more under another id, listed as val.
  auto recordings = scenes::ListRecordings(lanercnn::testing::DataDir(), scenes::Source::kInteraction);
  ASSERT_TRUE(recordings.ok() && !recordings->empty());
  const scenes::Recording& r = recordings->front();
  const auto location = r.path.parent_path().filename();
  std::filesystem::create_symlink(
      r.path, tiny->data / "interaction/recorded_trackfiles" / location / "vehicle_tracks_999.csv");
  std::ofstream(tiny->splits / "interaction.txt", std::ios::app)
      << "val " << location.string() << "/vehicle_tracks_999\n";
  TrainConfig c;
  c.data_dir = tiny->data.string();
  c.splits_dir = tiny->splits.string();
  c.map_store = (tiny->work / "maps.db").string();
  c.cache_dir = (tiny->work / "cache").string();
  c.out_dir = (tiny->work / "run").string();
  c.max_train_windows = 6;
  c.val_windows = 2;
  c.val_every_steps = 3;  // 3 steps per epoch: each epoch end is also a periodic validation.
  c.epochs = 2;
  c.batch_windows = 2;
  c.threads = 1;
  c.checkpoint_minutes = 0;
  c.log_every_steps = 100;
  RunOptions options;
  std::vector<std::string> lines;
  options.log = [&](const std::string& l) { lines.push_back(l); };
  ASSERT_TRUE(RunTraining(c, options).ok());
  std::vector<std::string> val_lines;
  std::ifstream val_log(tiny->work / "run/val.jsonl");
  for (std::string l; std::getline(val_log, l);) val_lines.push_back(l);
  ASSERT_EQ(val_lines.size(), 2u) << "one validation per step";
  EXPECT_THAT(val_lines[0], ::testing::HasSubstr(R"({"step": 3, "epoch": 0,)"));
  EXPECT_THAT(val_lines[1], ::testing::HasSubstr(R"({"step": 6, "epoch": 1,)"));
  auto said = [&](const std::string& text) {
    return std::any_of(lines.begin(), lines.end(),
                       [&](const std::string& l) { return l.find(text) != std::string::npos; });
  };
  EXPECT_TRUE(said("epoch 0 done (step 3)"));
  EXPECT_TRUE(said("epoch 1 done (step 6)"));
}

}  // namespace
}  // namespace lanercnn::train
