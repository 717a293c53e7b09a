#include "objective.h"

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

    // The selection is loss.h's, window by window, shifted to stacked rows.
    std::vector<int64_t> positive_rows, negative_rows;
    std::vector<float> goal_targets;
    model::PoolPairs refine_pairs;
    refine_pairs.pose.resize(0, model::kPoseDim);
    std::vector<float> refine_targets;
    int32_t items = 0;
    for (size_t k = 0; k < batch.size(); ++k) {
      const TrainingSample& sample = *batch[k];
      const int64_t n0 = offsets.node_offset[k];
      const int64_t n = sample.input.num_nodes();
      const model::RowMatrix window_residuals = Eigen::Map<const model::RowMatrix>(rs + n0 * 4, n, 4);
      const WindowTargets w = ChooseWindowTargets(sample, lg.subspan(n0, n), window_residuals,
                                                  config, options, rng);
      for (int64_t node : w.positive_nodes) positive_rows.push_back(n0 + node);
      for (const auto& g : w.goal_targets) goal_targets.insert(goal_targets.end(), g.begin(), g.end());
      for (int64_t node : w.negative_nodes) negative_rows.push_back(n0 + node);
      if (w.refine_items > 0) {
        model::AppendPairs(w.refine_pairs, items * t, static_cast<int32_t>(n0), refine_pairs);
        refine_targets.insert(refine_targets.end(), w.refine_targets.begin(), w.refine_targets.end());
        items += w.refine_items;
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
