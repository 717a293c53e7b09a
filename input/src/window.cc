#include "lanercnn/input/window.h"

#include <algorithm>
#include <cstddef>

namespace lanercnn::input {

Window WithPastSteps(const Window& window, int past_steps) {
  Window out = window;
  out.past_steps = past_steps;
  const int shift = past_steps - window.past_steps;  // > 0: steps to prepend.
  for (WindowTrack& t : out.tracks) {
    if (shift > 0) {
      t.steps.insert(t.steps.begin(), static_cast<size_t>(shift), GridState{});
    } else if (shift < 0) {
      t.steps.erase(t.steps.begin(), t.steps.begin() + std::min<ptrdiff_t>(-shift, std::ssize(t.steps)));
    }
  }
  return out;
}

}  // namespace lanercnn::input
