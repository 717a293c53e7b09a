#include "lanercnn/eval/predictor.h"

namespace lanercnn::eval {

input::Window PastOnly(const input::Window& window) {
  input::Window w = window;
  for (input::WindowTrack& t : w.tracks) {
    for (size_t i = static_cast<size_t>(w.past_steps); i < t.steps.size(); ++i) {
      t.steps[i] = input::GridState{};
    }
  }
  return w;
}

}  // namespace lanercnn::eval
