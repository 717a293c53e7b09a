// The baselines every LaneRCNN number is reported beside: constant
// velocity, constant turn rate and velocity (CTRV), and lane following at
// constant speed along the most likely lane paths (the Argoverse "NN+map"
// baseline). docs/evaluation.md ("Baselines") states each
// model, its parameters and the numbers measured with them.
//
// Promises shared by all three: Predict reads only past steps (indices
// 0 .. past_steps - 1) of the target tracks, so its output on
// PastOnly(window) is identical; it returns one prediction per target, in
// window.target_indices order, each mode exactly window.future_steps finite
// map-frame points, probabilities >= 0 summing to 1, best first. A window
// that breaks the Window contract (bad step counts, dt, target index, a
// target with no valid past step) is InvalidArgument. Nothing throws and
// nothing is cached across calls, so one instance may serve windows of
// different maps (but not concurrently: Predict is not const).
#ifndef LANERCNN_EVAL_BASELINES_H_
#define LANERCNN_EVAL_BASELINES_H_

#include <memory>
#include <numbers>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/eval/prediction.h"
#include "lanercnn/eval/predictor.h"
#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/scenes/windows.h"

namespace lanercnn::eval {

// Below this speed an actor counts as stopped: no yaw rate (CTRV) and a
// stationary forecast (lane following).
inline constexpr double kStationarySpeedMps = 0.5;

// How the present motion state is read off the past steps.
struct MotionEstimateOptions {
  // Use the present step's vx/vy when the source gives them.
  bool use_given_velocity = true;
  // Otherwise (or when false above): the velocity is the least-squares slope
  // of position over time through the last `velocity_fit_steps` valid past
  // steps (2 = the difference of the last two). 5 was the best trade-off on
  // real data (docs/evaluation.md, "Baselines").
  int velocity_fit_steps = 5;
  // Use given headings (INTERACTION psi_rad) for the present heading and the
  // yaw rate; otherwise headings come from the positions.
  bool use_given_heading = true;
  // The yaw rate is the least-squares slope of the unwrapped heading over
  // the latest `yaw_fit_steps` valid past steps that carry a given heading...
  int yaw_fit_steps = 5;
  // ... or, without given headings, over the directions of the
  // velocity_fit_steps-long position fits ending at each of the latest
  // `yaw_fit_blocks` valid steps (each direction is exactly the tangent at
  // its block's mean time on a circle, so the rate is exact there).
  int yaw_fit_blocks = 10;
  // A fit slower than this gives no heading (its direction is jitter).
  double min_heading_speed_mps = kStationarySpeedMps;
  // |yaw rate| is clamped to this (rad/s); a jittery heading otherwise makes
  // CTRV draw loops.
  double max_yaw_rate = 1.0;
  double stationary_speed_mps = kStationarySpeedMps;
};

// The present motion state of one track, from its past steps only.
struct MotionState {
  int present_index = 0;     // The last valid past step (normally past_steps - 1).
  mapdb::Point2 position;    // Position at present_index.
  double vx = 0.0;           // Map-frame velocity, m/s.
  double vy = 0.0;
  double speed = 0.0;        // |(vx, vy)|.
  bool velocity_given = false;  // vx/vy came from the source, not from positions.
  // Direction of travel: the given heading at the present when there is one
  // (and use_given_heading), else the velocity's direction, else the last
  // displacement heading advanced by yaw_rate to the present; 0 when nothing
  // gives a heading (a stopped actor with no heading field).
  double heading = 0.0;
  bool heading_known = false;
  double yaw_rate = 0.0;     // rad/s; 0 when stopped or fewer than 2 headings.
  // Speed along `heading` (CTRV's v): -speed when the velocity points against
  // the heading (reversing). Without given vx/vy it is the fitted speed
  // corrected for the arc at yaw_rate, so it is exact on a circle.
  double speed_along_heading = 0.0;
  bool stationary = false;   // speed < stationary_speed_mps.
};

// InvalidArgument when `track` has fewer than past_steps entries, dt is not
// positive and finite, or no past step is valid.
absl::StatusOr<MotionState> EstimateMotion(const scenes::WindowTrack& track, int past_steps,
                                           double dt, const MotionEstimateOptions& options = {});

// 1. Constant velocity: present position + velocity * t. One mode with
// probability 1 whatever num_modes asks for: the model has one future, and
// padding copies would only dilute brier-minFDE.
class ConstantVelocityPredictor : public Predictor {
 public:
  explicit ConstantVelocityPredictor(MotionEstimateOptions options = {}) : options_(options) {}
  std::string name() const override { return "constant_velocity"; }
  bool uses_map() const override { return false; }
  absl::StatusOr<std::vector<MultiModalPrediction>> Predict(
      const scenes::Window& window, const PredictionContext& context) override;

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
      const scenes::Window& window, const PredictionContext& context) override;

 private:
  MotionEstimateOptions options_;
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
      const scenes::Window& window, const PredictionContext& context) override;

  const LaneFollowingOptions& options() const { return options_; }

 private:
  LaneFollowingOptions options_;
};

// "constant_velocity", "ctrv" or "lane_following" with default options;
// InvalidArgument naming the known baselines otherwise.
absl::StatusOr<std::unique_ptr<Predictor>> MakeBaseline(std::string_view name);

// The names MakeBaseline accepts.
std::vector<std::string> BaselineNames();

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_BASELINES_H_
