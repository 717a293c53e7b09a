#include "lanercnn/scenes/scene.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "absl/strings/str_format.h"

namespace lanercnn::scenes {

void ReadReport::Note(int64_t& counter, std::string example) {
  ++counter;
  if (examples.size() < kMaxExamples) examples.push_back(std::move(example));
}

void ReadReport::Merge(const ReadReport& o) {
  rows += o.rows;
  rows_kept += o.rows_kept;
  non_finite += o.non_finite;
  duplicate_timestamps += o.duplicate_timestamps;
  out_of_order += o.out_of_order;
  unknown_types += o.unknown_types;
  gaps += o.gaps;
  malformed += o.malformed;
  resampled_states += o.resampled_states;
  time_base_corrections += o.time_base_corrections;
  for (const std::string& e : o.examples) {
    if (examples.size() >= kMaxExamples) break;
    examples.push_back(e);
  }
}

std::string ReadReport::Summary() const {
  return absl::StrFormat(
      "rows %d kept %d: %d non-finite, %d duplicate timestamps, %d out of order, %d unknown "
      "types, %d gaps, %d malformed, %d resampled, %d time bases corrected",
      rows, rows_kept, non_finite, duplicate_timestamps, out_of_order, unknown_types, gaps,
      malformed, resampled_states, time_base_corrections);
}

namespace {

bool Finite(const std::optional<double>& v) { return !v.has_value() || std::isfinite(*v); }

}  // namespace

void NormaliseScene(Scene& scene, ReadReport& report, std::string_view file_name) {
  constexpr double kSameTime = 1e-3;
  for (Actor& actor : scene.actors) {
    std::vector<ActorState> kept;
    kept.reserve(actor.states.size());
    double previous = -INFINITY;
    for (ActorState& s : actor.states) {
      if (s.t < previous - kSameTime) {
        report.Note(report.out_of_order,
                    absl::StrFormat("%s: actor %s: t=%.3f after t=%.3f", file_name, actor.id, s.t,
                                    previous));
      }
      previous = std::max(previous, s.t);
      if (!std::isfinite(s.t) || !std::isfinite(s.x) || !std::isfinite(s.y)) {
        report.Note(report.non_finite, absl::StrFormat("%s: actor %s: non-finite state at t=%g "
                                                       "(%g, %g) dropped",
                                                       file_name, actor.id, s.t, s.x, s.y));
        continue;
      }
      if (!Finite(s.heading) || !Finite(s.vx) || !Finite(s.vy) || s.vx.has_value() != s.vy.has_value()) {
        report.Note(report.non_finite, absl::StrFormat("%s: actor %s: non-finite heading or "
                                                       "velocity at t=%.3f cleared",
                                                       file_name, actor.id, s.t));
        if (!Finite(s.heading)) s.heading.reset();
        if (!Finite(s.vx) || !Finite(s.vy) || s.vx.has_value() != s.vy.has_value()) {
          s.vx.reset();
          s.vy.reset();
        }
      }
      kept.push_back(s);
    }
    std::stable_sort(kept.begin(), kept.end(),
                     [](const ActorState& a, const ActorState& b) { return a.t < b.t; });
    std::vector<ActorState> unique;
    unique.reserve(kept.size());
    for (const ActorState& s : kept) {
      if (!unique.empty() && s.t - unique.back().t < kSameTime) {
        report.Note(report.duplicate_timestamps,
                    absl::StrFormat("%s: actor %s: duplicate timestamp t=%.3f dropped", file_name,
                                    actor.id, s.t));
        continue;
      }
      if (!unique.empty() && s.t - unique.back().t > 1.5 * scene.dt) {
        report.Note(report.gaps, absl::StrFormat("%s: actor %s: gap of %.2f s after t=%.3f",
                                                 file_name, actor.id, s.t - unique.back().t,
                                                 unique.back().t));
      }
      unique.push_back(s);
    }
    report.rows_kept += static_cast<int64_t>(unique.size());
    actor.states = std::move(unique);
  }
  std::erase_if(scene.actors, [](const Actor& a) { return a.states.empty(); });
}

absl::Status ValidateScene(const Scene& scene) {
  std::set<std::string_view> ids;
  for (size_t i = 0; i < scene.actors.size(); ++i) {
    const Actor& a = scene.actors[i];
    if (a.id.empty()) return absl::InvalidArgumentError(absl::StrFormat("actors[%d]: empty id", i));
    if (!ids.insert(a.id).second) {
      return absl::InvalidArgumentError(
          absl::StrFormat("actors[%d]: duplicate actor id '%s'", i, a.id));
    }
    if (a.states.empty()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("actors[%d] (id '%s'): no states", i, a.id));
    }
    for (size_t k = 0; k < a.states.size(); ++k) {
      const ActorState& s = a.states[k];
      if (!std::isfinite(s.t) || !std::isfinite(s.x) || !std::isfinite(s.y) ||
          !Finite(s.heading) || !Finite(s.vx) || !Finite(s.vy)) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "actors[%d].states[%d] (id '%s'): non-finite value", i, k, a.id));
      }
      if (s.vx.has_value() != s.vy.has_value()) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "actors[%d].states[%d] (id '%s'): vx and vy must be set together", i, k, a.id));
      }
      if (k > 0 && !(s.t > a.states[k - 1].t)) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "actors[%d].states[%d] (id '%s'): timestamp %.6f is not after the previous %.6f", i,
            k, a.id, s.t, a.states[k - 1].t));
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace lanercnn::scenes
