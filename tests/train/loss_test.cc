// loss.h: the objective's selection and its gradients with respect to the
// network's outputs, checked against central differences of the loss and
// against the batch means objective.h defines.
#include "lanercnn/train/loss.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "gtest/gtest.h"
#include "lanercnn/model/decode.h"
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

// `analytic` against central differences of `total()` in the float input
// `x`, divided by the float step taken. Smooth-L1 and softplus are smooth
// away from |x| = 1; the step stays on one side for the random values here,
// or the check says where.
template <typename Total>
void ExpectDerivative(float& x, float analytic, Total total, const char* what) {
  const float x0 = x;
  const float h = 1e-2f * std::max(1.f, std::abs(x0));
  x = x0 + h;
  const float up = x;
  const double plus = total();
  x = x0 - h;
  const float down = x;
  const double minus = total();
  x = x0;
  const double numeric = (plus - minus) / static_cast<double>(up - down);
  EXPECT_NEAR(analytic, numeric, 2e-4 + 2e-3 * std::abs(numeric)) << what;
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

  auto check = [&](float& x, float analytic, const char* what) {
    ExpectDerivative(x, analytic, [&] { return BatchTotal(targets, outs, refined, options); },
                     what);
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

// reg_radius_m: every node near the end regresses a goal that lands on the
// end with the end's heading, its L_reg shares the mean with the positives,
// and its gradient is the loss's derivative.
TEST(LossTest, NodesNearTheEndRegressTowardItWithRegRadius) {
  const TrainingSample s = FixtureSample("loss_reg_radius");
  ASSERT_FALSE(s.labels.empty());
  Outputs o = RandomOutputs(s.input.num_nodes(), 6);
  const model::ModelConfig config;
  std::mt19937_64 rng(2);
  const WindowTargets paper = ChooseWindowTargets(s, o.logits, o.residuals, config, {}, rng);
  EXPECT_TRUE(paper.extra_reg_nodes.empty());

  LossOptions options;
  options.reg_radius_m = 4.0;
  rng.seed(2);
  const WindowTargets t = ChooseWindowTargets(s, o.logits, o.residuals, config, options, rng);
  EXPECT_EQ(t.positive_nodes, paper.positive_nodes);
  EXPECT_EQ(t.negative_nodes, paper.negative_nodes);
  ASSERT_GT(t.extra_reg_nodes.size(), 0u);
  ASSERT_EQ(t.extra_reg_nodes.size(), t.extra_reg_targets.size());
  size_t expected = 0;
  for (const ActorLabel& label : s.labels) {
    const model::EncodedActor& a = s.input.actors[label.actor];
    const model::Vec2& end = label.future.back();
    const model::PoolVector& p = s.input.node_geometry[a.first_node + label.positive];
    const double end_heading = p.heading + std::atan2(label.goal_target[2], label.goal_target[3]);
    for (int32_t i = 0; i < a.num_nodes; ++i) {
      const model::PoolVector& n = s.input.node_geometry[a.first_node + i];
      if (i == label.positive || std::hypot(n.x - end.x(), n.y - end.y()) > 4.0) continue;
      const auto it = std::find(t.extra_reg_nodes.begin(), t.extra_reg_nodes.end(),
                                a.first_node + i);
      ASSERT_NE(it, t.extra_reg_nodes.end()) << "node " << i << " is within 4 m of the end";
      const auto& target = t.extra_reg_targets[it - t.extra_reg_nodes.begin()];
      // The goal the decoder would place from this target (GoalOfNode).
      const double c = std::cos(n.heading), sn = std::sin(n.heading);
      EXPECT_NEAR(n.x + c * target[0] - sn * target[1], end.x(), 1e-4);
      EXPECT_NEAR(n.y + sn * target[0] + c * target[1], end.y(), 1e-4);
      EXPECT_NEAR(std::remainder(n.heading + std::atan2(target[2], target[3]) - end_heading,
                                 2 * M_PI),
                  0.0, 1e-5);
      ++expected;
    }
  }
  EXPECT_EQ(t.extra_reg_nodes.size(), expected);

  const std::vector<WindowTargets> targets = {t};
  const BatchCounts counts = CountTargets(targets);
  EXPECT_EQ(counts.extra_reg, static_cast<int64_t>(expected));
  const std::vector<model::RowMatrix> refined = {
      model::RowMatrix::Zero(t.refine_items, 2 * config.future_steps)};
  const WindowLoss g = ComputeWindowLoss(t, o.logits, o.residuals, refined[0], counts,
                                         config.future_steps, options);
  std::vector<Outputs> outs = {o};
  for (size_t k = 0; k < std::min<size_t>(5, t.extra_reg_nodes.size()); ++k) {
    const int64_t node = t.extra_reg_nodes[k];
    EXPECT_EQ(g.d_logits[node], 0.f) << "the classification ignores extra regression nodes";
    for (int j = 0; j < 4; ++j) {
      ExpectDerivative(outs[0].residuals(node, j), g.d_residuals(node, j),
                       [&] { return BatchTotal(targets, outs, refined, options); },
                       "extra residual");
    }
  }
}

// refine_goal_radius_m: the positive's proposal first, then one item per
// other selected goal that ends within the radius of the truth; without it,
// one per label.
TEST(LossTest, RefinementAlsoLearnsOnSelectedGoalsNearTheEnd) {
  const TrainingSample s = FixtureSample("loss_refine_selected");
  ASSERT_FALSE(s.labels.empty());
  const Outputs o = RandomOutputs(s.input.num_nodes(), 8);
  const model::ModelConfig config;
  std::mt19937_64 rng(4);
  const WindowTargets one = ChooseWindowTargets(s, o.logits, o.residuals, config, {}, rng);
  EXPECT_EQ(one.refine_items, static_cast<int32_t>(s.labels.size()));
  model::NetworkOutput detached;
  detached.goal_logits = Eigen::Map<const Eigen::VectorXf>(o.logits.data(),
                                                           static_cast<Eigen::Index>(o.logits.size()));
  detached.goal_residuals = o.residuals;
  for (double radius : {3.0, 1000.0}) {
    int32_t expected = 0;
    for (const ActorLabel& label : s.labels) {
      ++expected;  // The positive's.
      for (const model::Goal& g : model::SelectGoals(s.input, label.actor, detached,
                                                     config.num_modes,
                                                     model::GoalSelection::Of(config))) {
        if (!g.stay && g.node == label.positive) continue;
        expected += (g.position - label.future.back()).norm() <= radius;
      }
    }
    LossOptions options;
    options.refine_goal_radius_m = radius;
    rng.seed(4);
    const WindowTargets near = ChooseWindowTargets(s, o.logits, o.residuals, config, options, rng);
    EXPECT_EQ(near.refine_items, expected) << radius;
    EXPECT_EQ(near.refine_targets.size(),
              static_cast<size_t>(near.refine_items * 2 * config.future_steps));
    EXPECT_EQ(near.refine_pairs.num_targets, near.refine_items * config.future_steps);
    // The positive's item comes first: its targets are the default's.
    EXPECT_TRUE(std::equal(one.refine_targets.begin(),
                           one.refine_targets.begin() + 2 * config.future_steps,
                           near.refine_targets.begin()));
    if (radius > 100) {
      EXPECT_GT(near.refine_items, one.refine_items);
    }
  }
}

}  // namespace
}  // namespace lanercnn::train
