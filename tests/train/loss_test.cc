// loss.h: the objective's selection and its gradients with respect to the
// network's outputs, checked against central differences of the loss and
// against the batch means objective.h defines.
#include "lanercnn/train/loss.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "gtest/gtest.h"
#include "lanercnn/model/network.h"
#include "lanercnn/train/sample.h"
#include "train/train_test_support.h"

namespace lanercnn::train {
namespace {

using lanercnn::testing::FixtureSample;

struct Outputs {
  std::vector<float> logits;
  model::RowMatrix residuals;
};

Outputs RandomOutputs(int64_t nodes, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0.f, 1.5f);
  Outputs o;
  o.logits.resize(static_cast<size_t>(nodes));
  for (float& v : o.logits) v = n(rng);
  o.residuals.resize(nodes, 4);
  for (Eigen::Index i = 0; i < o.residuals.size(); ++i) o.residuals.data()[i] = n(rng);
  return o;
}

TEST(LossTest, SelectsOnePositivePerLabelAndHardNegativesFarFromTheEnd) {
  const TrainingSample s = FixtureSample("loss_select");
  ASSERT_FALSE(s.labels.empty());
  const Outputs o = RandomOutputs(s.input.num_nodes(), 1);
  const model::ModelConfig config;
  std::mt19937_64 rng(5);
  const WindowTargets t = ChooseWindowTargets(s, o.logits, o.residuals, config, {}, rng);
  EXPECT_EQ(t.positive_nodes.size(), s.labels.size());
  EXPECT_GT(t.negative_nodes.size(), 0u);
  for (int64_t n : t.negative_nodes) {
    for (int64_t p : t.positive_nodes) EXPECT_NE(n, p);
  }
  EXPECT_EQ(t.refine_pairs.num_targets, t.refine_items * config.future_steps);
  EXPECT_EQ(t.refine_targets.size(), static_cast<size_t>(t.refine_items * 2 * config.future_steps));
  // The same seed chooses the same targets.
  std::mt19937_64 again(5);
  const WindowTargets u = ChooseWindowTargets(s, o.logits, o.residuals, config, {}, again);
  EXPECT_EQ(u.negative_nodes, t.negative_nodes);
}

TEST(LossTest, HardNegativesAreTheHighestLogitsOfARandomFraction) {
  std::vector<int64_t> candidates(40);
  std::vector<float> logits(40);
  for (int i = 0; i < 40; ++i) {
    candidates[i] = i;
    logits[i] = static_cast<float>((i * 7) % 40);
  }
  std::mt19937_64 rng(3);
  const std::vector<int64_t> hard = SelectHardNegatives(candidates, logits, 0.25, 6, rng);
  ASSERT_EQ(hard.size(), 6u);  // ceil(0.25 * 40) = 10 drawn, the 6 hardest kept.
  for (size_t i = 1; i < hard.size(); ++i) EXPECT_GE(logits[hard[i - 1]], logits[hard[i]]);
}

// The batch's total loss as a function of one window's outputs (the other
// window held fixed): what the gradients must differentiate.
double BatchTotal(const std::vector<WindowTargets>& targets, const std::vector<Outputs>& outs,
                  const std::vector<model::RowMatrix>& refined, const LossOptions& options) {
  const BatchCounts counts = CountTargets(targets);
  double total = 0;
  for (size_t w = 0; w < targets.size(); ++w) {
    total += ComputeWindowLoss(targets[w], outs[w].logits, outs[w].residuals, refined[w], counts,
                               model::ModelConfig{}.future_steps, options)
                 .values.total;
  }
  return total;
}

TEST(LossTest, GradientsAreTheBatchLossesDerivatives) {
  const TrainingSample a = FixtureSample("loss_grad_a");
  const TrainingSample b = FixtureSample("loss_grad_b");
  const model::ModelConfig config;
  const int width = 2 * config.future_steps;
  std::vector<Outputs> outs = {RandomOutputs(a.input.num_nodes(), 2),
                               RandomOutputs(b.input.num_nodes(), 3)};
  std::mt19937_64 rng(11);
  std::vector<WindowTargets> targets;
  targets.push_back(ChooseWindowTargets(a, outs[0].logits, outs[0].residuals, config, {}, rng));
  targets.push_back(ChooseWindowTargets(b, outs[1].logits, outs[1].residuals, config, {}, rng));
  std::vector<model::RowMatrix> refined;
  std::mt19937 noise(4);
  std::normal_distribution<float> n(0.f, 1.5f);
  for (const WindowTargets& t : targets) {
    model::RowMatrix r(t.refine_items, width);
    for (Eigen::Index i = 0; i < r.size(); ++i) r.data()[i] = n(noise);
    refined.push_back(r);
  }
  ASSERT_GT(targets[0].refine_items, 0);
  const LossOptions options;
  const BatchCounts counts = CountTargets(targets);
  const WindowLoss g = ComputeWindowLoss(targets[0], outs[0].logits, outs[0].residuals, refined[0],
                                         counts, config.future_steps, options);

  // Central differences on the float inputs, divided by the float step taken.
  auto check = [&](float& x, float analytic, const char* what) {
    const float x0 = x;
    const float h = 1e-2f * std::max(1.f, std::abs(x0));
    x = x0 + h;
    const float up = x;
    const double plus = BatchTotal(targets, outs, refined, options);
    x = x0 - h;
    const float down = x;
    const double minus = BatchTotal(targets, outs, refined, options);
    x = x0;
    const double numeric = (plus - minus) / static_cast<double>(up - down);
    // Smooth-L1 and softplus are smooth away from |x| = 1; the step stays
    // on one side for the random values here, or the check says where.
    EXPECT_NEAR(analytic, numeric, 2e-4 + 2e-3 * std::abs(numeric)) << what;
  };
  for (int64_t node : targets[0].positive_nodes) {
    check(outs[0].logits[node], g.d_logits[node], "positive logit");
    for (int j = 0; j < 4; ++j) check(outs[0].residuals(node, j), g.d_residuals(node, j), "residual");
  }
  for (size_t k = 0; k < std::min<size_t>(10, targets[0].negative_nodes.size()); ++k) {
    const int64_t node = targets[0].negative_nodes[k];
    check(outs[0].logits[node], g.d_logits[node], "negative logit");
  }
  for (int j = 0; j < width; ++j) check(refined[0](0, j), g.d_refined(0, j), "refined");
  // Nodes that are neither positive nor negative get no gradient.
  int untouched = 0;
  for (int64_t node = 0; node < a.input.num_nodes(); ++node) {
    const bool chosen =
        std::find(targets[0].positive_nodes.begin(), targets[0].positive_nodes.end(), node) !=
            targets[0].positive_nodes.end() ||
        std::find(targets[0].negative_nodes.begin(), targets[0].negative_nodes.end(), node) !=
            targets[0].negative_nodes.end();
    if (!chosen) {
      EXPECT_EQ(g.d_logits[node], 0.f);
      ++untouched;
    }
  }
  EXPECT_GT(untouched, 0);
}

TEST(LossTest, TermsAreBatchMeansAsTheObjectiveDefinesThem) {
  // Two positives and one negative by hand: logits 0 (BCE log 2 each),
  // residuals 0.5 off their target in one coordinate (smooth-L1 0.125).
  WindowTargets t;
  t.positive_nodes = {0, 1};
  t.goal_targets = {{0.5f, 0.f, 0.f, 0.f}, {0.5f, 0.f, 0.f, 0.f}};
  t.negative_nodes = {2};
  const std::vector<float> logits = {0.f, 0.f, 0.f};
  const model::RowMatrix residuals = model::RowMatrix::Zero(3, 4);
  const WindowTargets windows[] = {t};
  const BatchCounts counts = CountTargets(windows);
  EXPECT_EQ(counts.positives, 2);
  EXPECT_EQ(counts.negatives, 1);
  const WindowLoss l = ComputeWindowLoss(t, logits, residuals, {}, counts, 30, {});
  EXPECT_NEAR(l.values.cls, 2 * std::log(2.0), 1e-12);  // mean over pos + mean over neg.
  EXPECT_NEAR(l.values.reg, 0.125, 1e-12);
  EXPECT_EQ(l.values.refine, 0.0);
  EXPECT_NEAR(l.values.total, 2 * std::log(2.0) + 0.5 * 0.125, 1e-12);
  EXPECT_FLOAT_EQ(l.d_logits[0], -0.25f);  // (sigmoid(0) - 1) / 2.
  EXPECT_FLOAT_EQ(l.d_logits[2], 0.5f);    // sigmoid(0) / 1.
  EXPECT_FLOAT_EQ(l.d_residuals(0, 0), 0.5f * -0.5f / 2);
}

}  // namespace
}  // namespace lanercnn::train
