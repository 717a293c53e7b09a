#include "adam.h"

#include <cmath>

#include <torch/torch.h>

namespace lanercnn::train {

Adam::Adam(std::vector<torch::Tensor> parameters, AdamOptions options)
    : params_(std::move(parameters)), options_(options) {
  for (const torch::Tensor& p : params_) {
    m_.push_back(torch::zeros_like(p, torch::MemoryFormat::Contiguous).detach());
    v_.push_back(torch::zeros_like(p, torch::MemoryFormat::Contiguous).detach());
  }
}

void Adam::ZeroGrad() {
  for (torch::Tensor& p : params_) {
    if (p.grad().defined()) {
      p.mutable_grad().detach_();
      p.mutable_grad().zero_();
    }
  }
}

double Adam::ClipGradNorm(double max_norm) {
  torch::NoGradGuard no_grad;
  double total = 0.0;
  for (const torch::Tensor& p : params_) {
    if (p.grad().defined()) total += p.grad().pow(2).sum().item<double>();
  }
  total = std::sqrt(total);
  if (max_norm > 0.0 && total > max_norm) {
    const double scale = max_norm / (total + 1e-6);
    for (torch::Tensor& p : params_) {
      if (p.grad().defined()) p.mutable_grad().mul_(scale);
    }
  }
  return total;
}

void Adam::Step(double learning_rate) {
  torch::NoGradGuard no_grad;
  ++steps_;
  const double b1 = options_.beta1, b2 = options_.beta2;
  const double correction1 = 1.0 - std::pow(b1, static_cast<double>(steps_));
  const double correction2 = 1.0 - std::pow(b2, static_cast<double>(steps_));
  const double step_size = learning_rate / correction1;
  const double sqrt_c2 = std::sqrt(correction2);
  for (size_t i = 0; i < params_.size(); ++i) {
    const torch::Tensor& g = params_[i].grad();
    if (!g.defined()) continue;
    m_[i].mul_(b1).add_(g, 1.0 - b1);
    v_[i].mul_(b2).addcmul_(g, g, 1.0 - b2);
    const torch::Tensor denom = (v_[i].sqrt() / sqrt_c2).add_(options_.epsilon);
    params_[i].addcdiv_(m_[i], denom, -step_size);
  }
}

}  // namespace lanercnn::train
