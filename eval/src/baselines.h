// The baselines every LaneRCNN number is reported beside: constant
// velocity, constant turn rate and velocity (CTRV), lane following at
// constant speed along the most likely lane paths (the Argoverse "NN+map"
// baseline), and the multi-modal kinematic forecaster (constant velocity and
// fitted variations of its heading and speed). docs/evaluation.md
// ("Baselines") states each model, its parameters and the numbers measured
// with them.
//
// Promises shared by all four: Predict reads only past steps (indices
// 0 .. past_steps - 1) of the target tracks, so its output on
// PastOnly(window) is identical; it returns one prediction per target, in
// window.target_indices order, each mode exactly window.future_steps finite
// map-frame points, probabilities >= 0 summing to 1, best first. A window
// that breaks the Window contract (bad step counts, dt, target index, a
// target with no valid past step) is InvalidArgument. Nothing throws and
// nothing is cached across calls, so one instance may serve windows of
// different maps (but not concurrently: Predict is not const).
#ifndef LANERCNN_EVAL_SRC_BASELINES_H_
#define LANERCNN_EVAL_SRC_BASELINES_H_

#include <memory>
#include <numbers>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/eval/prediction.h"
#include "lanercnn/eval/predictor.h"
#include "lanercnn/input/window.h"
#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/model/kinematics.h"

namespace lanercnn::eval {

// The motion state and the kinematic rollouts are model/'s (kinematics.h),
// shared with the server's forecasts for road users off the lane graph.
using model::EstimateMotion;
using model::kStationarySpeedMps;
using model::MotionEstimateOptions;
using model::MotionState;

// 1. Constant velocity: present position + velocity * t. One mode with
// probability 1 whatever num_modes asks for: the model has one future, and
// padding copies would only dilute brier-minFDE.
class ConstantVelocityPredictor : public Predictor {
 public:
  explicit ConstantVelocityPredictor(MotionEstimateOptions options = {}) : options_(options) {}
  std::string name() const override { return "constant_velocity"; }
  bool uses_map() const override { return false; }
  absl::StatusOr<std::vector<MultiModalPrediction>> Predict(
      const input::Window& window, const PredictionContext& context) override;

 private:
  MotionEstimateOptions options_;
};

// 2. CTRV: the actor moves on a circle, speed v along heading h, h turning at
// the yaw rate w: x(t) = x0 + v t cos(h + w t / 2) sinc(w t / 2) (and y with
// sin), the exact closed form, straight when w = 0. v is
// MotionState::speed_along_heading (negative when reversing), h and w as
// EstimateMotion gives them; the model is exact on a circular arc both with
// given heading/velocity and from positions alone. One mode.
class CtrvPredictor : public Predictor {
 public:
  explicit CtrvPredictor(MotionEstimateOptions options = {}) : options_(options) {}
  std::string name() const override { return "ctrv"; }
  bool uses_map() const override { return false; }
  absl::StatusOr<std::vector<MultiModalPrediction>> Predict(
      const input::Window& window, const PredictionContext& context) override;

 private:
  MotionEstimateOptions options_;
};

// 4. Multi-modal kinematic: min(num_modes, K) straight-line modes per target
// from model::MultiModalKinematicRollout, with the set of the target's type
// (pedestrian, cyclist, other) and motion (moving or stationary) from
// `modes` (default: the constants fitted on the train split), best first.
// It holds constant velocity, so its min-FDE at K is never above constant
// velocity's when K covers the set.
class KinematicMultiModalPredictor : public Predictor {
 public:
  explicit KinematicMultiModalPredictor(
      MotionEstimateOptions options = {},
      const model::KinematicModeTable& modes = model::FittedKinematicModes())
      : options_(options), modes_(modes) {}
  std::string name() const override { return "kinematic_multimodal"; }
  bool uses_map() const override { return false; }
  absl::StatusOr<std::vector<MultiModalPrediction>> Predict(
      const input::Window& window, const PredictionContext& context) override;

 private:
  MotionEstimateOptions options_;
  model::KinematicModeTable modes_;  // Views of arrays that outlive the predictor.
};

struct LaneFollowingOptions {
  MotionEstimateOptions motion;
  // Region loaded per target: present position +- (speed * horizon + this).
  double region_margin_m = 30.0;
  // Start nodes: up to this many nearest nodes whose heading is within
  // max_start_heading_diff of the direction of travel, at most
  // max_start_distance_m from the present position (one per lane).
  int start_candidates = 64;
  double max_start_distance_m = 5.0;
  double max_start_heading_diff_rad = std::numbers::pi / 4.0;
  // A path is long enough at speed * horizon + this; shorter paths end where
  // the lane graph (or the region) ends and are extrapolated straight.
  double path_margin_m = 10.0;
  // DFS caps: paths enumerated per start node, and in all.
  int max_paths_per_start = 32;
  int max_paths = 128;
  // Modes whose final points are closer than this are one mode (the better
  // scored kept).
  double duplicate_end_distance_m = 2.0;
  // The initial lateral offset from the centreline decays linearly to 0 over
  // this time; <= 0 means the whole horizon (the specified baseline).
  // Keeping the offset (1e9) plus lateral_velocity_tau_s = 1 measured 2.6-3.9%
  // lower minFDE6 on INTERACTION and Argoverse 1 (docs/evaluation.md).
  double offset_decay_s = 0.0;
  // > 0: the actor's lateral speed relative to the path at the start
  // (speed * sin(heading misalignment)) adds an offset that grows as
  // v_lat * tau * (1 - exp(-t / tau)) (and decays with the offset above).
  double lateral_velocity_tau_s = 0.0;
  // Path score (lower is better), in metres-equivalent:
  //   lateral_weight * |lateral offset at the start| (m)
  // + heading_weight * |path heading - direction of travel| (rad)
  // + past_weight * mean distance of the past positions to the start lane and
  //   the lanes before it (m)
  // + yaw_weight * |path heading change over the next yaw_horizon_s of travel
  //   - yaw_rate * yaw_horizon_s| (rad).
  double lateral_weight = 1.0;
  double heading_weight = 2.0;
  double past_weight = 1.0;
  double yaw_weight = 2.0;
  double yaw_horizon_s = 1.0;
  // Probabilities = softmax(-score / temperature) over the kept modes.
  double temperature = 1.0;
};

// 3. Lane following at constant speed along the K best lane paths (see
// LaneFollowingOptions and docs/evaluation.md). Falls back to constant
// velocity (one mode) when there is no store, the window has no map id, the
// store has no such map, or no lane qualifies as a start; a stopped actor
// (speed < stationary_speed_mps) gets one stationary mode. Store errors other
// than NotFound are returned.
class LaneFollowingPredictor : public Predictor {
 public:
  explicit LaneFollowingPredictor(LaneFollowingOptions options = {}) : options_(options) {}
  std::string name() const override { return "lane_following"; }
  absl::StatusOr<std::vector<MultiModalPrediction>> Predict(
      const input::Window& window, const PredictionContext& context) override;

  const LaneFollowingOptions& options() const { return options_; }

 private:
  LaneFollowingOptions options_;
};

// "constant_velocity", "ctrv", "lane_following" or "kinematic_multimodal"
// with default options; InvalidArgument naming the known baselines otherwise.
absl::StatusOr<std::unique_ptr<Predictor>> MakeBaseline(std::string_view name);

// The names MakeBaseline accepts.
std::vector<std::string> BaselineNames();

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_SRC_BASELINES_H_
