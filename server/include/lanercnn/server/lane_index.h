// LaneIndex: one stored map version's lanes in memory, for QueryLanes and
// MapStats.total_lane_length; LaneIndexCache keeps the most recently used
// ones within a byte budget.
//
// Queries are exact on the stored (not resampled) centrelines: a box query
// returns every lane whose centreline polyline intersects the box, ordered by
// lane id; a circle query every lane whose centreline comes within the radius
// of the centre, nearest first (ties by lane id), with the distance.
#ifndef LANERCNN_SERVER_LANE_INDEX_H_
#define LANERCNN_SERVER_LANE_INDEX_H_

#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/v1/map_service.pb.h"

namespace lanercnn::server {

class LaneIndex {
 public:
  LaneIndex(std::string map_id, int64_t version, mapdb::LaneGraph graph);

  const std::string& map_id() const { return map_id_; }
  int64_t version() const { return version_; }
  const mapdb::LaneGraph& graph() const { return graph_; }
  double total_length() const { return total_length_; }
  int64_t bytes() const { return bytes_; }

  // Lane indices whose centreline intersects `box`, ascending.
  std::vector<int32_t> InBox(const mapdb::Box2& box) const;
  // (lane index, distance) within `radius` of `center`, nearest first.
  std::vector<std::pair<int32_t, double>> InCircle(mapdb::Point2 center, double radius) const;

  // Lane `index` as the API returns it.
  v1::Lane ToProto(int32_t index, bool include_boundaries) const;

 private:
  struct Link {
    int32_t lane;
    bool inferred;
    bool same_direction;
  };
  std::string map_id_;
  int64_t version_;
  mapdb::LaneGraph graph_;
  std::vector<mapdb::Box2> boxes_;
  std::vector<double> lengths_;
  std::vector<std::vector<Link>> pred_, succ_, left_, right_;
  double total_length_ = 0.0;
  int64_t bytes_ = 0;
};

using LaneIndexPtr = std::shared_ptr<const LaneIndex>;

class LaneIndexCache {
 public:
  LaneIndexCache(mapdb::MapStore& store, int64_t budget_bytes);
  // The lanes of the map's current version (NotFound for an unknown map).
  absl::StatusOr<LaneIndexPtr> Get(const std::string& map_id);
  void Forget(const std::string& map_id);

 private:
  // Drops every cached version of `map_id`; mutex_ must be held.
  void EraseLocked(const std::string& map_id);

  mapdb::MapStore& store_;
  int64_t budget_;
  std::mutex mutex_;
  std::list<LaneIndexPtr> lru_;  // Front: most recent.
  int64_t bytes_ = 0;
};

// Exact distance from `p` to a polyline.
double DistanceToPolyline(mapdb::Point2 p, const mapdb::Polyline& line);
// Whether a polyline intersects (touches) a box.
bool PolylineIntersectsBox(const mapdb::Polyline& line, const mapdb::Box2& box);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_LANE_INDEX_H_
