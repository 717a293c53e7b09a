// LaneRoI construction (paper 3.2 and supplementary B).
//
// A LaneRoI is the actor-specific lane graph: the nodes (1 m lane segments)
// the actor may come from or go to, with LaneGCN's relations recomputed on
// that sub-graph. Construction, as supp B describes it:
//  1. for every valid past position, the nearest node — heading-aware: the
//     nearest within 45 degrees of the actor's direction of motion there,
//     else within 90 degrees, else any — if it lies within
//     `max_association_distance_m`;
//  2. from those seed nodes, successors and predecessors along the lane graph
//     up to a path length D = speed * horizon + buffer (20 m);
//  3. the left and right neighbour nodes of every node collected so far (the
//     neighbour lanes, for lane changes).
// Pre/suc at hops 1..32 are then recomputed on the RoI's own nodes (the
// paper's Bool(E_i^n)), left/right are the region's edges restricted to it.
// The region must cover the actor's present position +- (D + a margin);
// SuggestedRegion() gives such a box.
#ifndef LANERCNN_MODEL_LANEROI_H_
#define LANERCNN_MODEL_LANEROI_H_

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/region_graph.h"

namespace lanercnn::model {

struct LaneRoiOptions {
  double horizon_s = 3.0;
  double buffer_m = 20.0;
  double max_association_distance_m = 5.0;
  double min_speed_for_heading_mps = 0.5;  // Below this, motion gives no heading.
  int32_t max_nodes = 5000;                // Larger RoIs are refused (ResourceExhausted).
};

// What the builder needs to know of the actor.
struct ActorHistory {
  std::vector<mapdb::Point2> positions;  // Valid past positions, oldest first; last = present.
  std::optional<double> present_heading;  // Radians, when the source gives it.
  double speed_mps = 0.0;                 // At the present, >= 0.
};

struct LaneRoi {
  std::vector<int32_t> nodes;  // Region node indices, ascending; local index = position here.
  std::array<mapdb::NodeEdges, mapdb::kNumScales> pre;  // Local indices, (u receives from v).
  std::array<mapdb::NodeEdges, mapdb::kNumScales> suc;
  mapdb::NodeEdges left;
  mapdb::NodeEdges right;
  std::vector<int32_t> seeds;  // Local indices of the nodes associated with past positions.
  double range_m = 0.0;        // The D used.
  int32_t size() const { return static_cast<int32_t>(nodes.size()); }
};

// The box a region must cover for this actor's LaneRoI.
mapdb::Box2 SuggestedRegion(const ActorHistory& actor, const LaneRoiOptions& options,
                            double margin_m = 10.0);

// Builds LaneRoIs of many actors on one region; holds the region's adjacency.
class LaneRoiBuilder {
 public:
  explicit LaneRoiBuilder(const mapdb::RegionGraph& region);

  // NotFound ("off map") when no past position has a node within
  // max_association_distance_m; InvalidArgument for an empty history;
  // ResourceExhausted above max_nodes.
  absl::StatusOr<LaneRoi> Build(const ActorHistory& actor, const LaneRoiOptions& options) const;

 private:
  const mapdb::RegionGraph& region_;
  std::vector<std::vector<int32_t>> after_, before_, left_, right_;
};

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_LANEROI_H_
