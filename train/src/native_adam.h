// Adam on the engine's own tensors: the update of adam.h (torch.optim.Adam
// without weight decay or AMSGrad, written out) over the ParamRef lists of a
// NetworkWeights and a gradient holder of the same shapes (ZerosLike), so the
// native trainer needs no tensor library:
//
//   t += 1;  m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
//   p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
//
// The moments are NetworkWeights-shaped too, so a checkpoint writes them with
// the parameters' names and layouts ("adam_m/<name>", "adam_v/<name>").
#ifndef LANERCNN_TRAIN_SRC_NATIVE_ADAM_H_
#define LANERCNN_TRAIN_SRC_NATIVE_ADAM_H_

#include <cstdint>

#include "lanercnn/model/network.h"

namespace lanercnn::train {

struct AdamOptions {
  double beta1 = 0.9;
  double beta2 = 0.999;
  double epsilon = 1e-8;
};

class NativeAdam {
 public:
  // Moments shaped like `weights`, zero.
  explicit NativeAdam(const model::NetworkWeights& weights, AdamOptions options = {});

  // Scales `grads` so their global L2 norm (summed in double, in Parameters()
  // order) is at most `max_norm` (<= 0: no change). Returns the norm before.
  static double ClipGradNorm(model::NetworkWeights& grads, double max_norm);

  // One update of `weights` with `grads`.
  void Step(model::NetworkWeights& weights, model::NetworkWeights& grads, double learning_rate);

  int64_t steps() const { return steps_; }
  void set_steps(int64_t steps) { steps_ = steps; }
  model::NetworkWeights& first_moments() { return m_; }
  model::NetworkWeights& second_moments() { return v_; }

 private:
  AdamOptions options_;
  model::NetworkWeights m_, v_;
  int64_t steps_ = 0;
};

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_NATIVE_ADAM_H_
