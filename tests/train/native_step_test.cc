// NativeLossAndGradient: the batch's loss and gradient on the engine's
// kernels — a directional derivative of the loss, determinism over threads,
// a few Adam steps that fit one window, and the step with bf16 products
// (close to fp32, bit-identical over threads).
#include "lanercnn/train/native_step.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "gtest/gtest.h"
#include "lanercnn/model/bf16_products.h"
#include "native_adam.h"
#include "train/train_test_support.h"

namespace lanercnn::train {
namespace {

using lanercnn::testing::FixtureSample;

model::ModelConfig SmallConfig(bool refinement) {
  model::ModelConfig c;
  c.channels = 16;
  c.use_refinement = refinement;
  return c;
}

Eigen::Map<const Eigen::VectorXf> Flat(const model::ParamRef& p) {
  return p.vector ? Eigen::Map<const Eigen::VectorXf>(p.vector->data(), p.vector->size())
                  : Eigen::Map<const Eigen::VectorXf>(p.matrix->data(), p.matrix->size());
}

double Dot(model::NetworkWeights& a, model::NetworkWeights& b) {
  double d = 0;
  std::vector<model::ParamRef> pa = a.Parameters(), pb = b.Parameters();
  for (size_t k = 0; k < pa.size(); ++k) {
    const float* x = pa[k].vector ? pa[k].vector->data() : pa[k].matrix->data();
    const float* y = pb[k].vector ? pb[k].vector->data() : pb[k].matrix->data();
    const Eigen::Index n = pa[k].vector ? pa[k].vector->size() : pa[k].matrix->size();
    for (Eigen::Index i = 0; i < n; ++i) d += static_cast<double>(x[i]) * y[i];
  }
  return d;
}

// w + step * direction.
model::NetworkWeights Moved(const model::NetworkWeights& w, model::NetworkWeights& direction,
                            float step) {
  model::NetworkWeights out = w;
  std::vector<model::ParamRef> po = out.Parameters(), pd = direction.Parameters();
  for (size_t k = 0; k < po.size(); ++k) {
    if (po[k].vector) {
      *po[k].vector += step * *pd[k].vector;
    } else {
      *po[k].matrix += step * *pd[k].matrix;
    }
  }
  return out;
}

TEST(NativeStepTest, TheGradientIsTheLossesDirectionalDerivative) {
  // Targets must not move with the weights for the loss to be
  // differentiable: without refinement (whose targets follow the predicted
  // goal) and with every negative kept (OHEM's ranking follows the logits),
  // they are fixed.
  const model::ModelConfig config = SmallConfig(false);
  LossOptions options;
  options.negative_fraction = 1.0;
  options.hardest_negatives = 1 << 30;
  const TrainingSample a = FixtureSample("native_step_a", config);
  const TrainingSample* batch[] = {&a, &a};
  const model::NetworkWeights w = model::NetworkWeights::Random(config, 3);
  model::NetworkWeights grad = model::ZerosLike(w);
  auto step = NativeLossAndGradient(w, batch, options, 7, 1, grad);
  ASSERT_TRUE(step.ok()) << step.status();
  EXPECT_EQ(step->counts.positives, 2 * static_cast<int64_t>(a.labels.size()));
  EXPECT_GT(step->counts.negatives, 0);
  EXPECT_EQ(step->counts.refine_items, 0);
  EXPECT_NEAR(step->loss.total, step->loss.cls + 0.5 * step->loss.reg, 1e-9);

  model::NetworkWeights direction = model::ZerosLike(w);
  std::mt19937 rng(5);
  std::normal_distribution<float> n(0.f, 1.f);
  for (model::ParamRef& p : direction.Parameters()) {
    float* d = p.vector ? p.vector->data() : p.matrix->data();
    const Eigen::Index size = p.vector ? p.vector->size() : p.matrix->size();
    for (Eigen::Index i = 0; i < size; ++i) d[i] = n(rng);
  }
  const float h = 1e-4f;
  auto loss_at = [&](float s) {
    model::NetworkWeights moved = Moved(w, direction, s);
    model::NetworkWeights unused = model::ZerosLike(w);
    auto r = NativeLossAndGradient(moved, batch, options, 7, 1, unused);
    EXPECT_TRUE(r.ok());
    return r->loss.total;
  };
  const double numeric = (loss_at(h) - loss_at(-h)) / (2.0 * h);
  const double analytic = Dot(grad, direction);
  EXPECT_NEAR(analytic, numeric, 2e-2 * std::abs(numeric) + 1e-3);
}

TEST(NativeStepTest, GradientsAreBitIdenticalAtAnyThreadCount) {
  const model::ModelConfig config = SmallConfig(true);
  const TrainingSample a = FixtureSample("native_step_b", config);
  const TrainingSample b = FixtureSample("native_step_c", config);
  const TrainingSample* batch[] = {&a, &b, &a};
  const model::NetworkWeights w = model::NetworkWeights::Random(config, 4);
  auto run = [&](int threads) {
    model::NetworkWeights g = model::ZerosLike(w);
    auto r = NativeLossAndGradient(w, batch, {}, 9, threads, g);
    EXPECT_TRUE(r.ok()) << r.status();
    EXPECT_GT(r->counts.refine_items, 0);
    return g;
  };
  model::NetworkWeights two = run(2), again = run(2), one = run(1), three = run(3);
  std::vector<model::ParamRef> p2 = two.Parameters(), pa = again.Parameters(),
                               p1 = one.Parameters(), p3 = three.Parameters();
  for (size_t k = 0; k < p2.size(); ++k) {
    const Eigen::Map<const Eigen::VectorXf> x = Flat(p2[k]), y = Flat(pa[k]), z = Flat(p1[k]),
                                            u = Flat(p3[k]);
    EXPECT_TRUE((x.array() == y.array()).all()) << p2[k].name;
    EXPECT_TRUE((x.array() == z.array()).all()) << p2[k].name << ": 2 threads against 1";
    EXPECT_TRUE((x.array() == u.array()).all()) << p2[k].name << ": 2 threads against 3";
  }
}

TEST(NativeStepTest, AFewAdamStepsFitOneWindow) {
  const model::ModelConfig config = SmallConfig(true);
  const TrainingSample a = FixtureSample("native_step_fit", config);
  const TrainingSample* batch[] = {&a};
  model::NetworkWeights w = model::NetworkWeights::Random(config, 1);
  NativeAdam adam(w);
  double first = 0, last = 0;
  for (int step = 0; step < 30; ++step) {
    model::NetworkWeights g = model::ZerosLike(w);
    auto r = NativeLossAndGradient(w, batch, {}, 11, 1, g);
    ASSERT_TRUE(r.ok()) << r.status();
    if (step == 0) first = r->loss.total;
    last = r->loss.total;
    NativeAdam::ClipGradNorm(g, 5.0);
    adam.Step(w, g, 3e-3);
  }
  EXPECT_LT(last, 0.7 * first) << first << " -> " << last;
}

// ||a - b|| / ||b|| over every tensor of one gradient holder's entry k.
double RelativeError(const model::ParamRef& a, const model::ParamRef& b) {
  const Eigen::Map<const Eigen::VectorXf> x = Flat(a), y = Flat(b);
  const double norm = y.cast<double>().norm();
  const double diff = (x.cast<double>() - y.cast<double>()).norm();
  return norm > 0 ? diff / norm : diff;
}

TEST(NativeStepTest, ABf16StepIsCloseToTheFp32Step) {
  if (!model::Bf16ProductsSupported()) {
    GTEST_SKIP() << "this CPU has no AVX-512 BF16 (avx512_bf16): the step stays fp32 here";
  }
  // The product's config: the products' real shapes (K 960, 87 node features,
  // LanePool's 69, the refinement head's 60 outputs).
  const model::ModelConfig config;
  const TrainingSample a = FixtureSample("native_step_bf16_a", config);
  const TrainingSample* batch[] = {&a, &a};
  const model::NetworkWeights w = model::NetworkWeights::Random(config, 21);
  model::NetworkWeights w16 = w;
  ASSERT_TRUE(model::PackBf16Products(w16));
  // The yardstick: the fp32 step on weights each scaled by 1 + 2e-3 n (n
  // standard normal), about what rounding them to bf16 does. Random weights
  // make an ill-conditioned network, where that moves some gradient tensors
  // by ~10 %.
  model::NetworkWeights noise = model::ZerosLike(w);
  {
    std::mt19937 rng(23);
    std::normal_distribution<float> n(0.f, 1.f);
    std::vector<model::ParamRef> pw = const_cast<model::NetworkWeights&>(w).Parameters();
    std::vector<model::ParamRef> pn = noise.Parameters();
    for (size_t k = 0; k < pw.size(); ++k) {
      const Eigen::Map<const Eigen::VectorXf> x = Flat(pw[k]);
      float* d = pn[k].vector ? pn[k].vector->data() : pn[k].matrix->data();
      for (Eigen::Index i = 0; i < x.size(); ++i) d[i] = x[i] * n(rng);
    }
  }
  const model::NetworkWeights moved = Moved(w, noise, 2e-3f);
  model::NetworkWeights g32 = model::ZerosLike(w), g16 = model::ZerosLike(w),
                        gmoved = model::ZerosLike(w);
  auto r32 = NativeLossAndGradient(w, batch, {}, 5, 1, g32);
  auto r16 = NativeLossAndGradient(w16, batch, {}, 5, 1, g16);
  auto rmoved = NativeLossAndGradient(moved, batch, {}, 5, 1, gmoved);
  ASSERT_TRUE(r32.ok() && r16.ok() && rmoved.ok());
  EXPECT_NE(r16->loss.total, r32->loss.total) << "the bf16 products did not run";
  EXPECT_NEAR(r16->loss.total, r32->loss.total, 5e-3 * std::abs(r32->loss.total));
  EXPECT_NEAR(r16->loss.cls, r32->loss.cls, 5e-3 * std::abs(r32->loss.cls));
  EXPECT_NEAR(r16->loss.reg, r32->loss.reg, 5e-3 * std::abs(r32->loss.reg));
  EXPECT_NEAR(r16->loss.refine, r32->loss.refine, 1e-2 * std::abs(r32->loss.refine));
  EXPECT_EQ(r16->counts.positives, r32->counts.positives);
  std::vector<model::ParamRef> p32 = g32.Parameters(), p16 = g16.Parameters(),
                               pmoved = gmoved.Parameters();
  double worst = 0, worst_ratio = 0;
  for (size_t k = 0; k < p32.size(); ++k) {
    const double e = RelativeError(p16[k], p32[k]), yardstick = RelativeError(pmoved[k], p32[k]);
    EXPECT_LE(e, 3 * yardstick + 1e-2) << p32[k].name << ": bf16 " << e << ", perturbed " << yardstick;
    worst = std::max(worst, e);
    worst_ratio = std::max(worst_ratio, e / (yardstick + 1e-12));
  }
  RecordProperty("loss_relative_difference",
                 std::to_string(std::abs(r16->loss.total - r32->loss.total) / r32->loss.total));
  RecordProperty("worst_gradient_relative_error", std::to_string(worst));
  RecordProperty("worst_ratio_to_perturbed", std::to_string(worst_ratio));
}

TEST(NativeStepTest, Bf16GradientsAreBitIdenticalAtOneAndTwoThreads) {
  if (!model::Bf16ProductsSupported()) {
    GTEST_SKIP() << "this CPU has no AVX-512 BF16 (avx512_bf16): the step stays fp32 here";
  }
  const model::ModelConfig config = SmallConfig(true);
  const TrainingSample a = FixtureSample("native_step_bf16_c", config);
  const TrainingSample* batch[] = {&a, &a, &a};
  model::NetworkWeights w = model::NetworkWeights::Random(config, 22);
  ASSERT_TRUE(model::PackBf16Products(w));
  auto run = [&](int threads) {
    model::NetworkWeights g = model::ZerosLike(w);
    auto r = NativeLossAndGradient(w, batch, {}, 9, threads, g);
    EXPECT_TRUE(r.ok()) << r.status();
    return g;
  };
  model::NetworkWeights one = run(1), two = run(2);
  std::vector<model::ParamRef> p1 = one.Parameters(), p2 = two.Parameters();
  for (size_t k = 0; k < p1.size(); ++k) {
    EXPECT_TRUE((Flat(p1[k]).array() == Flat(p2[k]).array()).all()) << p1[k].name;
  }
}

TEST(NativeStepTest, ABatchWithoutLabelsIsRefused) {
  const model::ModelConfig config = SmallConfig(false);
  TrainingSample a = FixtureSample("native_step_none", config);
  a.labels.clear();
  const TrainingSample* batch[] = {&a};
  const model::NetworkWeights w = model::NetworkWeights::Random(config, 1);
  model::NetworkWeights g = model::ZerosLike(w);
  EXPECT_TRUE(absl::IsFailedPrecondition(NativeLossAndGradient(w, batch, {}, 1, 1, g).status()));
}

}  // namespace
}  // namespace lanercnn::train
