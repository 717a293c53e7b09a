// Lane segments: the nodes of the LaneGCN / LaneRCNN lane graph.
//
// Every lane's centreline is resampled into pieces of equal length as close to
// `spacing_m` (1 m, the paper's choice) as an integer count allows; each piece
// is one node. Nodes of a lane are contiguous and ordered along the lane.
// Left/right node relations are computed here, once per map, exactly as
// LaneGCN's preprocessing does: the candidate lanes for a lane's left side are
// its same-direction left neighbours plus their predecessor and successor
// lanes; each node links to the nearest candidate node (by centre distance) if
// it is closer than `cross_distance_m` and the headings differ by less than
// `cross_angle_deg`. Pred/suc node relations follow from the lane order and
// lane successors and are built per region (see region_graph.h).
#ifndef LANERCNN_MAPDB_SEGMENTATION_H_
#define LANERCNN_MAPDB_SEGMENTATION_H_

#include <cstdint>
#include <vector>

#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::mapdb {

struct SegmentationOptions {
  double spacing_m = 1.0;
  double cross_distance_m = 6.0;
  double cross_angle_deg = 45.0;
};

struct Segment {
  int32_t lane = 0;           // Index into LaneGraph::lanes.
  int32_t index_in_lane = 0;  // 0 = first piece of the lane.
  Point2 start;
  Point2 end;
  int32_t left = -1;   // Index of the left-neighbour node in the same map, or -1.
  int32_t right = -1;  // Index of the right-neighbour node, or -1.

  Point2 center() const { return {0.5 * (start.x + end.x), 0.5 * (start.y + end.y)}; }
  double heading() const;  // atan2 of end - start, radians.
  double length() const;
};

struct SegmentedLaneGraph {
  std::vector<Segment> segments;
  // lane_first_segment[i] .. lane_first_segment[i + 1] - 1 are lane i's nodes
  // (size = lanes + 1).
  std::vector<int32_t> lane_first_segment;

  int32_t segment_count(int32_t lane) const {
    return lane_first_segment[lane + 1] - lane_first_segment[lane];
  }
};

// `line` resampled at equal arc-length steps: max(1, round(L / spacing))
// pieces, so the returned polyline has that many + 1 points. `line` must have
// at least two points and positive length.
Polyline ResampleUniform(const Polyline& line, double spacing_m);

SegmentedLaneGraph SegmentLaneGraph(const LaneGraph& graph, const SegmentationOptions& options = {});

// Smallest absolute difference between two angles, in [0, pi].
double AngleDifference(double a, double b);

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_SEGMENTATION_H_
