// Private to the lane-following baseline: centreline geometry along a chain
// of lanes, and the enumeration of forward lane paths through a RegionGraph.
#ifndef LANERCNN_EVAL_SRC_LANE_PATHS_H_
#define LANERCNN_EVAL_SRC_LANE_PATHS_H_

#include <cstdint>
#include <vector>

#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/mapdb/region_graph.h"

namespace lanercnn::eval::internal {

// A polyline parametrised by arc length s, extended straight beyond both ends
// (s < 0 along the first piece, s > length() along the last), so an actor a
// little before a lane's first node or past a dead end still has a place on it.
class PathLine {
 public:
  PathLine() = default;
  // Consecutive points closer than 1e-6 m are merged; empty() when fewer than
  // two distinct points remain.
  explicit PathLine(const mapdb::Polyline& points);

  bool empty() const { return points_.size() < 2; }
  double length() const { return cumulative_.empty() ? 0.0 : cumulative_.back(); }

  struct Projection {
    double s = 0.0;
    double lateral = 0.0;   // Signed: > 0 left of the direction of travel.
    double distance = 0.0;  // |lateral| unless clamped at a vertex.
  };
  // The nearest point of the pieces that start before `max_s`.
  Projection Project(mapdb::Point2 p, double max_s) const;

  mapdb::Point2 PointAt(double s) const;
  double HeadingAt(double s) const;
  // Unit normal to the left of the direction of travel at s.
  mapdb::Point2 LeftNormalAt(double s) const;

 private:
  size_t PieceAt(double s) const;
  std::vector<mapdb::Point2> points_;
  std::vector<double> cumulative_;  // Arc length at each point.
};

// One forward path: the start lane from a little before the start node, then
// successor lanes, as one centreline.
struct LanePath {
  std::vector<int32_t> lanes;  // Region lane indices, start lane first.
  PathLine line;
  double start_node_s = 0.0;   // Arc length of the start node's start point.
  double start_node_end_s = 0.0;  // ... and of its end point.
  bool complete = false;       // Reached the requested length (else a dead end).
};

// Depth-first over lane successors from `start_node` until each path has at
// least `min_length_ahead` metres after the start node's start, or the lane
// graph ends (no successor in the region, or only lanes already on the path).
// At most `max_paths` paths, in DFS order (successors in region order).
std::vector<LanePath> EnumerateLanePaths(const mapdb::RegionGraph& region, int32_t start_node,
                                         double min_length_ahead, int max_paths);

// Mean, over `points`, of the distance to the nearest node among the start
// lane up to (and including) the node after `start_node`, and the lanes before
// it (predecessors, breadth first) until `back_length_m` behind the start node
// is covered. 0 when `points` is empty.
double MeanDistanceBehind(const mapdb::RegionGraph& region, int32_t start_node,
                          const std::vector<mapdb::Point2>& points, double back_length_m);

}  // namespace lanercnn::eval::internal

#endif  // LANERCNN_EVAL_SRC_LANE_PATHS_H_
