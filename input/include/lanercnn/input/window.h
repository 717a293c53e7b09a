// The model-input contract: what the engine, the trainer, the evaluator and
// the server hand the model, whichever way the states were recorded.
//
// A Window is a scene on one time grid: every actor observed at the present
// step (the last past step) as a WindowTrack of GridStates, one per grid step,
// each valid or masked, plus the indices of the tracks to forecast. Positions
// are in the map's local metric frame (metres; heading radians
// counter-clockwise from +x). A valid GridState is a recorded state on that
// step or the resampler's estimate of one (input/resample.h); a masked step
// holds no information and its fields are not read.
#ifndef LANERCNN_INPUT_WINDOW_H_
#define LANERCNN_INPUT_WINDOW_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "lanercnn/input/actor_type.h"

namespace lanercnn::input {

// The time grid: past_steps steps up to and including the present, then
// future_steps, dt apart (the paper's protocol: 20 + 30 steps at 10 Hz).
struct Grid {
  double dt = 0.1;
  int past_steps = 20;  // Including the present.
  int future_steps = 30;

  int steps() const { return past_steps + future_steps; }
  int present_index() const { return past_steps - 1; }
};

struct GridState {
  bool valid = false;
  double x = 0.0;
  double y = 0.0;
  std::optional<double> heading;
  std::optional<double> vx;  // vx and vy are set together.
  std::optional<double> vy;
};

struct WindowTrack {
  std::string id;
  ActorType type = ActorType::kUnknown;
  std::optional<double> length;
  std::optional<double> width;
  // past_steps + future_steps entries; index past_steps - 1 is the present.
  std::vector<GridState> steps;
};

struct Window {
  std::string id;            // Recorded: scenes::WindowId; served: the request id.
  std::string source;
  std::string recording_id;
  std::string map_id;
  int64_t present_frame = 0; // Frame index of the present in the scene's grid.
  double present_time = 0.0; // Scene time of the present, seconds.
  int past_steps = 0;
  int future_steps = 0;
  double dt = 0.1;
  std::vector<WindowTrack> tracks;  // Every actor valid at the present; targets first.
  std::vector<int> target_indices;  // Indices into `tracks`.

  Grid grid() const { return {dt, past_steps, future_steps}; }
  const GridState& present(const WindowTrack& t) const { return t.steps[past_steps - 1]; }
};

// `window` with exactly `past_steps` past steps ending at the same present:
// the oldest steps are dropped when there are more, unobserved steps are
// prepended when there are fewer (an actor seen for 1 s is, to a model of
// 2 s, an actor whose first second is not observed). past_steps >= 1.
Window WithPastSteps(const Window& window, int past_steps);

}  // namespace lanercnn::input

#endif  // LANERCNN_INPUT_WINDOW_H_
