// LaneIndex: one stored map version's lanes in memory, with a spatial index
// over their centrelines and each lane's links, for lane queries (the server's
// QueryLanes and map statistics).
//
// Promises:
//  - Queries are exact on the stored (not resampled) centrelines: a box query
//    returns every lane whose centreline polyline touches the box, by lane
//    index; a circle query every lane whose centreline comes within the
//    radius of the centre, nearest first (ties by lane index), with the
//    distance. A Boost R-tree over the lanes' bounding boxes only narrows the
//    candidates, so results equal a scan of every lane.
//  - Links are the graph's relations seen from each lane: successors and
//    predecessors (a successor relation read both ways), left and right
//    neighbours, each with its inferred and same-direction flags. Relations
//    naming a lane outside the graph are ignored.
//  - Immutable after construction; safe to share between threads.
#ifndef LANERCNN_MAPDB_LANE_INDEX_H_
#define LANERCNN_MAPDB_LANE_INDEX_H_

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/mapdb/region_graph.h"

namespace lanercnn::mapdb {

struct LaneLink {
  int32_t lane = 0;
  bool inferred = false;
  bool same_direction = true;
};

class LaneIndex {
 public:
  LaneIndex(std::string map_id, int64_t version, LaneGraph graph);
  ~LaneIndex();
  LaneIndex(const LaneIndex&) = delete;
  LaneIndex& operator=(const LaneIndex&) = delete;

  const std::string& map_id() const { return map_id_; }
  int64_t version() const { return version_; }
  const LaneGraph& graph() const { return graph_; }
  double total_length() const { return total_length_; }
  double length(int32_t lane) const { return lengths_[lane]; }
  // An estimate of the memory held, for cache budgets.
  int64_t bytes() const { return bytes_; }

  // Lane indices whose centreline touches `box`, ascending.
  std::vector<int32_t> InBox(const Box2& box) const;
  // (lane index, distance) within `radius` of `center`, nearest first.
  std::vector<std::pair<int32_t, double>> InCircle(Point2 center, double radius) const;

  const std::vector<LaneLink>& predecessors(int32_t lane) const { return pred_[lane]; }
  const std::vector<LaneLink>& successors(int32_t lane) const { return succ_[lane]; }
  const std::vector<LaneLink>& left_neighbors(int32_t lane) const { return left_[lane]; }
  const std::vector<LaneLink>& right_neighbors(int32_t lane) const { return right_[lane]; }

 private:
  struct Tree;
  std::string map_id_;
  int64_t version_;
  LaneGraph graph_;
  std::vector<double> lengths_;
  std::vector<std::vector<LaneLink>> pred_, succ_, left_, right_;
  std::unique_ptr<Tree> tree_;
  double total_length_ = 0.0;
  int64_t bytes_ = 0;
};

// Exact distance from `p` to a polyline (infinity for an empty one).
double DistanceToPolyline(Point2 p, const Polyline& line);
// Whether a polyline touches a box (Liang-Barsky per segment).
bool PolylineIntersectsBox(const Polyline& line, const Box2& box);

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_LANE_INDEX_H_
