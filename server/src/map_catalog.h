// MapCatalog: which version of a stored map a request uses, and its bounds,
// as the Predict path needs them.
//
// Get(map_id) resolves the latest version; Get(map_id, v) a pinned one, which
// is answered as long as the store holds v (the newest keep_map_versions
// versions of each id), whatever was ingested since. A request resolves its
// version once and names it in every later read (RegionCache::Get), so it
// never mixes two versions.
//
// With refresh_seconds = 0 every Get asks the store (one indexed SELECT), so a
// map ingested or pruned by any writer is seen at once. With refresh_seconds
// > 0 answers are remembered that long (replicas sharing a store file written
// by another process trade that delay for fewer reads); this server's own
// writes invalidate the map's entries immediately. A remembered pinned version
// may meanwhile have been pruned by another process: the region read that
// names it then finds nothing, and LookupError reports it as not held.
#ifndef LANERCNN_SERVER_SRC_MAP_CATALOG_H_
#define LANERCNN_SERVER_SRC_MAP_CATALOG_H_

#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <utility>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/map_store.h"
#include "errors.h"

namespace lanercnn::server {

struct MapMeta {
  std::string map_id;
  int64_t version = 0;
  mapdb::Box2 bounds;
};

class MapCatalog {
 public:
  MapCatalog(mapdb::MapStore& store, double refresh_seconds);

  // `version` unset: the latest. NotFound when the id, or that version, is
  // not held (LookupError turns it into the API's error).
  absl::StatusOr<MapMeta> Get(const std::string& map_id,
                              std::optional<int64_t> version = std::nullopt);
  // Drops every remembered version of `map_id`.
  void Invalidate(const std::string& map_id);
  double refresh_seconds() const { return refresh_seconds_; }

  // The API error of a failed map read of `map_id` at `requested` (unset: the
  // latest): NOT_FOUND when the store holds no version of the id,
  // FAILED_PRECONDITION + ERROR_REASON_MAP_VERSION_UNAVAILABLE when it holds
  // others but not `requested`, else `status` as it is.
  RpcError LookupError(const absl::Status& status, const std::string& map_id,
                       std::optional<int64_t> requested);
  // FAILED_PRECONDITION + ERROR_REASON_MAP_VERSION_UNAVAILABLE for `requested`,
  // its metadata naming the held versions (held_versions, newest first, and
  // available_version, the latest); `note` is appended to the message.
  RpcError VersionUnavailable(const std::string& map_id, int64_t requested,
                              const std::string& note = "");

 private:
  struct Cached {
    MapMeta meta;
    std::chrono::steady_clock::time_point fetched;
  };
  mapdb::MapStore& store_;
  double refresh_seconds_;
  std::mutex mutex_;
  // (map id, pinned version or 0 for the latest) -> answer.
  std::map<std::pair<std::string, int64_t>, Cached> cache_;
};

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_MAP_CATALOG_H_
