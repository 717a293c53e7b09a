#include "lanercnn/train/objective.h"

#include <algorithm>
#include <cmath>

#include <torch/torch.h>

#include "absl/strings/str_format.h"
#include "lanercnn/model/decode.h"

namespace lanercnn::train {
namespace {

using torch::Tensor;

Tensor Int64Tensor(const std::vector<int64_t>& v) {
  return torch::from_blob(const_cast<int64_t*>(v.data()), {static_cast<int64_t>(v.size())},
                          torch::kInt64)
      .clone();
}

Tensor FloatTensor(const std::vector<float>& v, std::vector<int64_t> shape) {
  return torch::from_blob(const_cast<float*>(v.data()), shape, torch::kFloat32).clone();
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

absl::StatusOr<LossTerms> ComputeLoss(const TorchNetwork& network,
                                      std::span<const TrainingSample* const> batch,
                                      const LossOptions& options, uint64_t seed) {
  const model::ModelConfig& config = network.config();
  const int t = config.future_steps;
  std::vector<const model::SceneInput*> inputs;
  int64_t labels = 0;
  for (const TrainingSample* s : batch) {
    inputs.push_back(&s->input);
    labels += static_cast<int64_t>(s->labels.size());
  }
  if (labels == 0) return absl::FailedPreconditionError("batch has no supervised actor");
  StackOffsets offsets;
  auto tensors = StackScenes(inputs, &offsets);
  if (!tensors.ok()) return tensors.status();
  auto out = network.Forward(*tensors);
  if (!out.ok()) return out.status();

  try {
    const Tensor logits = out->goal_logits.detach().contiguous();
    const Tensor residuals = out->goal_residuals.detach().contiguous();
    const std::span<const float> lg(logits.data_ptr<float>(), static_cast<size_t>(logits.numel()));
    const float* rs = residuals.data_ptr<float>();
    std::mt19937_64 rng(seed);

    std::vector<int64_t> positive_rows, negative_rows;
    std::vector<float> goal_targets;
    model::PoolPairs refine_pairs;
    refine_pairs.pose.resize(0, model::kPoseDim);
    std::vector<float> refine_targets;
    int32_t items = 0;
    for (size_t k = 0; k < batch.size(); ++k) {
      const TrainingSample& sample = *batch[k];
      const model::SceneInput& in = sample.input;
      const int64_t n0 = offsets.node_offset[k];
      model::NetworkOutput local;  // This sample's (detached) head outputs, for GoalOfNode.
      if (config.use_refinement && !sample.labels.empty()) {
        local.goal_logits = Eigen::Map<const Eigen::VectorXf>(lg.data() + n0, in.num_nodes());
        local.goal_residuals = Eigen::Map<const model::RowMatrix>(rs + n0 * 4, in.num_nodes(), 4);
      }
      std::vector<int> actors;
      std::vector<std::vector<model::Proposal>> proposals;
      for (const ActorLabel& label : sample.labels) {
        const model::EncodedActor& a = in.actors[label.actor];
        const int64_t base = n0 + a.first_node;
        positive_rows.push_back(base + label.positive);
        goal_targets.insert(goal_targets.end(), label.goal_target.begin(), label.goal_target.end());
        std::vector<int64_t> candidates;
        for (int32_t i : NegativeNodes(in, label, options.negative_radius_m)) {
          candidates.push_back(base + i);
        }
        const std::vector<int64_t> hard = SelectHardNegatives(
            candidates, lg, options.negative_fraction, options.hardest_negatives, rng);
        negative_rows.insert(negative_rows.end(), hard.begin(), hard.end());
        if (!config.use_refinement) continue;
        const model::Goal goal = model::GoalOfNode(in, label.actor, label.positive, local);
        auto proposal = model::ProposeTrajectory(goal.position, goal.heading, a.speed_mps, config);
        if (!proposal.ok()) continue;
        auto sd = model::FrenetResiduals(proposal->frame, proposal->rollout.arc_lengths,
                                         label.future);
        if (!sd.ok()) continue;
        bool finite = true;
        for (const model::Vec2& v : *sd) finite = finite && std::isfinite(v.x()) && std::isfinite(v.y());
        if (!finite) continue;
        for (const model::Vec2& v : *sd) {
          refine_targets.push_back(static_cast<float>(v.x()));
          refine_targets.push_back(static_cast<float>(v.y()));
        }
        actors.push_back(label.actor);
        proposals.push_back({*std::move(proposal)});
      }
      if (!actors.empty()) {
        const model::PoolPairs pairs = model::BuildRefinePairs(in, actors, proposals);
        model::AppendPairs(pairs, items * t, static_cast<int32_t>(n0), refine_pairs);
        items += static_cast<int32_t>(actors.size());
      }
    }
    refine_pairs.num_targets = items * t;

    LossTerms terms;
    terms.nodes = tensors->num_nodes;
    terms.positives = static_cast<int64_t>(positive_rows.size());
    terms.negatives = static_cast<int64_t>(negative_rows.size());
    const Tensor pos = Int64Tensor(positive_rows);
    const Tensor pos_logits = out->goal_logits.index_select(0, pos);
    Tensor cls = torch::binary_cross_entropy_with_logits(pos_logits, torch::ones_like(pos_logits));
    if (!negative_rows.empty()) {
      const Tensor neg_logits = out->goal_logits.index_select(0, Int64Tensor(negative_rows));
      cls = cls + torch::binary_cross_entropy_with_logits(neg_logits, torch::zeros_like(neg_logits));
    }
    const Tensor reg_target = FloatTensor(goal_targets, {terms.positives, 4});
    const Tensor reg = torch::smooth_l1_loss(out->goal_residuals.index_select(0, pos), reg_target,
                                             at::Reduction::None)
                           .sum(1)
                           .mean();
    Tensor total = cls + options.reg_weight * reg;
    terms.cls = cls.item<double>();
    terms.reg = reg.item<double>();
    if (items > 0) {
      auto refined = network.Refine(out->node_features, ToPoolTensors(refine_pairs), items);
      if (!refined.ok()) return refined.status();
      const Tensor target = FloatTensor(refine_targets, {items, 2 * t});
      const Tensor refine = torch::smooth_l1_loss(*refined, target, at::Reduction::None)
                                .view({items, t, 2})
                                .sum(2)
                                .mean();
      total = total + options.refine_weight * refine;
      terms.refine = refine.item<double>();
      terms.refined = items;
    }
    terms.total = total;
    return terms;
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrFormat("ComputeLoss: libtorch: %s", e.what_without_backtrace()));
  }
}

}  // namespace lanercnn::train
