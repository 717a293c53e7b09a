// Small lookups the scene reader tests share.
#ifndef LANERCNN_TESTS_SCENES_SCENE_TEST_UTIL_H_
#define LANERCNN_TESTS_SCENES_SCENE_TEST_UTIL_H_

#include <string_view>
#include <vector>

#include "lanercnn/scenes/scene.h"

namespace lanercnn::scenes {

// The actor with `id`, or nullptr.
inline const Actor* FindActor(const Scene& scene, std::string_view id) {
  for (const Actor& a : scene.actors) {
    if (a.id == id) return &a;
  }
  return nullptr;
}

// The times of an actor's states, in order.
inline std::vector<double> Times(const Actor& a) {
  std::vector<double> t;
  for (const ActorState& s : a.states) t.push_back(s.t);
  return t;
}

}  // namespace lanercnn::scenes

#endif  // LANERCNN_TESTS_SCENES_SCENE_TEST_UTIL_H_
