#include "lanercnn/mapdb/segmentation.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <boost/geometry.hpp>
#include <boost/geometry/index/rtree.hpp>

namespace lanercnn::mapdb {

namespace bg = boost::geometry;
namespace bgi = boost::geometry::index;

double Segment::heading() const { return std::atan2(end.y - start.y, end.x - start.x); }
double Segment::length() const { return std::hypot(end.x - start.x, end.y - start.y); }

double AngleDifference(double a, double b) {
  double d = std::fmod(std::abs(a - b), 2.0 * std::numbers::pi);
  return d > std::numbers::pi ? 2.0 * std::numbers::pi - d : d;
}

Polyline ResampleUniform(const Polyline& line, double spacing_m) {
  const double total = PolylineLength(line);
  const int pieces = std::max(1, static_cast<int>(std::lround(total / spacing_m)));
  const double step = total / pieces;
  Polyline out;
  out.reserve(pieces + 1);
  out.push_back(line.front());
  size_t i = 1;           // Current vertex we walk towards.
  double walked = 0.0;    // Arc length at line[i - 1].
  for (int k = 1; k < pieces; ++k) {
    const double target = k * step;
    while (i < line.size()) {
      const double len = std::hypot(line[i].x - line[i - 1].x, line[i].y - line[i - 1].y);
      if (walked + len >= target || i + 1 == line.size()) {
        const double a = len > 0 ? std::clamp((target - walked) / len, 0.0, 1.0) : 0.0;
        out.push_back({line[i - 1].x + a * (line[i].x - line[i - 1].x),
                       line[i - 1].y + a * (line[i].y - line[i - 1].y)});
        break;
      }
      walked += len;
      ++i;
    }
  }
  out.push_back(line.back());
  return out;
}

namespace {

using BoostPoint = bg::model::point<double, 2, bg::cs::cartesian>;
using NodeValue = std::pair<BoostPoint, int32_t>;

// Adds left or right node edges for every lane that has neighbours on `side`.
void LinkSideNodes(const LaneGraph& graph, const SegmentationOptions& options,
                   const std::vector<std::vector<int32_t>>& successors,
                   const std::vector<std::vector<int32_t>>& predecessors, LaneRelationType side,
                   SegmentedLaneGraph& out) {
  const double max_angle = options.cross_angle_deg * std::numbers::pi / 180.0;
  std::vector<std::vector<int32_t>> neighbours(graph.lanes.size());
  for (const LaneRelation& r : graph.relations) {
    if (r.type == side && r.same_direction) neighbours[r.from].push_back(r.to);
  }
  for (size_t lane = 0; lane < graph.lanes.size(); ++lane) {
    if (neighbours[lane].empty()) continue;
    // Candidate lanes: M + M*pre + M*suc, as LaneGCN widens the neighbour matrix.
    std::vector<int32_t> candidates;
    for (int32_t m : neighbours[lane]) {
      candidates.push_back(m);
      candidates.insert(candidates.end(), predecessors[m].begin(), predecessors[m].end());
      candidates.insert(candidates.end(), successors[m].begin(), successors[m].end());
    }
    std::sort(candidates.begin(), candidates.end());
    candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
    std::vector<NodeValue> nodes;
    for (int32_t c : candidates) {
      if (c == static_cast<int32_t>(lane)) continue;
      for (int32_t s = out.lane_first_segment[c]; s < out.lane_first_segment[c + 1]; ++s) {
        const Point2 p = out.segments[s].center();
        nodes.emplace_back(BoostPoint(p.x, p.y), s);
      }
    }
    if (nodes.empty()) continue;
    bgi::rtree<NodeValue, bgi::rstar<16>> tree(nodes.begin(), nodes.end());
    for (int32_t s = out.lane_first_segment[lane]; s < out.lane_first_segment[lane + 1]; ++s) {
      Segment& seg = out.segments[s];
      const Point2 p = seg.center();
      std::vector<NodeValue> nearest;
      tree.query(bgi::nearest(BoostPoint(p.x, p.y), 1), std::back_inserter(nearest));
      if (nearest.empty()) continue;
      const Segment& other = out.segments[nearest.front().second];
      const Point2 q = other.center();
      if (std::hypot(q.x - p.x, q.y - p.y) >= options.cross_distance_m) continue;
      if (AngleDifference(seg.heading(), other.heading()) >= max_angle) continue;
      (side == LaneRelationType::kLeft ? seg.left : seg.right) = nearest.front().second;
    }
  }
}

}  // namespace

SegmentedLaneGraph SegmentLaneGraph(const LaneGraph& graph, const SegmentationOptions& options) {
  SegmentedLaneGraph out;
  out.lane_first_segment.reserve(graph.lanes.size() + 1);
  for (size_t lane = 0; lane < graph.lanes.size(); ++lane) {
    out.lane_first_segment.push_back(static_cast<int32_t>(out.segments.size()));
    const Polyline points = ResampleUniform(graph.lanes[lane].centerline, options.spacing_m);
    for (size_t i = 0; i + 1 < points.size(); ++i) {
      Segment s;
      s.lane = static_cast<int32_t>(lane);
      s.index_in_lane = static_cast<int32_t>(i);
      s.start = points[i];
      s.end = points[i + 1];
      out.segments.push_back(s);
    }
  }
  out.lane_first_segment.push_back(static_cast<int32_t>(out.segments.size()));

  std::vector<std::vector<int32_t>> successors(graph.lanes.size());
  std::vector<std::vector<int32_t>> predecessors(graph.lanes.size());
  for (const LaneRelation& r : graph.relations) {
    if (r.type != LaneRelationType::kSuccessor) continue;
    successors[r.from].push_back(r.to);
    predecessors[r.to].push_back(r.from);
  }
  LinkSideNodes(graph, options, successors, predecessors, LaneRelationType::kLeft, out);
  LinkSideNodes(graph, options, successors, predecessors, LaneRelationType::kRight, out);
  return out;
}

}  // namespace lanercnn::mapdb
