// Windows: fixed-length slices of a scene for forecasting, the paper's
// protocol (2 s past = 20 steps, 3 s future = 30 steps, 10 Hz).
//
// A Window holds every actor observed at the present step (the last past
// step), each as a track on the window's time grid with a validity flag per
// step, and the ids of its target actors: those the harness scores. Targets
// are, by default, vehicles observed at every step of the window (past and
// future); the rule is configurable. Enumeration is deterministic: window
// presents every `stride_steps` steps, and when a per-track cap applies the
// kept (actor, present) pairs are chosen by a seeded shuffle that depends
// only on (seed, recording id, actor id).
#ifndef LANERCNN_SCENES_WINDOWS_H_
#define LANERCNN_SCENES_WINDOWS_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "lanercnn/scenes/scene.h"

namespace lanercnn::scenes {

enum class TargetRule : int {
  kVehiclesFullyObserved = 0,  // IsVehicleType and valid at every window step.
  kFocalOnly = 1,              // The scene's focal actors (Argoverse), fully observed.
  kAllFullyObserved = 2,       // Any type, valid at every window step.
};

struct WindowOptions {
  int past_steps = 20;    // Including the present step.
  int future_steps = 30;
  double dt = 0.1;        // Grid step; scenes must be sampled at this rate.
  int stride_steps = 10;  // Distance between consecutive presents.
  TargetRule targets = TargetRule::kVehiclesFullyObserved;
  int max_windows_per_track = 0;  // 0: no cap.
  uint64_t seed = 0;
  // States within this fraction of dt of a grid time count for that step.
  double grid_tolerance = 0.3;
};

struct GridState {
  bool valid = false;
  double x = 0.0;
  double y = 0.0;
  std::optional<double> heading;
  std::optional<double> vx;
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
  std::string id;            // "<recording_id>@<present frame>"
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

  const GridState& present(const WindowTrack& t) const { return t.steps[past_steps - 1]; }
};

// Cuts `scene` into windows. Actors not observed at a window's present are
// left out of that window.
std::vector<Window> MakeWindows(const Scene& scene, const WindowOptions& options);

// `window` with exactly `past_steps` past steps ending at the same present:
// the oldest steps are dropped when there are more, unobserved steps are
// prepended when there are fewer (an actor seen for 1 s is, to a model of
// 2 s, an actor whose first second is not observed). past_steps >= 1.
Window WithPastSteps(const Window& window, int past_steps);

}  // namespace lanercnn::scenes

#endif  // LANERCNN_SCENES_WINDOWS_H_
