#include "initial_weights.h"

#include <cmath>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace lanercnn::train {

model::NetworkWeights InitialWeights(const model::ModelConfig& config, uint64_t seed) {
  model::NetworkWeights w = model::NetworkWeights::Allocate(config);
  std::vector<model::ParamRef> refs = w.Parameters();
  // fan_in of each weight, for its bias.
  std::map<std::string, int64_t> fan_in;
  for (const model::ParamRef& p : refs) {
    if (p.layout == model::ParamLayout::kLinear) fan_in[p.name] = p.torch_shape[1];
    if (p.layout == model::ParamLayout::kConv1d) fan_in[p.name] = p.torch_shape[1] * p.torch_shape[2];
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> unit(-1.f, 1.f);
  for (const model::ParamRef& p : refs) {
    int64_t count = 1;
    for (int64_t d : p.torch_shape) count *= d;
    std::vector<float> v(static_cast<size_t>(count), 0.f);
    float bound = 0.f;
    if (p.layout != model::ParamLayout::kVector) {
      bound = 1.f / std::sqrt(static_cast<float>(fan_in[p.name]));
    } else {
      const std::string stem = p.name.substr(0, p.name.rfind('.'));
      const auto weight = fan_in.find(stem + ".weight");
      if (weight != fan_in.end()) {
        bound = 1.f / std::sqrt(static_cast<float>(weight->second));  // A linear / conv bias.
      } else if (p.name.ends_with(".weight")) {
        std::fill(v.begin(), v.end(), 1.f);  // LayerNorm gain.
      }
    }
    if (bound > 0.f) {
      for (float& x : v) x = bound * unit(rng);
    }
    model::ReadTorchLayout(p, v);
  }
  return w;
}

}  // namespace lanercnn::train
