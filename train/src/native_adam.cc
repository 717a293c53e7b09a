#include "native_adam.h"

#include <cmath>
#include <vector>

namespace lanercnn::train {
namespace {

// The values of one parameter, whatever its layout.
float* Data(const model::ParamRef& p) {
  return p.vector != nullptr ? p.vector->data() : p.matrix->data();
}
Eigen::Index Size(const model::ParamRef& p) {
  return p.vector != nullptr ? p.vector->size() : p.matrix->size();
}

}  // namespace

NativeAdam::NativeAdam(const model::NetworkWeights& weights, AdamOptions options)
    : options_(options), m_(model::ZerosLike(weights)), v_(model::ZerosLike(weights)) {}

double NativeAdam::ClipGradNorm(model::NetworkWeights& grads, double max_norm) {
  std::vector<model::ParamRef> g = grads.Parameters();
  double total = 0.0;
  for (const model::ParamRef& p : g) {
    const float* d = Data(p);
    for (Eigen::Index i = 0; i < Size(p); ++i) total += static_cast<double>(d[i]) * d[i];
  }
  total = std::sqrt(total);
  if (max_norm > 0.0 && total > max_norm) {
    const auto scale = static_cast<float>(max_norm / (total + 1e-6));
    for (const model::ParamRef& p : g) {
      float* d = Data(p);
      for (Eigen::Index i = 0; i < Size(p); ++i) d[i] *= scale;
    }
  }
  return total;
}

void NativeAdam::Step(model::NetworkWeights& weights, model::NetworkWeights& grads,
                      double learning_rate) {
  ++steps_;
  const double b1 = options_.beta1, b2 = options_.beta2;
  const double correction1 = 1.0 - std::pow(b1, static_cast<double>(steps_));
  const double correction2 = 1.0 - std::pow(b2, static_cast<double>(steps_));
  // In float, as torch's float tensors compute it.
  const auto step_size = static_cast<float>(learning_rate / correction1);
  const auto sqrt_c2 = static_cast<float>(std::sqrt(correction2));
  const auto fb1 = static_cast<float>(b1), fb2 = static_cast<float>(b2);
  const auto eps = static_cast<float>(options_.epsilon);
  std::vector<model::ParamRef> p = weights.Parameters(), g = grads.Parameters(),
                               m = m_.Parameters(), v = v_.Parameters();
  for (size_t k = 0; k < p.size(); ++k) {
    float* pk = Data(p[k]);
    const float* gk = Data(g[k]);
    float* mk = Data(m[k]);
    float* vk = Data(v[k]);
    for (Eigen::Index i = 0; i < Size(p[k]); ++i) {
      mk[i] = mk[i] * fb1 + gk[i] * (1.f - fb1);
      vk[i] = vk[i] * fb2 + gk[i] * gk[i] * (1.f - fb2);
      pk[i] -= step_size * mk[i] / (std::sqrt(vk[i]) / sqrt_c2 + eps);
    }
  }
}

}  // namespace lanercnn::train
