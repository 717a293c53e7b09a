// NativeLossAndGradient: the batch's loss and gradient on the engine's
// kernels — a directional derivative of the loss, determinism over threads,
// and a few Adam steps that fit one window.
#include "lanercnn/train/native_step.h"

#include <cmath>
#include <random>

#include "gtest/gtest.h"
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
