// Lane-path geometry and enumeration for the lane-following baseline.
#include "lane_paths.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

namespace lanercnn::eval::internal {
namespace {

using mapdb::Point2;

// Beyond this many lanes a path is cut: no real route needs it, and it bounds
// the DFS on maps whose lanes are very short.
constexpr size_t kMaxLanesPerPath = 64;

double Dist(Point2 a, Point2 b) { return std::hypot(a.x - b.x, a.y - b.y); }

void AppendNode(const mapdb::RegionSegment& seg, mapdb::Polyline& out) {
  for (const Point2& p : {seg.start, seg.end}) {
    if (out.empty() || Dist(out.back(), p) > 1e-6) out.push_back(p);
  }
}

double LaneLength(const mapdb::RegionGraph& region, int32_t lane, size_t from) {
  const auto& segs = region.lanes()[lane].segments;
  double len = 0.0;
  for (size_t i = from; i < segs.size(); ++i) len += region.segments()[segs[i]].length;
  return len;
}

size_t PositionInLane(const mapdb::RegionGraph& region, int32_t node) {
  const auto& segs = region.lanes()[region.segments()[node].lane].segments;
  const auto it = std::find(segs.begin(), segs.end(), node);
  return static_cast<size_t>(it - segs.begin());
}

}  // namespace

PathLine::PathLine(const mapdb::Polyline& points) {
  for (const Point2& p : points) {
    if (points_.empty() || Dist(points_.back(), p) > 1e-6) points_.push_back(p);
  }
  if (points_.size() < 2) {
    points_.clear();
    return;
  }
  cumulative_.assign(points_.size(), 0.0);
  for (size_t i = 1; i < points_.size(); ++i) {
    cumulative_[i] = cumulative_[i - 1] + Dist(points_[i - 1], points_[i]);
  }
}

size_t PathLine::PieceAt(double s) const {
  // Piece i spans cumulative_[i] .. cumulative_[i + 1].
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), s);
  const auto i = static_cast<ptrdiff_t>(it - cumulative_.begin()) - 1;
  return static_cast<size_t>(std::clamp<ptrdiff_t>(i, 0, static_cast<ptrdiff_t>(points_.size()) - 2));
}

Point2 PathLine::PointAt(double s) const {
  if (empty()) return {};
  const size_t i = PieceAt(s);
  const Point2 a = points_[i];
  const Point2 b = points_[i + 1];
  const double len = cumulative_[i + 1] - cumulative_[i];
  const double u = (s - cumulative_[i]) / len;  // Outside [0, 1] only on the end pieces.
  return {a.x + u * (b.x - a.x), a.y + u * (b.y - a.y)};
}

double PathLine::HeadingAt(double s) const {
  if (empty()) return 0.0;
  const size_t i = PieceAt(s);
  return std::atan2(points_[i + 1].y - points_[i].y, points_[i + 1].x - points_[i].x);
}

Point2 PathLine::LeftNormalAt(double s) const {
  const double h = HeadingAt(s);
  return {-std::sin(h), std::cos(h)};
}

PathLine::Projection PathLine::Project(Point2 p, double max_s) const {
  Projection best;
  best.distance = std::numeric_limits<double>::infinity();
  if (empty()) return best;
  const size_t last = points_.size() - 2;
  for (size_t i = 0; i <= last && (i == 0 || cumulative_[i] < max_s); ++i) {
    const Point2 a = points_[i];
    const Point2 b = points_[i + 1];
    const double len = cumulative_[i + 1] - cumulative_[i];
    const double dx = (b.x - a.x) / len;
    const double dy = (b.y - a.y) / len;
    double u = (p.x - a.x) * dx + (p.y - a.y) * dy;  // Metres along the piece.
    // The end pieces extend the line; inner pieces are clamped to themselves.
    if (i != 0) u = std::max(u, 0.0);
    if (i != last) u = std::min(u, len);
    const Point2 q{a.x + u * dx, a.y + u * dy};
    const double d = Dist(p, q);
    if (d < best.distance) {
      best.distance = d;
      best.s = cumulative_[i] + u;
      best.lateral = dx * (p.y - a.y) - dy * (p.x - a.x);
    }
  }
  return best;
}

std::vector<LanePath> EnumerateLanePaths(const mapdb::RegionGraph& region, int32_t start_node,
                                         double min_length_ahead, int max_paths) {
  std::vector<LanePath> out;
  if (max_paths <= 0 || start_node < 0 ||
      static_cast<size_t>(start_node) >= region.segments().size()) {
    return out;
  }
  const int32_t start_lane = region.segments()[start_node].lane;
  const auto& start_segs = region.lanes()[start_lane].segments;
  const size_t j = PositionInLane(region, start_node);
  if (j >= start_segs.size()) return out;
  // Two nodes behind the start so an actor just behind the start node still
  // projects onto the lane rather than onto its extension.
  const size_t first = j >= 2 ? j - 2 : 0;

  struct Frame {
    std::vector<int32_t> lanes;
    double ahead = 0.0;  // Metres from the start node's start to the path's end.
  };
  std::vector<Frame> stack;
  stack.push_back({{start_lane}, LaneLength(region, start_lane, j)});
  while (!stack.empty() && static_cast<int>(out.size()) < max_paths) {
    Frame f = std::move(stack.back());
    stack.pop_back();
    std::vector<int32_t> next;
    if (f.ahead < min_length_ahead && f.lanes.size() < kMaxLanesPerPath) {
      for (int32_t s : region.lanes()[f.lanes.back()].successors) {
        if (std::find(f.lanes.begin(), f.lanes.end(), s) == f.lanes.end()) next.push_back(s);
      }
    }
    if (next.empty()) {
      mapdb::Polyline pts;
      for (size_t i = first; i < start_segs.size(); ++i) {
        AppendNode(region.segments()[start_segs[i]], pts);
      }
      for (size_t k = 1; k < f.lanes.size(); ++k) {
        for (int32_t n : region.lanes()[f.lanes[k]].segments) AppendNode(region.segments()[n], pts);
      }
      LanePath path;
      path.lanes = std::move(f.lanes);
      path.line = PathLine(pts);
      if (path.line.empty()) continue;
      double behind = 0.0;
      for (size_t i = first; i < j; ++i) behind += region.segments()[start_segs[i]].length;
      path.start_node_s = behind;
      path.start_node_end_s = behind + region.segments()[start_node].length;
      path.complete = f.ahead >= min_length_ahead;
      out.push_back(std::move(path));
      continue;
    }
    // Pushed in reverse so the DFS visits successors in region order.
    for (auto it = next.rbegin(); it != next.rend(); ++it) {
      Frame g;
      g.lanes = f.lanes;
      g.lanes.push_back(*it);
      g.ahead = f.ahead + LaneLength(region, *it, 0);
      stack.push_back(std::move(g));
    }
  }
  return out;
}

double MeanDistanceBehind(const mapdb::RegionGraph& region, int32_t start_node,
                          const std::vector<Point2>& points, double back_length_m) {
  if (points.empty()) return 0.0;
  const int32_t start_lane = region.segments()[start_node].lane;
  const auto& start_segs = region.lanes()[start_lane].segments;
  const size_t j = PositionInLane(region, start_node);
  std::vector<int32_t> nodes;
  double covered = 0.0;
  for (size_t i = 0; i < start_segs.size() && i <= j + 1; ++i) {
    nodes.push_back(start_segs[i]);
    if (i < j) covered += region.segments()[start_segs[i]].length;
  }
  // Breadth first over predecessors, each lane once, until far enough back.
  std::vector<int32_t> seen = {start_lane};
  std::deque<std::pair<int32_t, double>> queue;  // (lane, metres behind the start at its end)
  for (int32_t p : region.lanes()[start_lane].predecessors) queue.emplace_back(p, covered);
  while (!queue.empty()) {
    const auto [lane, behind] = queue.front();
    queue.pop_front();
    if (behind >= back_length_m) continue;
    if (std::find(seen.begin(), seen.end(), lane) != seen.end()) continue;
    seen.push_back(lane);
    const auto& segs = region.lanes()[lane].segments;
    nodes.insert(nodes.end(), segs.begin(), segs.end());
    const double next_behind = behind + LaneLength(region, lane, 0);
    for (int32_t p : region.lanes()[lane].predecessors) queue.emplace_back(p, next_behind);
  }
  double sum = 0.0;
  for (const Point2& p : points) {
    double best = std::numeric_limits<double>::infinity();
    for (int32_t n : nodes) best = std::min(best, region.DistanceTo(n, p));
    sum += best;
  }
  return sum / static_cast<double>(points.size());
}

}  // namespace lanercnn::eval::internal
