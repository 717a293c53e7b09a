// Windows: fixed-length slices of a recorded scene on the model's grid, the
// paper's protocol (2 s past = 20 steps, 3 s future = 30 steps, 10 Hz), as
// input::Window (the model-input contract, input/window.h).
//
// A Window holds every actor observed at the present step (the last past
// step), each as a track on the window's time grid with a validity flag per
// step, and the ids of its target actors: those the harness scores. The
// tracks are the actors' states put on the scene's grid by the one resampler
// (input/resample.h) with `WindowOptions::resample`: a recorded state on a
// grid time is that step, states of consecutive recorded frames are
// interpolated between when off the grid, and a missing recorded frame stays
// a masked step. Targets are, by default, vehicles observed at every step of
// the window (past and future); the rule is configurable. Enumeration is
// deterministic: window presents every `stride_steps` steps, and when a
// per-track cap applies the kept (actor, present) pairs are chosen by a
// seeded shuffle that depends only on (seed, recording id, actor id).
#ifndef LANERCNN_SCENES_WINDOWS_H_
#define LANERCNN_SCENES_WINDOWS_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "lanercnn/input/resample.h"
#include "lanercnn/input/window.h"
#include "lanercnn/scenes/scene.h"

namespace lanercnn::scenes {

enum class TargetRule : int {
  kVehiclesFullyObserved = 0,  // input::IsVehicleType and valid at every window step.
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
  // How states become grid steps, in seconds: 0.15 s is 1.5 steps of the
  // default dt, so a state between two recorded frames is interpolated and a
  // missing recorded frame (0.2 s between states) stays masked; nothing is
  // extrapolated past an actor's last state.
  input::ResampleOptions resample = {.on_step_tolerance = 1e-6,
                                     .max_interpolation_gap = 0.15,
                                     .max_extrapolation = 0.0};
};

// A recorded window's id: "<recording id>@<present time>", the time in seconds
// on the recording's own clock (the clock of its file, the `--at` of
// lanercnn-client predict) to the millisecond, trailing zeros dropped but one
// decimal kept: "DR_USA_Intersection_MA/vehicle_tracks_010@52.0". One rule for
// every source, whatever its frame numbering.
std::string WindowId(std::string_view recording_id, double present_time);

// Cuts `scene` into windows. Actors not observed at a window's present are
// left out of that window.
std::vector<input::Window> MakeWindows(const Scene& scene, const WindowOptions& options);

}  // namespace lanercnn::scenes

#endif  // LANERCNN_SCENES_WINDOWS_H_
