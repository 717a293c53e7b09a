// A fresh network's weights, drawn as PyTorch initialises nn.Linear and
// nn.Conv1d by default: weights and biases uniform in +-1/sqrt(fan_in)
// (kaiming_uniform with a = sqrt(5) reduces to that bound), LayerNorm gains 1
// and biases 0. The draws come from one mt19937_64(seed) in ExpectedTensors
// order, each tensor in PyTorch's layout, so every backend starts a seed from
// the same weights.
#ifndef LANERCNN_TRAIN_SRC_INITIAL_WEIGHTS_H_
#define LANERCNN_TRAIN_SRC_INITIAL_WEIGHTS_H_

#include <cstdint>

#include "lanercnn/model/model_config.h"
#include "lanercnn/model/network.h"

namespace lanercnn::train {

model::NetworkWeights InitialWeights(const model::ModelConfig& config, uint64_t seed);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_INITIAL_WEIGHTS_H_
