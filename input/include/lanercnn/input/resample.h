// The one resampler: the timed states of one actor onto a time grid, the same
// rule for recorded windows (scenes::MakeWindows, hence the evaluator and the
// trainer) and for served requests (the server's scene requests), so that the
// model sees the same inputs from both.
//
// Grid step k is at time origin + k * dt. Its state is, in this order:
//   1. the first state within `on_step_tolerance` of the step time, exactly
//      (every field as recorded);
//   2. masked when the step is before the first state (nothing is
//      extrapolated backwards);
//   3. after the last state: the last state moved at constant velocity (its
//      recorded velocity, else the one of its last two states, else held),
//      heading and velocity as last recorded, when the step is at most
//      `max_extrapolation` after it; masked otherwise;
//   4. between two consecutive states at most `max_interpolation_gap` apart:
//      linearly interpolated (position; velocity when both states have it;
//      heading along the shorter arc when both have it, else the nearer
//      state's); masked otherwise (a gap too long to bridge stays a gap).
// States must be in increasing time; a state not after its predecessor, or
// with a time not finite or too far from the origin to count steps in, is
// left out. Only steps near states are visited, so a track whose timestamps
// jump far costs nothing per step of the jump.
#ifndef LANERCNN_INPUT_RESAMPLE_H_
#define LANERCNN_INPUT_RESAMPLE_H_

#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <vector>

#include "lanercnn/input/window.h"

namespace lanercnn::input {

struct TimedState {
  double t = 0.0;  // Seconds, on the same clock as the grid's origin.
  double x = 0.0;
  double y = 0.0;
  std::optional<double> heading;
  std::optional<double> vx;  // Used as a velocity only when vy is set too.
  std::optional<double> vy;
};

struct ResampleOptions {
  // A state this close to a step time (seconds) is that step's state. Tiny:
  // recorded 10 Hz data lies on the grid up to rounding, so its steps are its
  // states bit for bit; a state off the grid by more is interpolated.
  double on_step_tolerance = 1e-6;
  // Consecutive states further apart than this (seconds) leave the steps
  // between them masked.
  double max_interpolation_gap = std::numeric_limits<double>::infinity();
  // How long after the last state (seconds) a step may be extrapolated; 0:
  // only steps on or before the last state are valid.
  double max_extrapolation = 0.0;
};

struct GridStep {
  int64_t step = 0;  // k: the step at origin + k * dt.
  GridState state;   // Valid.
};

// The valid steps in [first_step, last_step] of the grid origin + k * dt,
// ascending. dt > 0.
std::vector<GridStep> ResampleToGrid(std::span<const TimedState> states, double origin, double dt,
                                     int64_t first_step, int64_t last_step,
                                     const ResampleOptions& options);

}  // namespace lanercnn::input

#endif  // LANERCNN_INPUT_RESAMPLE_H_
