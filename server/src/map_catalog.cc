#include "lanercnn/server/map_catalog.h"

namespace lanercnn::server {

MapCatalog::MapCatalog(mapdb::MapStore& store, double refresh_seconds)
    : store_(store), refresh_seconds_(refresh_seconds) {}

absl::StatusOr<MapMeta> MapCatalog::Get(const std::string& map_id) {
  const auto now = std::chrono::steady_clock::now();
  if (refresh_seconds_ > 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = cache_.find(map_id);
    if (it != cache_.end() &&
        std::chrono::duration<double>(now - it->second.fetched).count() < refresh_seconds_) {
      return it->second.meta;
    }
  }
  auto info = store_.GetMap(map_id);
  if (!info.ok()) return info.status();
  MapMeta meta{info->map_id, info->version, info->bbox};
  if (refresh_seconds_ > 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    cache_[map_id] = {meta, now};
  }
  return meta;
}

void MapCatalog::Invalidate(const std::string& map_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  cache_.erase(map_id);
}

}  // namespace lanercnn::server
