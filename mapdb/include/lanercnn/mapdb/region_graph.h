// RegionGraph: the lane graph of one region of one map, in memory.
//
// It is what the model consumes on every request: the segments (nodes) whose
// boxes intersect a query box, the lanes they belong to, LaneGCN's node
// relations restricted to the region, and a packed Boost.Geometry R-tree over
// the segments for nearest-segment and box queries.
//
// Node relations follow LaneGCN's (u, v) convention: node u aggregates from
// node v. pre: v is the node before u along the lane graph; suc: v is after u.
// Scale k (0..5) holds the pairs reachable in exactly 2^k steps (hops 1, 2, 4,
// 8, 16, 32; repeated boolean squaring, as LaneGCN's dilated_nbrs). left/right
// come from the map's per-node neighbours and are single-hop. Reachability is
// computed inside the region only.
//
// A RegionGraph is immutable after construction and safe to share across
// threads.
#ifndef LANERCNN_MAPDB_REGION_GRAPH_H_
#define LANERCNN_MAPDB_REGION_GRAPH_H_

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::mapdb {

struct Box2 {
  double min_x = 0, min_y = 0, max_x = 0, max_y = 0;
  static Box2 Around(Point2 p, double radius) {
    return {p.x - radius, p.y - radius, p.x + radius, p.y + radius};
  }
  bool Intersects(const Box2& o) const {
    return min_x <= o.max_x && o.min_x <= max_x && min_y <= o.max_y && o.min_y <= max_y;
  }
};

struct RegionSegment {
  int32_t map_index = 0;      // Index of the node in the whole map.
  int32_t lane = 0;           // Index into RegionGraph::lanes().
  int32_t index_in_lane = 0;  // Position along the lane in the whole map.
  Point2 start;
  Point2 end;
  Point2 center;
  double heading = 0.0;
  double length = 0.0;
};

struct RegionLane {
  int32_t map_index = 0;  // Lane index in the whole map.
  std::string source_id;
  LaneAttributes attributes;
  int32_t map_segment_count = 0;     // Nodes of the lane in the whole map.
  std::vector<int32_t> segments;     // Region node indices present, in lane order.
  std::vector<int32_t> successors;   // Region lane indices (lanes outside the region omitted).
  std::vector<int32_t> predecessors;
  std::vector<int32_t> left;         // Same-direction left neighbours in the region.
  std::vector<int32_t> right;
};

struct NodeEdges {
  std::vector<int32_t> u;  // Receiving node.
  std::vector<int32_t> v;  // Node aggregated from.
  size_t size() const { return u.size(); }
};

inline constexpr int kNumScales = 6;  // Hops 1, 2, 4, 8, 16, 32.

// The raw rows a region is built from (as read from the store).
struct RegionData {
  std::string map_id;
  int64_t map_version = 0;
  std::vector<RegionSegment> segments;       // `lane` indexes `lanes`.
  std::vector<int32_t> segment_left;         // Map node index of the left neighbour or -1.
  std::vector<int32_t> segment_right;
  std::vector<RegionLane> lanes;             // segments/relations not yet filled.
  std::vector<LaneRelation> lane_relations;  // Map lane indices.
};

// From hop-1 successor lists (after[u] = nodes right after u), the pre/suc
// edges at hops 1, 2, 4, ..., 32 by repeated boolean squaring. Used by the
// region and by any sub-graph (a LaneRoI) that recomputes them on itself.
void BuildDilatedRelations(std::vector<std::vector<int32_t>> after,
                           std::array<NodeEdges, kNumScales>& suc,
                           std::array<NodeEdges, kNumScales>& pre);

class RegionGraph {
 public:
  // Builds relations and the spatial index.
  explicit RegionGraph(RegionData data);
  ~RegionGraph();
  RegionGraph(RegionGraph&&) noexcept;
  RegionGraph& operator=(RegionGraph&&) noexcept;

  const std::string& map_id() const { return map_id_; }
  int64_t map_version() const { return map_version_; }
  const std::vector<RegionSegment>& segments() const { return segments_; }
  const std::vector<RegionLane>& lanes() const { return lanes_; }

  const NodeEdges& pre(int scale) const { return pre_[scale]; }
  const NodeEdges& suc(int scale) const { return suc_[scale]; }
  const NodeEdges& left() const { return left_; }
  const NodeEdges& right() const { return right_; }

  // Region node index for a map node index, or -1.
  int32_t FindByMapIndex(int32_t map_index) const;

  // Up to `k` nodes nearest to `p` by exact point-to-segment distance, nearest
  // first. With `heading`, only nodes whose heading differs by at most
  // `max_heading_diff` radians qualify.
  std::vector<int32_t> Nearest(Point2 p, int k, std::optional<double> heading = std::nullopt,
                               double max_heading_diff = 0.0) const;
  // Nodes whose segment intersects `box`.
  std::vector<int32_t> InBox(const Box2& box) const;
  // Exact distance from `p` to node `i`.
  double DistanceTo(int32_t i, Point2 p) const;

 private:
  struct Index;
  std::string map_id_;
  int64_t map_version_ = 0;
  std::vector<RegionSegment> segments_;
  std::vector<RegionLane> lanes_;
  std::array<NodeEdges, kNumScales> pre_;
  std::array<NodeEdges, kNumScales> suc_;
  NodeEdges left_;
  NodeEdges right_;
  std::vector<std::pair<int32_t, int32_t>> by_map_index_;  // Sorted (map index, region index).
  std::unique_ptr<Index> index_;
};

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_REGION_GRAPH_H_
