#include "lanercnn/scenes/windows.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>

#include "absl/strings/str_format.h"
#include "lanercnn/scenes/selection.h"

namespace lanercnn::scenes {

namespace {

// One actor's grid steps indexed by scene frame, stored sparsely: a recording
// whose timestamps jump (a corrupt row far in the future) must not allocate a
// slot per frame of the jump.
struct FramedTrack {
  const Actor* actor = nullptr;
  std::vector<input::GridStep> frames;  // Ascending, unique.

  const input::GridState* At(int64_t frame) const {
    auto it = std::lower_bound(frames.begin(), frames.end(), frame,
                               [](const input::GridStep& e, int64_t f) { return e.step < f; });
    return it != frames.end() && it->step == frame ? &it->state : nullptr;
  }
  // Maximal runs of consecutive frames, as [first, last].
  std::vector<std::pair<int64_t, int64_t>> Runs() const {
    std::vector<std::pair<int64_t, int64_t>> runs;
    for (const input::GridStep& s : frames) {
      if (!runs.empty() && runs.back().second + 1 == s.step) {
        runs.back().second = s.step;
      } else {
        runs.emplace_back(s.step, s.step);
      }
    }
    return runs;
  }
};

}  // namespace

std::string WindowId(std::string_view recording_id, double present_time) {
  // Milliseconds, so ids stay exact for any recording clock (Argoverse's are
  // epoch seconds) and two presents at least one grid step apart never meet.
  const long long ms = std::llround(present_time * 1000.0);
  const unsigned long long magnitude = static_cast<unsigned long long>(ms < 0 ? -ms : ms);
  std::string fraction = absl::StrFormat("%03d", static_cast<int>(magnitude % 1000));
  while (fraction.size() > 1 && fraction.back() == '0') fraction.pop_back();
  return absl::StrFormat("%s@%s%d.%s", recording_id, ms < 0 ? "-" : "", magnitude / 1000,
                         fraction);
}

std::vector<input::Window> MakeWindows(const Scene& scene, const WindowOptions& options) {
  std::vector<input::Window> windows;
  if (scene.actors.empty() || options.past_steps < 1 || options.future_steps < 0 ||
      options.stride_steps < 1) {
    return windows;
  }
  double t0 = INFINITY;
  for (const Actor& a : scene.actors) {
    if (!a.states.empty()) t0 = std::min(t0, a.states.front().t);
  }
  const double dt = options.dt;
  std::vector<FramedTrack> tracks;
  tracks.reserve(scene.actors.size());
  std::vector<input::TimedState> timed;
  for (const Actor& a : scene.actors) {
    timed.clear();
    for (const ActorState& s : a.states) timed.push_back({s.t, s.x, s.y, s.heading, s.vx, s.vy});
    FramedTrack ft;
    ft.actor = &a;
    ft.frames = input::ResampleToGrid(timed, t0, dt, 0, std::numeric_limits<int64_t>::max(),
                                      options.resample);
    if (ft.frames.empty()) continue;
    tracks.push_back(std::move(ft));
  }

  const int past = options.past_steps;
  const int future = options.future_steps;
  std::vector<std::string> focal(scene.focal_actor_ids.begin(), scene.focal_actor_ids.end());
  std::sort(focal.begin(), focal.end());
  auto is_target_kind = [&](const Actor& a) {
    switch (options.targets) {
      case TargetRule::kVehiclesFullyObserved: return input::IsVehicleType(a.type);
      case TargetRule::kFocalOnly: return std::binary_search(focal.begin(), focal.end(), a.id);
      case TargetRule::kAllFullyObserved: return true;
    }
    return false;
  };

  // Candidate (present frame -> target track indices).
  std::map<int64_t, std::vector<size_t>> targets_at;
  for (size_t ti = 0; ti < tracks.size(); ++ti) {
    const FramedTrack& ft = tracks[ti];
    if (!is_target_kind(*ft.actor)) continue;
    // Presents on the grid past - 1 + k * stride whose whole window lies in
    // one run of consecutive frames.
    std::vector<int64_t> presents;
    const int64_t stride = options.stride_steps;
    for (const auto& [first, last] : ft.Runs()) {
      const int64_t lowest = std::max<int64_t>(first + past - 1, past - 1);
      int64_t present = past - 1 + ((lowest - (past - 1) + stride - 1) / stride) * stride;
      for (; present + future <= last; present += stride) presents.push_back(present);
    }
    if (options.max_windows_per_track > 0 &&
        static_cast<int>(presents.size()) > options.max_windows_per_track) {
      std::mt19937_64 rng(StableHash(ft.actor->id, StableHash(scene.recording_id, options.seed + 1)));
      std::shuffle(presents.begin(), presents.end(), rng);
      presents.resize(options.max_windows_per_track);
      std::sort(presents.begin(), presents.end());
    }
    for (int64_t p : presents) targets_at[p].push_back(ti);
  }

  for (const auto& [present, target_tracks] : targets_at) {
    input::Window w;
    w.source = scene.source;
    w.recording_id = scene.recording_id;
    w.map_id = scene.map_id;
    w.present_frame = present;
    w.present_time = t0 + static_cast<double>(present) * dt;
    w.id = WindowId(scene.recording_id, w.present_time);
    w.past_steps = past;
    w.future_steps = future;
    w.dt = dt;
    std::vector<size_t> order = target_tracks;
    for (size_t ti = 0; ti < tracks.size(); ++ti) {
      if (tracks[ti].At(present) != nullptr &&
          std::find(target_tracks.begin(), target_tracks.end(), ti) == target_tracks.end()) {
        order.push_back(ti);
      }
    }
    for (size_t k = 0; k < order.size(); ++k) {
      const FramedTrack& ft = tracks[order[k]];
      input::WindowTrack t;
      t.id = ft.actor->id;
      t.type = ft.actor->type;
      t.length = ft.actor->length;
      t.width = ft.actor->width;
      t.steps.resize(past + future);
      for (int i = 0; i < past + future; ++i) {
        if (const input::GridState* s = ft.At(present - past + 1 + i)) t.steps[i] = *s;
      }
      w.tracks.push_back(std::move(t));
      if (k < target_tracks.size()) w.target_indices.push_back(static_cast<int>(k));
    }
    windows.push_back(std::move(w));
  }
  return windows;
}

}  // namespace lanercnn::scenes
