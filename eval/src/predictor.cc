#include "lanercnn/eval/predictor.h"

namespace lanercnn::eval {

scenes::Window PastOnly(const scenes::Window& window) {
  scenes::Window w = window;
  for (scenes::WindowTrack& t : w.tracks) {
    for (size_t i = static_cast<size_t>(w.past_steps); i < t.steps.size(); ++i) {
      t.steps[i] = scenes::GridState{};
    }
  }
  return w;
}

}  // namespace lanercnn::eval
