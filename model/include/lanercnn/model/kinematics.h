// Kinematics: an actor's present motion state read off its past steps, the
// two kinematic rollouts every forecast is compared with — constant velocity
// and constant turn rate and velocity (CTRV) — and a multi-modal forecaster
// of straight-line variations of constant velocity with fixed, fitted
// probabilities. The evaluator's baselines and the server's forecasts of road
// users that the network does not forecast (pedestrians, cyclists) are these
// functions.
//
// Reads only past steps (indices 0 .. past_steps - 1); rollouts are exactly
// `steps` finite map-frame points at t = dt, 2 dt, ... when the state is finite.
#ifndef LANERCNN_MODEL_KINEMATICS_H_
#define LANERCNN_MODEL_KINEMATICS_H_

#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/input/window.h"
#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::model {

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

// A step that counts: valid, with a finite position.
bool IsObserved(const input::GridState& s);

// InvalidArgument when `track` has fewer than past_steps entries, dt is not
// positive and finite, or no past step is valid.
absl::StatusOr<MotionState> EstimateMotion(const input::WindowTrack& track, int past_steps,
                                           double dt, const MotionEstimateOptions& options = {});

// Constant velocity: position + velocity * t.
std::vector<mapdb::Point2> ConstantVelocityRollout(const MotionState& m, int steps, double dt);

// CTRV: the actor moves on a circle, speed v along heading h, h turning at
// the yaw rate w: x(t) = x0 + v t cos(h + w t / 2) sinc(w t / 2) (and y with
// sin), the exact closed form, straight when w = 0. v is
// MotionState::speed_along_heading (negative when reversing).
std::vector<mapdb::Point2> CtrvRollout(const MotionState& m, int steps, double dt);

// One mode of the multi-modal kinematic forecaster: a straight line at the
// constant velocity
//   R(heading_offset_rad) * (speed_scale * v + start_speed_mps * u),
// v the present velocity and u the unit vector along MotionState::heading.
// (0, 1, 0) is constant velocity and (0, 0, 0) stays put; start_speed_mps
// sets a stopped actor going along its heading, which its (jitter) velocity
// cannot. Straight lines, as in Schoeller et al. 2020 ("What the constant
// velocity model can teach us about pedestrian motion prediction"): for
// walkers and cyclists a perturbed heading beats a fitted turn rate.
struct KinematicMode {
  double heading_offset_rad = 0.0;  // Counter-clockwise.
  double speed_scale = 1.0;
  double start_speed_mps = 0.0;
  double probability = 0.0;
  bool operator==(const KinematicMode&) const = default;
};

// The modes of one kind of actor: a set for moving actors and one for
// stationary ones (MotionState::stationary). Each fitted set is sorted by
// decreasing probability, its probabilities are > 0 and sum to 1, and it
// holds constant velocity, so its best mode is never farther from the truth
// than constant velocity's forecast.
struct KinematicModeSet {
  std::span<const KinematicMode> moving;
  std::span<const KinematicMode> stationary;
};

// The sets by actor type: pedestrians, cyclists, and every other type.
struct KinematicModeTable {
  KinematicModeSet pedestrian;
  KinematicModeSet cyclist;
  KinematicModeSet other;
  const KinematicModeSet& For(input::ActorType type) const;
};

// The constants fitted on the train split (kinematics.cc says how).
const KinematicModeTable& FittedKinematicModes();

// The velocity of `mode` for the actor in state `m`.
mapdb::Point2 KinematicModeVelocity(const MotionState& m, const KinematicMode& mode);

// position + KinematicModeVelocity(m, mode) * t.
std::vector<mapdb::Point2> KinematicModeRollout(const MotionState& m, const KinematicMode& mode,
                                                int steps, double dt);

struct KinematicForecastMode {
  std::vector<mapdb::Point2> positions;
  double probability = 0.0;
};

// The first min(num_modes, size) modes of `set.stationary` or `set.moving`
// (by m.stationary), in the set's order, their probabilities divided by the
// sum of the ones taken so they sum to 1 (uniform when that sum is not
// positive). Empty when num_modes < 1 or the set is empty.
std::vector<KinematicForecastMode> MultiModalKinematicRollout(const MotionState& m,
                                                              const KinematicModeSet& set,
                                                              int num_modes, int steps, double dt);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_KINEMATICS_H_
