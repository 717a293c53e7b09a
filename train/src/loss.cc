#include "lanercnn/train/loss.h"

#include <algorithm>
#include <cmath>

#include "lanercnn/model/decode.h"
#include "lanercnn/train/labels.h"

namespace lanercnn::train {
namespace {

// torch's binary_cross_entropy_with_logits, in its stable form:
// max(z, 0) - z y + log(1 + exp(-|z|)).
double BceWithLogits(double z, double y) {
  return std::max(z, 0.0) - z * y + std::log1p(std::exp(-std::abs(z)));
}

double Sigmoid(double z) {
  return z >= 0 ? 1.0 / (1.0 + std::exp(-z)) : std::exp(z) / (1.0 + std::exp(z));
}

// torch's smooth_l1_loss with beta 1 and its gradient (x at |x| < 1, else
// sign(x); torch's gradient at exactly |x| = 1 is the sign too).
double SmoothL1(double x) { return std::abs(x) < 1.0 ? 0.5 * x * x : std::abs(x) - 0.5; }
double SmoothL1Grad(double x) { return std::abs(x) < 1.0 ? x : (x > 0 ? 1.0 : -1.0); }

void AddNearbyRegression(const model::SceneInput& in, const ActorLabel& label, double radius_m,
                         WindowTargets& out) {
  const model::EncodedActor& a = in.actors[label.actor];
  const model::Vec2& end = label.future.back();
  for (int32_t i = 0; i < a.num_nodes; ++i) {
    if (i == label.positive) continue;
    const model::PoolVector& n = in.node_geometry[a.first_node + i];
    if (std::hypot(n.x - end.x(), n.y - end.y()) > radius_m) continue;
    out.extra_reg_nodes.push_back(a.first_node + i);
    out.extra_reg_targets.push_back(GoalTargetAt(in, label, i));
  }
}

}  // namespace

std::vector<int64_t> SelectHardNegatives(std::span<const int64_t> candidates,
                                         std::span<const float> logits, double fraction,
                                         int hardest, std::mt19937_64& rng) {
  std::vector<int64_t> pool(candidates.begin(), candidates.end());
  const auto n = static_cast<int64_t>(pool.size());
  const auto keep =
      std::min<int64_t>(n, static_cast<int64_t>(std::ceil(fraction * static_cast<double>(n))));
  // Partial Fisher-Yates: the first `keep` entries are a uniform sample.
  for (int64_t i = 0; i < keep; ++i) {
    std::uniform_int_distribution<int64_t> pick(i, n - 1);
    std::swap(pool[i], pool[pick(rng)]);
  }
  pool.resize(keep);
  std::stable_sort(pool.begin(), pool.end(),
                   [&](int64_t a, int64_t b) { return logits[a] > logits[b]; });
  if (static_cast<int64_t>(pool.size()) > hardest) pool.resize(std::max(hardest, 0));
  return pool;
}

WindowTargets ChooseWindowTargets(const TrainingSample& sample, std::span<const float> logits,
                                  const model::RowMatrix& residuals,
                                  const model::ModelConfig& config, const LossOptions& options,
                                  std::mt19937_64& rng) {
  const model::SceneInput& in = sample.input;
  WindowTargets out;
  out.refine_pairs.pose.resize(0, model::kPoseDim);
  model::NetworkOutput detached;  // GoalOfNode reads the heads' outputs from here.
  if (config.use_refinement && !sample.labels.empty()) {
    detached.goal_logits =
        Eigen::Map<const Eigen::VectorXf>(logits.data(), static_cast<Eigen::Index>(logits.size()));
    detached.goal_residuals = residuals;
  }
  std::vector<int> actors;
  std::vector<std::vector<model::Proposal>> proposals;
  for (const ActorLabel& label : sample.labels) {
    const model::EncodedActor& a = in.actors[label.actor];
    const int64_t base = a.first_node;
    out.positive_nodes.push_back(base + label.positive);
    out.goal_targets.push_back(label.goal_target);
    std::vector<int64_t> candidates;
    for (int32_t i : NegativeNodes(in, label, options.negative_radius_m)) {
      candidates.push_back(base + i);
    }
    const std::vector<int64_t> hard = SelectHardNegatives(
        candidates, logits, options.negative_fraction, options.hardest_negatives, rng);
    out.negative_nodes.insert(out.negative_nodes.end(), hard.begin(), hard.end());
    if (options.reg_radius_m > 0.0) AddNearbyRegression(in, label, options.reg_radius_m, out);
    if (!config.use_refinement) continue;
    std::vector<model::Goal> goals = {model::GoalOfNode(in, label.actor, label.positive, detached)};
    if (options.refine_goal_radius_m > 0.0) {
      const model::Vec2& end = label.future.back();
      for (const model::Goal& g : model::SelectGoals(in, label.actor, detached, config.num_modes,
                                                     model::GoalSelection::Of(config))) {
        if (!g.stay && g.node == label.positive) continue;  // Already first.
        if ((g.position - end).norm() <= options.refine_goal_radius_m) goals.push_back(g);
      }
    }
    std::vector<model::Proposal> actor_proposals;
    for (const model::Goal& goal : goals) {
      auto proposal = model::ProposeTrajectory(goal.position, goal.heading, a.speed_mps, config);
      if (!proposal.ok()) continue;
      auto sd = model::FrenetResiduals(proposal->frame, proposal->rollout.arc_lengths, label.future);
      if (!sd.ok()) continue;
      bool finite = true;
      for (const model::Vec2& v : *sd) finite = finite && std::isfinite(v.x()) && std::isfinite(v.y());
      if (!finite) continue;
      for (const model::Vec2& v : *sd) {
        out.refine_targets.push_back(static_cast<float>(v.x()));
        out.refine_targets.push_back(static_cast<float>(v.y()));
      }
      actor_proposals.push_back(*std::move(proposal));
    }
    if (actor_proposals.empty()) continue;
    out.refine_items += static_cast<int32_t>(actor_proposals.size());
    actors.push_back(label.actor);
    proposals.push_back(std::move(actor_proposals));
  }
  if (!actors.empty()) {
    out.refine_pairs = model::BuildRefinePairs(in, actors, proposals);
    out.refine_pairs.num_targets = out.refine_items * config.future_steps;
  }
  return out;
}

BatchCounts CountTargets(std::span<const WindowTargets> windows) {
  BatchCounts c;
  for (const WindowTargets& w : windows) {
    c.positives += static_cast<int64_t>(w.positive_nodes.size());
    c.extra_reg += static_cast<int64_t>(w.extra_reg_nodes.size());
    c.negatives += static_cast<int64_t>(w.negative_nodes.size());
    c.refine_items += w.refine_items;
  }
  return c;
}

WindowLoss ComputeWindowLoss(const WindowTargets& t, std::span<const float> logits,
                             const model::RowMatrix& residuals, const model::RowMatrix& refined,
                             const BatchCounts& counts, int future_steps,
                             const LossOptions& options) {
  WindowLoss out;
  const auto nodes = static_cast<Eigen::Index>(logits.size());
  out.d_logits = Eigen::VectorXf::Zero(nodes);
  out.d_residuals = model::RowMatrix::Zero(nodes, 4);
  // Gradients are formed in double and stored as float, as autograd's float
  // arithmetic would give within rounding.
  if (counts.positives > 0) {
    const double inv_pos = 1.0 / static_cast<double>(counts.positives);
    // L_reg's mean is over the positives and the extra regression nodes.
    const double inv_reg = 1.0 / static_cast<double>(counts.positives + counts.extra_reg);
    auto regress = [&](int64_t n, const std::array<float, 4>& target) {
      for (int j = 0; j < 4; ++j) {
        const double x = static_cast<double>(residuals(n, j)) - target[j];
        out.values.reg += SmoothL1(x) * inv_reg;
        out.d_residuals(n, j) += static_cast<float>(options.reg_weight * SmoothL1Grad(x) * inv_reg);
      }
    };
    for (size_t k = 0; k < t.positive_nodes.size(); ++k) {
      const int64_t n = t.positive_nodes[k];
      const double z = logits[n];
      out.values.cls += BceWithLogits(z, 1.0) * inv_pos;
      out.d_logits[n] += static_cast<float>((Sigmoid(z) - 1.0) * inv_pos);
      regress(n, t.goal_targets[k]);
    }
    for (size_t k = 0; k < t.extra_reg_nodes.size(); ++k) {
      regress(t.extra_reg_nodes[k], t.extra_reg_targets[k]);
    }
  }
  if (counts.negatives > 0) {
    const double inv_neg = 1.0 / static_cast<double>(counts.negatives);
    for (int64_t n : t.negative_nodes) {
      const double z = logits[n];
      out.values.cls += BceWithLogits(z, 0.0) * inv_neg;
      out.d_logits[n] += static_cast<float>(Sigmoid(z) * inv_neg);
    }
  }
  if (t.refine_items > 0 && counts.refine_items > 0) {
    const int width = 2 * future_steps;
    out.d_refined = model::RowMatrix::Zero(t.refine_items, width);
    // Summed over (ds, dd), averaged over every waypoint of every proposal.
    const double inv = 1.0 / (static_cast<double>(counts.refine_items) * future_steps);
    for (int i = 0; i < t.refine_items; ++i) {
      for (int j = 0; j < width; ++j) {
        const double x = static_cast<double>(refined(i, j)) - t.refine_targets[i * width + j];
        out.values.refine += SmoothL1(x) * inv;
        out.d_refined(i, j) = static_cast<float>(options.refine_weight * SmoothL1Grad(x) * inv);
      }
    }
  }
  out.values.total =
      out.values.cls + options.reg_weight * out.values.reg + options.refine_weight * out.values.refine;
  return out;
}

}  // namespace lanercnn::train
