// The LaneRCNN engine behind the evaluation harness's Predictor interface.
//
// Each window is one engine call: the region covering every actor's LaneRoI
// is loaded from the context's store, every track of the window is context
// (it gets a LaneRoI and takes part in the interactor), and the window's
// targets are forecast. Targets without a LaneRoI get the engine's
// constant-velocity fallback; the adapter counts them (and the stage times)
// so the CLI can report them.
#ifndef LANERCNN_EVAL_LANERCNN_PREDICTOR_H_
#define LANERCNN_EVAL_LANERCNN_PREDICTOR_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "lanercnn/eval/predictor.h"
#include "lanercnn/model/engine.h"

namespace lanercnn::eval {

struct LaneRcnnStats {
  int64_t windows = 0;
  int64_t targets = 0;
  int64_t fallback_targets = 0;  // Forecast kinematically (no LaneRoI).
  model::StageTimings total;     // Summed over windows.
};

class LaneRcnnPredictor : public Predictor {
 public:
  explicit LaneRcnnPredictor(model::Engine engine, std::string name = "lanercnn");
  std::string name() const override { return name_; }
  absl::StatusOr<std::vector<MultiModalPrediction>> Predict(
      const input::Window& window, const PredictionContext& context) override;
  const LaneRcnnStats& stats() const { return stats_; }
  const model::Engine& engine() const { return engine_; }

 private:
  model::Engine engine_;
  std::string name_;
  LaneRcnnStats stats_;
};

// From a weights file.
absl::StatusOr<std::unique_ptr<LaneRcnnPredictor>> MakeLaneRcnnPredictor(
    const std::string& weights_path);
// Seeded random weights with the default config: for exercising the pipeline
// before (or without) a trained model; never what the product serves.
std::unique_ptr<LaneRcnnPredictor> MakeRandomLaneRcnnPredictor(uint32_t seed);

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_LANERCNN_PREDICTOR_H_
