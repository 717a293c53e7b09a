// Adam (Kingma & Ba), exactly torch.optim.Adam without weight decay or
// AMSGrad, written out so that its whole state (the step count and both
// moment estimates) is ours to checkpoint and restore bit for bit:
//
//   t += 1;  m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
//   p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
//
// The learning rate is an argument of Step, so any schedule (here a step
// decay by epoch, TrainConfig::LearningRateAt) lives outside the optimiser.
#ifndef LANERCNN_TRAIN_SRC_ADAM_H_
#define LANERCNN_TRAIN_SRC_ADAM_H_

#include <cstdint>
#include <vector>

#include <torch/types.h>

#include "native_adam.h"  // AdamOptions: one set of hyper-parameters for both optimisers.

namespace lanercnn::train {

class Adam {
 public:
  Adam(std::vector<torch::Tensor> parameters, AdamOptions options = {});

  // Sets every parameter's gradient to zero (allocating it if needed).
  void ZeroGrad();
  // Scales the gradients so their global L2 norm is at most `max_norm`
  // (max_norm <= 0: no change). Returns the norm before scaling.
  double ClipGradNorm(double max_norm);
  // One update with the current gradients (a parameter without a gradient
  // is skipped, as torch does).
  void Step(double learning_rate);

  int64_t steps() const { return steps_; }
  std::vector<torch::Tensor>& first_moments() { return m_; }
  std::vector<torch::Tensor>& second_moments() { return v_; }
  const std::vector<torch::Tensor>& parameters() const { return params_; }
  void set_steps(int64_t steps) { steps_ = steps; }

 private:
  std::vector<torch::Tensor> params_;
  std::vector<torch::Tensor> m_, v_;
  AdamOptions options_;
  int64_t steps_ = 0;
};

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_ADAM_H_
