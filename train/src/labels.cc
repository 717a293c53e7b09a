#include "lanercnn/train/labels.h"

#include <cmath>
#include <limits>

#include "absl/strings/str_format.h"

namespace lanercnn::train {

double GroundTruthFinalHeading(const input::Window& window, const input::WindowTrack& track,
                               int future_steps, double present_heading) {
  const int last = window.past_steps + future_steps - 1;
  const input::GridState& end = track.steps[last];
  if (end.heading.has_value() && std::isfinite(*end.heading)) return *end.heading;
  for (int i = last - 1; i >= window.past_steps - 1; --i) {
    const input::GridState& s = track.steps[i];
    if (!s.valid) continue;
    const double dx = end.x - s.x, dy = end.y - s.y;
    if (std::hypot(dx, dy) >= 0.1) return std::atan2(dy, dx);
  }
  return present_heading;
}

absl::StatusOr<ActorLabel> MakeActorLabel(const model::SceneInput& input,
                                          const input::Window& window, int32_t actor,
                                          const LabelOptions& options) {
  if (actor < 0 || actor >= static_cast<int32_t>(input.actors.size())) {
    return absl::InvalidArgumentError(absl::StrFormat("actor %d out of range", actor));
  }
  const model::EncodedActor& a = input.actors[actor];
  const input::WindowTrack& track = window.tracks[a.track_index];
  const int t = input.config.future_steps;
  if (window.future_steps < t ||
      static_cast<int>(track.steps.size()) < window.past_steps + window.future_steps) {
    return absl::FailedPreconditionError("window is shorter than the model's future");
  }
  const double c = std::cos(a.frame.heading), s = std::sin(a.frame.heading);
  ActorLabel label;
  label.actor = actor;
  for (int k = 0; k < t; ++k) {
    const input::GridState& g = track.steps[window.past_steps + k];
    if (!g.valid) {
      return absl::FailedPreconditionError(
          absl::StrFormat("actor %s: future step %d not observed", track.id, k + 1));
    }
    const double dx = g.x - a.frame.x, dy = g.y - a.frame.y;
    label.future.emplace_back(c * dx + s * dy, -s * dx + c * dy);
  }
  // The label's end is the model's horizon (future_steps), which is the
  // window's last step when both agree (the usual case).
  const model::Vec2& end = label.future.back();
  double best = std::numeric_limits<double>::infinity();
  for (int32_t i = 0; i < a.num_nodes; ++i) {
    const model::PoolVector& n = input.node_geometry[a.first_node + i];
    const double d = std::hypot(n.x - end.x(), n.y - end.y());
    if (d < best) best = d, label.positive = i;
  }
  if (!(best <= options.max_positive_distance_m)) {
    return absl::NotFoundError(absl::StrFormat(
        "actor %s: ground-truth end is %.1f m from its LaneRoI (limit %.1f m)", track.id, best,
        options.max_positive_distance_m));
  }
  label.positive_distance_m = static_cast<float>(best);
  const double final_map = GroundTruthFinalHeading(window, track, t, a.frame.heading);
  label.goal_target = GoalTargetOf(input.node_geometry[a.first_node + label.positive], end,
                                   final_map - a.frame.heading);
  return label;
}

std::array<float, 4> GoalTargetOf(const model::PoolVector& n, const model::Vec2& end,
                                  double end_heading) {
  const double nc = std::cos(n.heading), ns = std::sin(n.heading);
  const double dx = end.x() - n.x, dy = end.y() - n.y;
  const double relative = model::WrapAngle(end_heading - n.heading);
  return {static_cast<float>(nc * dx + ns * dy), static_cast<float>(-ns * dx + nc * dy),
          static_cast<float>(std::sin(relative)), static_cast<float>(std::cos(relative))};
}

std::array<float, 4> GoalTargetAt(const model::SceneInput& input, const ActorLabel& label,
                                  int32_t local) {
  const model::EncodedActor& a = input.actors[label.actor];
  const model::PoolVector& positive = input.node_geometry[a.first_node + label.positive];
  const double end_heading =
      positive.heading + std::atan2(label.goal_target[2], label.goal_target[3]);
  return GoalTargetOf(input.node_geometry[a.first_node + local], label.future.back(), end_heading);
}

std::vector<int32_t> NegativeNodes(const model::SceneInput& input, const ActorLabel& label,
                                   double radius_m) {
  const model::EncodedActor& a = input.actors[label.actor];
  const model::Vec2& end = label.future.back();
  std::vector<int32_t> out;
  for (int32_t i = 0; i < a.num_nodes; ++i) {
    const model::PoolVector& n = input.node_geometry[a.first_node + i];
    if (std::hypot(n.x - end.x(), n.y - end.y()) > radius_m) out.push_back(i);
  }
  return out;
}

}  // namespace lanercnn::train
