// What a target did in its ground-truth future, to break the metrics down by
// manoeuvre. Turns are a minority of targets on most datasets, so an average
// over all of them can hide a model that only ever forecasts straight ahead;
// the breakdown shows it.
//
// The classification looks at the ground truth only (past and future), never
// at a prediction: a target that travels less than `min_travel_m` in the
// future is stationary; otherwise the change of heading from the present to
// the end of the future decides — at least `turn_rad` counter-clockwise is a
// left turn, clockwise a right turn, less is straight. Headings are directions
// of travel measured over at least `heading_baseline_m` of path (robust to
// position noise), falling back to the recorded heading.
#ifndef LANERCNN_EVAL_SRC_MANOEUVRE_H_
#define LANERCNN_EVAL_SRC_MANOEUVRE_H_

#include <numbers>
#include <string_view>

#include "lanercnn/input/window.h"

namespace lanercnn::eval {

enum class Manoeuvre { kStationary, kStraight, kLeftTurn, kRightTurn };

// "stationary", "straight", "left turn", "right turn".
std::string_view ManoeuvreName(Manoeuvre manoeuvre);

struct ManoeuvreOptions {
  double min_travel_m = 2.0;
  double turn_rad = std::numbers::pi / 6;  // 30 degrees.
  double heading_baseline_m = 1.0;
};

// `target` must be one of `window`'s tracks with every step valid (as
// targets are).
Manoeuvre ClassifyManoeuvre(const input::Window& window, const input::WindowTrack& target,
                            const ManoeuvreOptions& options = {});

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_SRC_MANOEUVRE_H_
