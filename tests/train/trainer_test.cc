// The training loop on the native backend: configs, a run stopped and
// resumed against one run straight through, validation and its log, and the
// backends a build offers.
#include "trainer.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/model/engine.h"
#include "lanercnn/model/safetensors.h"
#include "lanercnn/scenes/dataset.h"
#include "sample_cache.h"
#include "train_config.h"
#include "test_support.h"

namespace lanercnn::train {
namespace {

TEST(TrainConfigTest, BackendIsNativeByDefaultAndNamed) {
  auto c = TrainConfig::FromJson("{}");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->backend, "native");
  auto t = TrainConfig::FromJson(R"({"backend": "torch"})");
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->backend, "torch");
  auto bad = TrainConfig::FromJson(R"({"backend": "tpu"})");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.status().message()), ::testing::HasSubstr("\"backend\""));
}

TEST(TrainConfigTest, MatmulPrecisionIsFp32ByDefaultAndNamed) {
  auto c = TrainConfig::FromJson("{}");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->matmul_precision, "fp32");
  auto b = TrainConfig::FromJson(R"({"matmul_precision": "bf16"})");
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_EQ(b->matmul_precision, "bf16");
  auto again = TrainConfig::FromJson(b->ToJson());
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->matmul_precision, "bf16");
  auto bad = TrainConfig::FromJson(R"({"matmul_precision": "fp16"})");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.status().message()), ::testing::HasSubstr("\"matmul_precision\""));
}

// A second-seed control trains on the first seed's samples (the same cache
// key and window sample) while its initialisation and order change.
TEST(TrainConfigTest, DataSeedKeepsAnotherSeedsSamples) {
  auto with_seeds = [](const char* seeds) {
    return TrainConfig::FromJson(absl::StrCat(
        R"({"sources": ["interaction"], "max_train_windows": 100, "max_supervised_actors": 8,
            "history_truncation_probability": 0.5, )",
        seeds, "}"));
  };
  auto first = with_seeds(R"("seed": 1)");
  auto control = with_seeds(R"("seed": 2, "data_seed": 1)");
  auto other = with_seeds(R"("seed": 2)");
  ASSERT_TRUE(first.ok() && control.ok() && other.ok()) << control.status();
  EXPECT_EQ(first->DataSeed(), 1u);
  EXPECT_EQ(control->DataSeed(), 1u);
  EXPECT_EQ(other->DataSeed(), 2u);
  auto key = [](const TrainConfig& c) {
    auto spec = TrainSetSpec(c);
    EXPECT_TRUE(spec.ok()) << spec.status();
    return std::pair(CacheKey(spec->model, spec->windows, spec->samples), spec->seed);
  };
  EXPECT_EQ(key(*control), key(*first));
  EXPECT_NE(key(*other).first, key(*first).first);
  EXPECT_NE(key(*other).second, key(*first).second);
  auto again = TrainConfig::FromJson(control->ToJson());
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->data_seed, 1);
  EXPECT_EQ(TrainConfig::FromJson(R"({"data_seed": -2})").status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(TrainerTest, ATorchConfigWithoutTheTorchBackendSaysHowToGetIt) {
  TrainConfig c;
  c.backend = "torch";
  auto b = MakeBackend(c, nullptr);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(b.status().message()), ::testing::HasSubstr("LANERCNN_BUILD_TRAINER"));
  c.backend = "native";
  EXPECT_TRUE(MakeBackend(c, nullptr).ok());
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
  // The metrics are eval's, per source too: the six lanercnn-eval reports.
  for (const char* key : {"minADE1", "minFDE1", "MR1", "minADE6", "minFDE6", "MR6",
                          "brier_minFDE6", "interaction_MR6"}) {
    EXPECT_THAT(val_lines[1], ::testing::HasSubstr(std::string("\"") + key + "\":")) << key;
  }
  EXPECT_THAT(val_lines[1], ::testing::HasSubstr(R"("sources":{"interaction":{)"));
  auto said = [&](const std::string& text) {
    return std::any_of(lines.begin(), lines.end(),
                       [&](const std::string& l) { return l.find(text) != std::string::npos; });
  };
  EXPECT_TRUE(said("epoch 0 done (step 3)"));
  EXPECT_TRUE(said("epoch 1 done (step 6)"));
}

}  // namespace
}  // namespace lanercnn::train
