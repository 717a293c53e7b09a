// Predictor: what the evaluation harness scores. Baselines and the LaneRCNN
// model implement the same interface.
//
// Predict sees one window and must use only its past steps (indices
// 0 .. past_steps - 1 of each track): the harness never shows future steps of
// any actor to a predictor, but a predictor must not read them either (the
// tests of each predictor check that its output does not change when the
// future is scrambled). It returns one prediction per target, in the order of
// window.target_indices, each with up to `num_modes` modes of
// window.future_steps positions in the map frame, best first.
#ifndef LANERCNN_EVAL_PREDICTOR_H_
#define LANERCNN_EVAL_PREDICTOR_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/eval/prediction.h"
#include "lanercnn/input/window.h"
#include "lanercnn/mapdb/region_source.h"

namespace lanercnn::eval {

struct PredictionContext {
  // Where the window's map regions come from; null for map-free predictors.
  mapdb::RegionSource* regions = nullptr;
  int num_modes = 6;
};

class Predictor {
 public:
  virtual ~Predictor() = default;
  virtual std::string name() const = 0;
  // Whether Predict reads context.regions; the harness fills its store with
  // the windows' maps only for predictors that do.
  virtual bool uses_map() const { return true; }
  virtual absl::StatusOr<std::vector<MultiModalPrediction>> Predict(
      const input::Window& window, const PredictionContext& context) = 0;
};

// A copy of `window` whose future steps carry no information (positions
// zeroed, valid = false): what a predictor is allowed to see.
input::Window PastOnly(const input::Window& window);

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_PREDICTOR_H_
