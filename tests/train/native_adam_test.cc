// NativeAdam: torch.optim.Adam's update on the engine's tensors, and the
// global-norm gradient clip.
#include "native_adam.h"

#include <cmath>

#include "gtest/gtest.h"

namespace lanercnn::train {
namespace {

model::ModelConfig TinyConfig() {
  model::ModelConfig c;
  c.channels = 8;
  return c;
}

TEST(NativeAdamTest, StepsFollowTheAdamFormula) {
  model::NetworkWeights w = model::NetworkWeights::Random(TinyConfig(), 1);
  const model::NetworkWeights start = w;
  model::NetworkWeights g = model::ZerosLike(w);
  NativeAdam adam(w);
  // Two steps with gradients 0.3 then -0.1 on one entry: the formula in double.
  float& gain = g.input_fc1.weight(0, 0);
  double m = 0, v = 0, p = start.input_fc1.weight(0, 0);
  const double lrs[] = {1e-2, 5e-3};
  const float grads[] = {0.3f, -0.1f};
  for (int t = 1; t <= 2; ++t) {
    gain = grads[t - 1];
    adam.Step(w, g, lrs[t - 1]);
    m = 0.9 * m + 0.1 * grads[t - 1];
    v = 0.999 * v + 0.001 * grads[t - 1] * grads[t - 1];
    p -= lrs[t - 1] / (1 - std::pow(0.9, t)) * m /
         (std::sqrt(v) / std::sqrt(1 - std::pow(0.999, t)) + 1e-8);
  }
  EXPECT_EQ(adam.steps(), 2);
  EXPECT_NEAR(w.input_fc1.weight(0, 0), p, 1e-6);
  // Entries whose gradient stayed zero do not move.
  EXPECT_EQ(w.input_fc1.weight(0, 1), start.input_fc1.weight(0, 1));
  EXPECT_EQ(w.cls_head.fc2.bias[0], start.cls_head.fc2.bias[0]);
  EXPECT_NE(adam.first_moments().input_fc1.weight(0, 0), 0.f);
}

TEST(NativeAdamTest, ClippingScalesTheGlobalNorm) {
  model::NetworkWeights g = model::ZerosLike(model::NetworkWeights::Random(TinyConfig(), 2));
  g.input_fc1.weight(0, 0) = 3.f;
  g.reg_head.fc2.bias[1] = 4.f;  // Norm 5 across two tensors.
  EXPECT_NEAR(NativeAdam::ClipGradNorm(g, 0.0), 5.0, 1e-12);  // No clip.
  EXPECT_EQ(g.input_fc1.weight(0, 0), 3.f);
  EXPECT_NEAR(NativeAdam::ClipGradNorm(g, 1.0), 5.0, 1e-12);
  EXPECT_NEAR(g.input_fc1.weight(0, 0), 0.6f, 1e-6);
  EXPECT_NEAR(g.reg_head.fc2.bias[1], 0.8f, 1e-6);
}

}  // namespace
}  // namespace lanercnn::train
