// The native training backend: its initial weights, its steps, and its
// checkpoints (written, read back, refused when they do not fit).
#include "native_backend.h"

#include <cmath>
#include <filesystem>

#include "gtest/gtest.h"
#include "lanercnn/model/bf16_products.h"
#include "lanercnn/model/safetensors.h"
#include "initial_weights.h"
#include "train/train_test_support.h"

namespace lanercnn::train {
namespace {

using lanercnn::testing::FixtureSample;

model::ModelConfig SmallConfig() {
  model::ModelConfig c;
  c.channels = 16;
  return c;
}

std::vector<std::vector<float>> Values(const model::NetworkWeights& w) {
  std::vector<std::vector<float>> out;
  for (const model::ParamRef& p : const_cast<model::NetworkWeights&>(w).Parameters()) {
    out.push_back(model::WriteTorchLayout(p));
  }
  return out;
}

std::unique_ptr<TrainingBackend> Backend(uint64_t seed, int threads = 1,
                                         const model::ModelConfig& config = SmallConfig(),
                                         MatmulPrecision precision = MatmulPrecision::kFp32) {
  auto b = MakeNativeBackend(config, seed, threads, precision);
  EXPECT_TRUE(b.ok()) << b.status();
  return b.ok() ? *std::move(b) : nullptr;
}

StepStats Step(TrainingBackend& b, const TrainingSample& s, uint64_t seed, double lr = 1e-3) {
  const TrainingSample* batch[] = {&s};
  StepOptions o;
  o.seed = seed;
  o.learning_rate = lr;
  auto r = b.Step(batch, o);
  EXPECT_TRUE(r.ok()) << r.status();
  return r.ok() ? *r : StepStats{};
}

TEST(InitialWeightsTest, PyTorchDefaultsFromTheSeed) {
  const model::ModelConfig c = SmallConfig();
  model::NetworkWeights w = InitialWeights(c, 7);
  std::map<std::string, int64_t> fan_in;
  for (const model::ParamRef& p : w.Parameters()) {
    if (p.layout == model::ParamLayout::kLinear) fan_in[p.name] = p.torch_shape[1];
    if (p.layout == model::ParamLayout::kConv1d) fan_in[p.name] = p.torch_shape[1] * p.torch_shape[2];
  }
  int gains = 0, biases = 0;
  for (const model::ParamRef& p : w.Parameters()) {
    const std::vector<float> v = model::WriteTorchLayout(p);
    const std::string stem = p.name.substr(0, p.name.rfind('.'));
    int64_t fan = 0;
    if (fan_in.count(p.name)) fan = fan_in[p.name];
    if (fan_in.count(stem + ".weight")) fan = fan_in[stem + ".weight"];
    if (fan == 0) {
      // A norm layer: gain 1, bias 0.
      const float want = p.name.ends_with(".weight") ? 1.f : 0.f;
      for (float x : v) ASSERT_EQ(x, want) << p.name;
      ++gains;
      continue;
    }
    const float bound = 1.f / std::sqrt(static_cast<float>(fan));
    float largest = 0;
    for (float x : v) largest = std::max(largest, std::abs(x));
    EXPECT_LE(largest, bound) << p.name;
    if (v.size() >= 64) {
      EXPECT_GT(largest, 0.8f * bound) << p.name << " fills its range";
    }
    if (p.layout == model::ParamLayout::kVector) ++biases;
  }
  EXPECT_GT(gains, 0);
  EXPECT_GT(biases, 0);
  EXPECT_EQ(Values(InitialWeights(c, 7)), Values(w));
  EXPECT_NE(Values(InitialWeights(c, 8)), Values(w));
}

TEST(NativeBackendTest, StepsFitOneWindowAndThreadsDoNotChangeTheWeights) {
  const TrainingSample s = FixtureSample("native_backend_fit", SmallConfig());
  auto one = Backend(3, 1);
  auto two = Backend(3, 2);
  EXPECT_EQ(Values(one->Weights()), Values(InitialWeights(SmallConfig(), 3)));
  const double first = Step(*one, s, 1, 3e-3).loss.total;
  Step(*two, s, 1, 3e-3);
  double last = first;
  for (int i = 2; i <= 30; ++i) {
    const StepStats st = Step(*one, s, i, 3e-3);
    EXPECT_TRUE(st.updated);
    EXPECT_GT(st.counts.positives, 0);
    last = st.loss.total;
    Step(*two, s, i, 3e-3);
  }
  EXPECT_LT(last, 0.5 * first) << "first " << first << " last " << last;
  // One window: one share, whatever the thread count.
  EXPECT_EQ(Values(one->Weights()), Values(two->Weights()));
}

TEST(NativeBackendTest, ACheckpointResumesExactlyWhereItStopped) {
  const TrainingSample s = FixtureSample("native_backend_resume", SmallConfig());
  const std::string path =
      (lanercnn::testing::MakeTempDir("native_backend_resume") / "ckpt.safetensors").string();
  auto straight = Backend(4);
  for (int i = 0; i < 6; ++i) Step(*straight, s, 100 + i);

  auto first = Backend(4);
  for (int i = 0; i < 3; ++i) Step(*first, s, 100 + i);
  TrainerState state;
  state.step = 3;
  state.epoch = 1;
  state.position = 12;
  state.best_val = 2.5;
  state.best_step = 2;
  state.train_seconds = 1.25;
  state.windows_seen = 12;
  ASSERT_TRUE(first->SaveCheckpoint(path, state).ok());

  auto resumed = Backend(99);  // Other initial weights: all of them must come from the file.
  TrainerState loaded;
  ASSERT_TRUE(resumed->LoadCheckpoint(path, loaded).ok());
  EXPECT_EQ(loaded.ToJson(), state.ToJson());
  EXPECT_EQ(Values(resumed->Weights()), Values(first->Weights()));
  for (int i = 3; i < 6; ++i) Step(*resumed, s, 100 + i);
  // Adam's moments and step count came back too, or these would differ.
  EXPECT_EQ(Values(resumed->Weights()), Values(straight->Weights()));
}

TEST(NativeBackendTest, ABf16RunResumesExactlyFromItsFp32Checkpoint) {
  if (!model::Bf16ProductsSupported()) {
    GTEST_SKIP() << "this CPU has no AVX-512 BF16 (avx512_bf16): bf16 runs fp32 here";
  }
  const TrainingSample s = FixtureSample("native_backend_bf16", SmallConfig());
  const std::string path =
      (lanercnn::testing::MakeTempDir("native_backend_bf16") / "ckpt.safetensors").string();
  const auto bf16 = MatmulPrecision::kBf16;
  auto straight = Backend(4, 1, SmallConfig(), bf16);
  auto fp32 = Backend(4);
  for (int i = 0; i < 6; ++i) {
    Step(*straight, s, 100 + i);
    Step(*fp32, s, 100 + i);
  }
  EXPECT_NE(Values(straight->Weights()), Values(fp32->Weights())) << "bf16 did not run";
  // Weights() is fp32 without bf16 copies: what validation and serving get.
  EXPECT_EQ(model::CountBf16Products(straight->Weights()), 0);

  auto first = Backend(4, 1, SmallConfig(), bf16);
  for (int i = 0; i < 3; ++i) Step(*first, s, 100 + i);
  TrainerState state;
  state.step = 3;
  ASSERT_TRUE(first->SaveCheckpoint(path, state).ok());
  // Other initial weights, packed: the copies must be made again from the file's.
  auto resumed = Backend(99, 1, SmallConfig(), bf16);
  TrainerState loaded;
  ASSERT_TRUE(resumed->LoadCheckpoint(path, loaded).ok());
  EXPECT_EQ(Values(resumed->Weights()), Values(first->Weights()));
  for (int i = 3; i < 6; ++i) Step(*resumed, s, 100 + i);
  EXPECT_EQ(Values(resumed->Weights()), Values(straight->Weights()));
  // The checkpoint holds the fp32 master weights: an fp32 run reads it as they were.
  auto switched = Backend(98);
  ASSERT_TRUE(switched->LoadCheckpoint(path, loaded).ok());
  EXPECT_EQ(Values(switched->Weights()), Values(first->Weights()));
}

TEST(NativeBackendTest, CheckpointsThatDoNotFitAreRefusedAndChangeNothing) {
  const std::filesystem::path dir = lanercnn::testing::MakeTempDir("native_backend_refuse");
  auto saved = Backend(5);
  ASSERT_TRUE(saved->SaveCheckpoint((dir / "ckpt.safetensors").string(), {}).ok());

  model::ModelConfig other = SmallConfig();
  other.use_interactor = false;
  auto wrong = Backend(6, 1, other);
  const auto before = Values(wrong->Weights());
  TrainerState state;
  absl::Status s = wrong->LoadCheckpoint((dir / "ckpt.safetensors").string(), state);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_NE(s.message().find("model config"), std::string::npos) << s;
  EXPECT_EQ(Values(wrong->Weights()), before);

  // Served weights are not a checkpoint: no moments, no trainer state.
  model::SafetensorsWriter writer;
  model::NetworkWeights w = saved->Weights();
  ASSERT_TRUE(w.AddTo(writer).ok());
  ASSERT_TRUE(writer.Write((dir / "weights.safetensors").string()).ok());
  auto target = Backend(7);
  const auto target_before = Values(target->Weights());
  s = target->LoadCheckpoint((dir / "weights.safetensors").string(), state);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_NE(s.message().find("not a trainer checkpoint"), std::string::npos) << s;
  EXPECT_EQ(Values(target->Weights()), target_before);

  EXPECT_FALSE(target->LoadCheckpoint((dir / "missing.safetensors").string(), state).ok());
  EXPECT_EQ(MakeNativeBackend(SmallConfig(), 1, 0).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(NativeBackendTest, SetWeightsTakesOnlyTheRunsConfig) {
  auto b = Backend(8);
  model::NetworkWeights fine = InitialWeights(SmallConfig(), 9);
  ASSERT_TRUE(b->SetWeights(fine).ok());
  EXPECT_EQ(Values(b->Weights()), Values(fine));
  model::ModelConfig other = SmallConfig();
  other.channels = 8;
  EXPECT_EQ(b->SetWeights(InitialWeights(other, 9)).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Values(b->Weights()), Values(fine));
}

}  // namespace
}  // namespace lanercnn::train
