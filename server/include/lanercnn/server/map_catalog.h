// MapCatalog: the current version and bounds of each stored map, as the
// Predict path needs them.
//
// With refresh_seconds = 0 every Get asks the store (one indexed SELECT), so a
// map ingested by any writer is seen at once. With refresh_seconds > 0 answers
// are remembered that long (replicas sharing a store file written by another
// process trade that delay for fewer reads); this server's own writes
// invalidate their entry immediately.
#ifndef LANERCNN_SERVER_MAP_CATALOG_H_
#define LANERCNN_SERVER_MAP_CATALOG_H_

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>
#include <unordered_map>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/map_store.h"

namespace lanercnn::server {

struct MapMeta {
  std::string map_id;
  int64_t version = 0;
  mapdb::Box2 bounds;
};

class MapCatalog {
 public:
  MapCatalog(mapdb::MapStore& store, double refresh_seconds);

  // NotFound for an unknown map.
  absl::StatusOr<MapMeta> Get(const std::string& map_id);
  void Invalidate(const std::string& map_id);
  double refresh_seconds() const { return refresh_seconds_; }

 private:
  struct Cached {
    MapMeta meta;
    std::chrono::steady_clock::time_point fetched;
  };
  mapdb::MapStore& store_;
  double refresh_seconds_;
  std::mutex mutex_;
  std::unordered_map<std::string, Cached> cache_;
};

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_MAP_CATALOG_H_
