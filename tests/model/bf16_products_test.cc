// PackBf16Products: which products it moves to the bf16 kernel, the network's
// outputs and gradients through it (close to fp32, the same bits with or
// without a tape and at any thread count), and the paths that must stay
// fp32 exactly: the fallback when the kernel is off, and copies of packed
// weights (what validation and serving get).
#include "lanercnn/model/bf16_products.h"

#include <omp.h>

#include <algorithm>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "bf16_gemm.h"
#include "gtest/gtest.h"
#include "lanercnn/model/network.h"
#include "lanercnn/model/scene_input.h"
#include "model/model_test_scene.h"

namespace lanercnn::model {
namespace {

using lanercnn::testing::RandomRefinePairs;
using lanercnn::testing::RandomSceneInput;

#define SKIP_WITHOUT_BF16()                                                                    \
  if (!Bf16ProductsSupported()) {                                                              \
    GTEST_SKIP() << "this CPU has no AVX-512 BF16 (avx512_bf16): the products stay fp32 here"; \
  }

// The product's channels and relations with fewer blocks, so the test stays
// quick; 700 nodes make several LaneConv row chunks.
ModelConfig TestConfig() {
  ModelConfig c;
  c.encoder_blocks = 1;
  c.decoder_blocks = 1;
  c.interactor_convs = 2;
  return c;
}

struct Pass {
  NetworkOutput out;
  RowMatrix refined;
  std::vector<std::vector<float>> grads;  // Parameters() order.
};

// Forward (taped), refinement, and backward of fixed random output gradients.
Pass RunPass(const NetworkWeights& w, const SceneInput& input, const PoolPairs& pairs, int items) {
  Pass p;
  NetworkTape<float> tape;
  auto out = NetworkForward(w, input, &tape);
  EXPECT_TRUE(out.ok()) << out.status();
  if (!out.ok()) return p;
  p.out = *std::move(out);
  RefineTape<float> refine;
  p.refined = RefineForward(w, p.out.node_features, pairs, items, &refine);
  std::mt19937 rng(7);
  std::normal_distribution<float> normal;
  auto random = [&](Eigen::Index rows, Eigen::Index cols) {
    RowMatrix m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
    return m;
  };
  const RowMatrix d_logits = random(input.num_nodes(), 1);
  const RowMatrix d_residuals = random(input.num_nodes(), 4);
  const RowMatrix d_refined = random(items, 2 * w.config.future_steps);
  NetworkWeights grad = ZerosLike(w);
  auto d_nodes = RefineBackward(w, p.out.node_features, pairs, items, refine, d_refined, grad);
  EXPECT_TRUE(d_nodes.ok()) << d_nodes.status();
  if (!d_nodes.ok()) return p;
  const Eigen::VectorXf logits_grad = Eigen::Map<const Eigen::VectorXf>(d_logits.data(), d_logits.rows());
  EXPECT_TRUE(NetworkBackward(w, input, tape, logits_grad, d_residuals, *d_nodes, grad).ok());
  for (const ParamRef& r : grad.Parameters()) {
    const float* data = r.vector != nullptr ? r.vector->data() : r.matrix->data();
    const Eigen::Index size = r.vector != nullptr ? r.vector->size() : r.matrix->size();
    p.grads.emplace_back(data, data + size);
  }
  return p;
}

template <typename A, typename B>
bool SameBits(const A& a, const B& b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), static_cast<size_t>(a.size()) * sizeof(float)) == 0;
}

void ExpectSameBits(const Pass& a, const Pass& b) {
  EXPECT_TRUE(SameBits(a.out.node_features, b.out.node_features));
  EXPECT_TRUE(SameBits(a.out.goal_logits, b.out.goal_logits));
  EXPECT_TRUE(SameBits(a.out.goal_residuals, b.out.goal_residuals));
  EXPECT_TRUE(SameBits(a.refined, b.refined));
  ASSERT_EQ(a.grads.size(), b.grads.size());
  for (size_t i = 0; i < a.grads.size(); ++i) {
    EXPECT_TRUE(SameBits(a.grads[i], b.grads[i])) << "gradient tensor " << i;
  }
}

template <typename A, typename B>
double RelativeError(const A& got, const B& want) {
  double diff = 0, norm = 0;
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(want.size()); ++i) {
    const double w = want.data()[i], g = got.data()[i];
    diff += (g - w) * (g - w);
    norm += w * w;
  }
  return norm > 0 ? std::sqrt(diff / norm) : std::sqrt(diff);
}

class Bf16ProductsTest : public ::testing::Test {
 protected:
  const ModelConfig config = TestConfig();
  const NetworkWeights fp32 = NetworkWeights::Random(config, 11);
  const SceneInput input = RandomSceneInput(config, {300, 0, 400}, 12);
  const int items = 20;
  const PoolPairs pairs = RandomRefinePairs(input, items, 13);
};

TEST_F(Bf16ProductsTest, EveryProductButTheNarrowHeadsIsPacked) {
  NetworkWeights w = fp32;
  if (!Bf16ProductsSupported()) {
    EXPECT_FALSE(PackBf16Products(w));
    EXPECT_EQ(CountBf16Products(w), 0);
    GTEST_SKIP() << "this CPU has no AVX-512 BF16 (avx512_bf16): nothing is packed";
  }
  ASSERT_TRUE(PackBf16Products(w));
  EXPECT_NE(w.input_fc1.bf16, nullptr);
  EXPECT_NE(w.encoder[0].convs[0].stacked_bf16, nullptr);
  EXPECT_NE(w.encoder[0].convs[0].out_bf16, nullptr);
  EXPECT_NE(w.encoder[0].shortcut.cnn[0].bf16, nullptr);
  EXPECT_NE(w.gather.a.fc1.bf16, nullptr);
  EXPECT_NE(w.refine_head.fc2.bf16, nullptr);  // 60 outputs: masked.
  EXPECT_EQ(w.cls_head.fc2.bf16, nullptr);     // 1 output.
  EXPECT_EQ(w.reg_head.fc2.bf16, nullptr);     // 4 outputs.
  const int packed = CountBf16Products(w);
  EXPECT_GT(packed, 30);
  // Copies own other storage, gradient holders drop the copies, and Drop
  // ends the mode.
  const NetworkWeights copy = w;
  EXPECT_EQ(CountBf16Products(copy), 0);
  const NetworkWeights zeros = ZerosLike(w);
  EXPECT_EQ(zeros.input_fc1.bf16, nullptr);
  EXPECT_EQ(CountBf16Products(w), packed);
  DropBf16Products(w);
  EXPECT_EQ(CountBf16Products(w), 0);
  EXPECT_EQ(w.encoder[0].convs[0].stacked_bf16, nullptr);
}

// `w` with every weight scaled by 1 + 2e-3 n, n standard normal: about what
// rounding the weights to bf16 (8 bits, 2^-9 = 2e-3 relative) does to them.
NetworkWeights Perturbed(const NetworkWeights& w) {
  NetworkWeights moved = w;
  std::mt19937 rng(3);
  std::normal_distribution<float> normal;
  for (ParamRef& p : moved.Parameters()) {
    float* d = p.vector != nullptr ? p.vector->data() : p.matrix->data();
    const Eigen::Index n = p.vector != nullptr ? p.vector->size() : p.matrix->size();
    for (Eigen::Index i = 0; i < n; ++i) d[i] *= 1.f + 2e-3f * normal(rng);
  }
  return moved;
}

TEST_F(Bf16ProductsTest, OutputsAndGradientsAreAsCloseToFp32AsBf16RoundingAllows) {
  SKIP_WITHOUT_BF16();
  NetworkWeights bf16 = fp32;
  ASSERT_TRUE(PackBf16Products(bf16));
  const Pass want = RunPass(fp32, input, pairs, items), got = RunPass(bf16, input, pairs, items);
  // This random network on random input is ill-conditioned: perturbing its
  // fp32 weights by 2e-3 moves some gradient tensors by 10-30 % (the
  // shortcuts' LayerNorms and ReLUs). So each difference is measured against
  // that perturbation's, the yardstick of bf16's own rounding, and must stay
  // within 3x of it (measured: at most 1.5x; whole gradient 0.14 against 0.16).
  const Pass moved = RunPass(Perturbed(fp32), input, pairs, items);
  ASSERT_EQ(got.grads.size(), want.grads.size());
  auto expect_close = [](double bf16_error, double perturbed_error, const std::string& what) {
    EXPECT_LE(bf16_error, 3 * perturbed_error + 1e-2)
        << what << ": bf16 " << bf16_error << ", weights perturbed by 2e-3 " << perturbed_error;
  };
  expect_close(RelativeError(got.out.node_features, want.out.node_features),
               RelativeError(moved.out.node_features, want.out.node_features), "node features");
  expect_close(RelativeError(got.out.goal_logits, want.out.goal_logits),
               RelativeError(moved.out.goal_logits, want.out.goal_logits), "goal logits");
  expect_close(RelativeError(got.out.goal_residuals, want.out.goal_residuals),
               RelativeError(moved.out.goal_residuals, want.out.goal_residuals), "residuals");
  expect_close(RelativeError(got.refined, want.refined), RelativeError(moved.refined, want.refined),
               "refinement");
  EXPECT_LT(RelativeError(got.out.node_features, want.out.node_features), 2e-2);
  std::vector<ParamRef> names = const_cast<NetworkWeights&>(fp32).Parameters();
  for (size_t i = 0; i < want.grads.size(); ++i) {
    expect_close(RelativeError(got.grads[i], want.grads[i]),
                 RelativeError(moved.grads[i], want.grads[i]), names[i].name);
  }
  // And bf16 is really in use: the bits differ.
  EXPECT_FALSE(SameBits(got.out.node_features, want.out.node_features));
}

TEST_F(Bf16ProductsTest, TheSameBitsWithOrWithoutATapeAndAtAnyThreadCount) {
  SKIP_WITHOUT_BF16();
  NetworkWeights bf16 = fp32;
  ASSERT_TRUE(PackBf16Products(bf16));
  auto served = NetworkForward(bf16, input);
  ASSERT_TRUE(served.ok());
  const int default_threads = omp_get_max_threads();
  omp_set_num_threads(std::max(default_threads, 4));
  const Pass many = RunPass(bf16, input, pairs, items);
  omp_set_num_threads(1);
  const Pass one = RunPass(bf16, input, pairs, items);
  omp_set_num_threads(default_threads);
  ExpectSameBits(many, one);
  EXPECT_TRUE(SameBits(served->node_features, one.out.node_features));
  EXPECT_TRUE(SameBits(served->goal_logits, one.out.goal_logits));
}

TEST_F(Bf16ProductsTest, WithTheKernelOffPackedWeightsRunFp32Exactly) {
  NetworkWeights bf16 = fp32;
  PackBf16Products(bf16);
  const Pass want = RunPass(fp32, input, pairs, items);
  ScopedBf16DisableForTesting off;
  ExpectSameBits(RunPass(bf16, input, pairs, items), want);
}

TEST_F(Bf16ProductsTest, ACopyOfPackedWeightsRunsFp32Exactly) {
  NetworkWeights bf16 = fp32;
  PackBf16Products(bf16);
  const NetworkWeights copy = bf16;  // As the trainer hands weights to validation.
  ExpectSameBits(RunPass(copy, input, pairs, items), RunPass(fp32, input, pairs, items));
}

}  // namespace
}  // namespace lanercnn::model
