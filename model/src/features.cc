#include "lanercnn/model/features.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "lanercnn/model/geometry.h"

namespace lanercnn::model {

absl::StatusOr<ActorFrame> ActorFrameOf(const input::Window& window,
                                        const input::WindowTrack& track) {
  if (window.past_steps < 1 || static_cast<int>(track.steps.size()) < window.past_steps) {
    return absl::InvalidArgumentError(absl::StrFormat("actor %s: no past steps", track.id));
  }
  const input::GridState& present = track.steps[window.past_steps - 1];
  if (!present.valid) {
    return absl::InvalidArgumentError(
        absl::StrFormat("actor %s: not observed at the present step", track.id));
  }
  ActorFrame frame{present.x, present.y, 0.0};
  if (present.heading.has_value()) {
    frame.heading = *present.heading;
    return frame;
  }
  for (int i = window.past_steps - 2; i >= 0; --i) {
    const input::GridState& s = track.steps[i];
    if (!s.valid) continue;
    const double dx = present.x - s.x;
    const double dy = present.y - s.y;
    if (std::hypot(dx, dy) >= 0.1) {
      frame.heading = std::atan2(dy, dx);
      return frame;
    }
  }
  frame.heading_observed = false;
  return frame;
}

absl::StatusOr<Eigen::MatrixXf> NodeFeatures(const mapdb::RegionGraph& region, const LaneRoi& roi,
                                             const input::Window& window,
                                             const input::WindowTrack& track,
                                             const FeatureOptions& options,
                                             const ActorFrame* given_frame) {
  if (options.past_steps < 2 || options.past_steps > window.past_steps) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "feature past_steps %d must be in [2, %d] (the window's past)", options.past_steps,
        window.past_steps));
  }
  auto frame_or = given_frame != nullptr ? absl::StatusOr<ActorFrame>(*given_frame)
                                         : ActorFrameOf(window, track);
  if (!frame_or.ok()) return frame_or.status();
  const ActorFrame frame = *frame_or;
  const double c = std::cos(frame.heading), s = std::sin(frame.heading);
  // World -> actor frame.
  auto to_actor = [&](double x, double y) {
    const double dx = x - frame.x, dy = y - frame.y;
    return Vec2(c * dx + s * dy, -s * dx + c * dy);
  };
  const int dim = NodeFeatureDim(options);
  const int n = roi.size();
  Eigen::MatrixXf f = Eigen::MatrixXf::Zero(n, dim);

  // Lane neighbours along the lane for curvature: the first predecessor and
  // successor at hop 1 inside the RoI.
  std::vector<int32_t> pred(n, -1), succ(n, -1);
  for (size_t e = 0; e < roi.suc[0].size(); ++e) {
    if (succ[roi.suc[0].u[e]] < 0) succ[roi.suc[0].u[e]] = roi.suc[0].v[e];
    if (pred[roi.suc[0].v[e]] < 0) pred[roi.suc[0].v[e]] = roi.suc[0].u[e];
  }
  auto chord = [&](int32_t local) {
    const mapdb::RegionSegment& seg = region.segments()[roi.nodes[local]];
    return Chord{ToVec2(seg.start), ToVec2(seg.end)};
  };

  const int first = window.past_steps - options.past_steps;  // Oldest step used.
  for (int k = 0; k < n; ++k) {
    const mapdb::RegionSegment& seg = region.segments()[roi.nodes[k]];
    const mapdb::RegionLane& lane = region.lanes()[seg.lane];
    const Vec2 centre = to_actor(seg.center.x, seg.center.y);
    const double rel_heading = seg.heading - frame.heading;
    f(k, 0) = static_cast<float>(centre.x());
    f(k, 1) = static_cast<float>(centre.y());
    f(k, 2) = static_cast<float>(std::cos(rel_heading));
    f(k, 3) = static_cast<float>(std::sin(rel_heading));
    const Chord node = chord(k);
    const Chord before = pred[k] >= 0 ? chord(pred[k]) : node;
    const Chord after = succ[k] >= 0 ? chord(succ[k]) : node;
    f(k, 4) = static_cast<float>(SegmentCurvature(pred[k] >= 0 ? &before : nullptr, node,
                                                  succ[k] >= 0 ? &after : nullptr));
    f(k, 5) = lane.attributes.turn == mapdb::TurnDirection::kLeft ? 1.f : 0.f;
    f(k, 6) = lane.attributes.turn == mapdb::TurnDirection::kRight ? 1.f : 0.f;
    f(k, 7) = lane.attributes.is_intersection ? 1.f : 0.f;
    const auto control = lane.attributes.traffic_control;
    f(k, 8) = control != mapdb::TrafficControl::kNone && control != mapdb::TrafficControl::kUnknown ? 1.f : 0.f;
    const auto type = lane.attributes.lane_type;
    f(k, 9) = type == mapdb::LaneType::kBus || type == mapdb::LaneType::kBike ? 1.f : 0.f;
    if (centre.norm() > options.actor_clamp_m) continue;  // The paper's 5 m clamp.
    f(k, 10) = 1.f;
    const double nc = std::cos(seg.heading), ns = std::sin(seg.heading);
    auto to_node = [&](double dx, double dy) { return Vec2(nc * dx + ns * dy, -ns * dx + nc * dy); };
    for (int d = 0; d + 1 < options.past_steps; ++d) {
      const input::GridState& a = track.steps[first + d];
      const input::GridState& b = track.steps[first + d + 1];
      if (!a.valid || !b.valid) continue;
      const Vec2 start = to_node(a.x - seg.center.x, a.y - seg.center.y);
      const Vec2 move = to_node(b.x - a.x, b.y - a.y);
      const int col = kNodeStaticFeatures + 4 * d;
      f(k, col + 0) = static_cast<float>(start.x());
      f(k, col + 1) = static_cast<float>(start.y());
      f(k, col + 2) = static_cast<float>(move.x());
      f(k, col + 3) = static_cast<float>(move.y());
    }
  }
  return f;
}

}  // namespace lanercnn::model
