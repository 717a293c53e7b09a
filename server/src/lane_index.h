// LaneIndexCache: the lanes of recently queried map versions in memory
// (mapdb::LaneIndex, for QueryLanes and MapStats.total_lane_length), most
// recently used first within a byte budget, several versions of one map side
// by side; and a lane as the API returns it.
#ifndef LANERCNN_SERVER_SRC_LANE_INDEX_H_
#define LANERCNN_SERVER_SRC_LANE_INDEX_H_

#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/lane_index.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/v1/map_service.pb.h"

namespace lanercnn::server {

using LaneIndexPtr = std::shared_ptr<const mapdb::LaneIndex>;

// Lane `index` of `lanes` as the API returns it (boundaries only when asked).
v1::Lane LaneToProto(const mapdb::LaneIndex& lanes, int32_t index, bool include_boundaries);

class LaneIndexCache {
 public:
  LaneIndexCache(mapdb::MapStore& store, int64_t budget_bytes);
  // The lanes of the map at `version` (unset: the latest), read in one read
  // transaction; NotFound when the id or the version is not held.
  absl::StatusOr<LaneIndexPtr> Get(const std::string& map_id,
                                   std::optional<int64_t> version = std::nullopt);
  // Drops `map_id` at `version` (unset: every version).
  void Forget(const std::string& map_id, std::optional<int64_t> version = std::nullopt);

 private:
  mapdb::MapStore& store_;

  int64_t budget_;
  std::mutex mutex_;
  std::list<LaneIndexPtr> lru_;  // Front: most recent.
  int64_t bytes_ = 0;
};

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_LANE_INDEX_H_
