// TorchNetwork: the libtorch twin of the Eigen network (model/network.h),
// the one that trains.
//
// Promises:
//  * Built from a ModelConfig, it holds exactly the tensors of
//    ExpectedTensors(config): the same names, the same (PyTorch) shapes, in the
//    same order. Every parameter is a leaf tensor with requires_grad.
//  * Forward / Refine do the engine's arithmetic (network.h's header comment,
//    layers.h, lane_conv.h) on the same SceneInput, so with the same weights
//    both give the same logits, residuals and refinement outputs up to float
//    rounding (tests/train/parity_test.cc holds them within 1e-4).
//  * ToWeights / Export copy every parameter into a NetworkWeights through
//    ParamRef / ReadTorchLayout, so the exported .safetensors file is the one
//    Engine::Load reads; LoadWeights is the inverse (fine-tuning, parity).
//  * Errors are absl::Status: c10::Error thrown by libtorch is caught at this
//    boundary and returned as Internal.
// Initialisation is InitialWeights(config, seed) (PyTorch's defaults, drawn
// from a seeded generator), the native backend's, so a seed gives the same
// network anywhere.
// Not thread-safe for concurrent training; Forward itself only reads.
#ifndef LANERCNN_TRAIN_TORCH_NETWORK_H_
#define LANERCNN_TRAIN_TORCH_NETWORK_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <torch/types.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/model/model_config.h"
#include "lanercnn/model/network.h"
#include "lanercnn/train/scene_tensors.h"

namespace lanercnn::train {

struct NamedTensor {
  std::string name;
  torch::Tensor tensor;
};

struct TorchOutput {
  torch::Tensor node_features;  // [N, C] final RoI embeddings.
  torch::Tensor goal_logits;    // [N].
  torch::Tensor goal_residuals; // [N, 4] along, across, sin, cos.
};

class TorchNetwork {
 public:
  // PyTorch-default initialisation from `seed`.
  static absl::StatusOr<TorchNetwork> Create(const model::ModelConfig& config, uint64_t seed);
  // A copy of `weights` (its config and every tensor).
  static absl::StatusOr<TorchNetwork> FromWeights(const model::NetworkWeights& weights);

  TorchNetwork(TorchNetwork&&) noexcept;
  TorchNetwork& operator=(TorchNetwork&&) noexcept;
  ~TorchNetwork();

  const model::ModelConfig& config() const;
  // In ExpectedTensors(config) order.
  const std::vector<NamedTensor>& parameters() const;
  int64_t NumParameters() const;

  // The forward pass up to the heads (NetworkForward's twin).
  absl::StatusOr<TorchOutput> Forward(const SceneTensors& input) const;
  // The refinement head (RefineForward's twin): `items` proposals whose
  // waypoint vectors are pair targets item * future_steps + k. [items, 2T].
  absl::StatusOr<torch::Tensor> Refine(const torch::Tensor& node_features,
                                       const PoolTensors& pairs, int64_t items) const;

  // Engine weights holding a copy of every parameter.
  model::NetworkWeights ToWeights() const;
  // Copies `weights` into the parameters (in place; the optimiser's view of
  // them stays valid). InvalidArgument when the config's tensors differ.
  absl::Status LoadWeights(const model::NetworkWeights& weights);
  // ToWeights written as .safetensors, atomically (SafetensorsWriter::Write).
  absl::Status Export(const std::string& path) const;

 private:
  struct Impl;
  explicit TorchNetwork(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Every parameter's values, in order (a snapshot, e.g. for tests).
std::vector<std::vector<float>> ParameterValues(const TorchNetwork& network);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_TORCH_NETWORK_H_
