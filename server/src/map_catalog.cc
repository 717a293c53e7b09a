#include "map_catalog.h"

#include <vector>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"

namespace lanercnn::server {

MapCatalog::MapCatalog(mapdb::MapStore& store, double refresh_seconds)
    : store_(store), refresh_seconds_(refresh_seconds) {}

absl::StatusOr<MapMeta> MapCatalog::Get(const std::string& map_id,
                                        std::optional<int64_t> version) {
  const auto now = std::chrono::steady_clock::now();
  const std::pair<std::string, int64_t> key{map_id, version.value_or(0)};
  if (refresh_seconds_ > 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = cache_.find(key);
    if (it != cache_.end() &&
        std::chrono::duration<double>(now - it->second.fetched).count() < refresh_seconds_) {
      return it->second.meta;
    }
  }
  auto info = store_.GetMap(map_id, version);
  if (!info.ok()) return info.status();
  MapMeta meta{info->map_id, info->version, info->bbox};
  if (refresh_seconds_ > 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    cache_[key] = {meta, now};
  }
  return meta;
}

void MapCatalog::Invalidate(const std::string& map_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = cache_.lower_bound({map_id, INT64_MIN});
  while (it != cache_.end() && it->first.first == map_id) it = cache_.erase(it);
}

RpcError MapCatalog::LookupError(const absl::Status& status, const std::string& map_id,
                                 std::optional<int64_t> requested) {
  if (!absl::IsNotFound(status)) return FromAbsl(status);
  if (!requested) return MapNotFound(map_id);
  return VersionUnavailable(map_id, *requested);
}

RpcError MapCatalog::VersionUnavailable(const std::string& map_id, int64_t requested,
                                        const std::string& note) {
  std::vector<int64_t> held;
  if (auto versions = store_.ListMapVersions(map_id); versions.ok()) {
    for (const mapdb::MapInfo& m : *versions) held.push_back(m.version);
  } else if (absl::IsNotFound(versions.status())) {
    return MapNotFound(map_id);  // Deleted meanwhile: no version at all.
  } else {
    return FromAbsl(versions.status());
  }
  RpcError e;
  e.code = absl::StatusCode::kFailedPrecondition;
  e.reason = v1::ERROR_REASON_MAP_VERSION_UNAVAILABLE;
  e.message = absl::StrFormat(
      "map '%s' version %d is not held by this server (it holds %s: the newest versions of "
      "each map are kept, older ones are pruned at ingest)%s",
      map_id, requested, absl::StrJoin(held, ", "), note);
  e.metadata["map_id"] = map_id;
  e.metadata["requested_version"] = std::to_string(requested);
  e.metadata["available_version"] = std::to_string(held.front());
  e.metadata["held_versions"] = absl::StrJoin(held, ",");
  return e;
}

}  // namespace lanercnn::server
