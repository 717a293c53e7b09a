#include "region_cache.h"

#include <algorithm>
#include <cmath>
#include <functional>

namespace lanercnn::server {

int64_t EstimateRegionBytes(const mapdb::RegionGraph& r) {
  int64_t bytes = sizeof(mapdb::RegionGraph);
  const auto n = static_cast<int64_t>(r.segments().size());
  bytes += n * static_cast<int64_t>(sizeof(mapdb::RegionSegment));
  bytes += n * 8;   // by_map_index.
  bytes += n * 64;  // Packed R-tree nodes and values, roughly.
  for (const mapdb::RegionLane& lane : r.lanes()) {
    bytes += static_cast<int64_t>(sizeof(mapdb::RegionLane) + lane.source_id.capacity());
    bytes +=
        4 * static_cast<int64_t>(lane.segments.size() + lane.successors.size() +
                                 lane.predecessors.size() + lane.left.size() + lane.right.size());
  }
  for (int k = 0; k < mapdb::kNumScales; ++k) {
    bytes += 8 * static_cast<int64_t>(r.pre(k).size() + r.suc(k).size());
  }
  bytes += 8 * static_cast<int64_t>(r.left().size() + r.right().size());
  return bytes;
}

size_t RegionCache::KeyHash::operator()(const Key& k) const {
  size_t h = std::hash<std::string>()(k.map_id);
  for (int64_t v : {k.version, k.x0, k.y0, k.x1, k.y1}) {
    h ^= std::hash<int64_t>()(v) + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
  }
  return h;
}

RegionCache::RegionCache(mapdb::MapStore& store, int64_t budget_bytes, double tile_m, int shards)
    : store_(store), budget_(budget_bytes), tile_m_(tile_m) {
  for (int i = 0; i < std::max(1, shards); ++i) shards_.push_back(std::make_unique<Shard>());
}

mapdb::Box2 RegionCache::Snap(const mapdb::Box2& b) const {
  return {std::floor(b.min_x / tile_m_) * tile_m_, std::floor(b.min_y / tile_m_) * tile_m_,
          (std::floor(b.max_x / tile_m_) + 1) * tile_m_,
          (std::floor(b.max_y / tile_m_) + 1) * tile_m_};
}

RegionCache::Key RegionCache::MakeKey(const std::string& map_id, int64_t version,
                                      const mapdb::Box2& b) const {
  // Clamped before the cast: converting a double outside int64's range is
  // undefined behaviour. Boxes that far out hold no lanes anyway.
  auto tile = [this](double v) {
    constexpr double kLimit = 4.0e18;
    const double t = std::floor(v / tile_m_);
    return static_cast<int64_t>(std::isnan(t) ? 0.0 : std::clamp(t, -kLimit, kLimit));
  };
  return {map_id, version, tile(b.min_x), tile(b.min_y), tile(b.max_x), tile(b.max_y)};
}

void RegionCache::Insert(Shard& shard, const Key& key, const RegionPtr& region) {
  const int64_t bytes = EstimateRegionBytes(*region);
  const int64_t shard_budget = budget_ / static_cast<int64_t>(shards_.size());
  if (bytes > shard_budget) return;  // Used by this request, never kept.
  if (shard.map.count(key) > 0) return;
  while (shard.bytes + bytes > shard_budget && !shard.lru.empty()) {
    const Key victim = shard.lru.back();
    shard.lru.pop_back();
    auto it = shard.map.find(victim);
    shard.bytes -= it->second.bytes;
    bytes_ -= it->second.bytes;
    --entries_;
    ++evictions_;
    shard.map.erase(it);
  }
  std::promise<Loaded> done;
  done.set_value(region);
  Entry e;
  e.future = done.get_future().share();
  e.bytes = bytes;
  e.ready = true;
  shard.lru.push_front(key);
  e.lru = shard.lru.begin();
  shard.map.emplace(key, std::move(e));
  shard.bytes += bytes;
  bytes_ += bytes;
  ++entries_;
}

absl::StatusOr<RegionLookup> RegionCache::Get(const std::string& map_id, int64_t version,
                                              const mapdb::Box2& box) {
  const Key key = MakeKey(map_id, version, box);
  Shard& shard = *shards_[KeyHash()(key) % shards_.size()];
  std::shared_future<Loaded> wait;
  std::promise<Loaded> promise;
  {
    std::lock_guard<std::mutex> lock(shard.mutex);
    auto it = shard.map.find(key);
    if (it != shard.map.end()) {
      if (it->second.ready) shard.lru.splice(shard.lru.begin(), shard.lru, it->second.lru);
      wait = it->second.future;
    } else {
      Entry placeholder;
      placeholder.future = promise.get_future().share();
      shard.map.emplace(key, std::move(placeholder));
    }
  }
  if (wait.valid()) {
    ++hits_;
    const Loaded& loaded = wait.get();
    if (!loaded.ok()) return loaded.status();
    return RegionLookup{*loaded, true};
  }

  ++misses_;
  Loaded loaded = [&]() -> Loaded {
    auto region = store_.LoadRegion(map_id, Snap(box), {}, version);
    if (absl::IsNotFound(region.status())) region = store_.LoadRegion(map_id, Snap(box));
    if (!region.ok()) return region.status();
    return std::make_shared<const mapdb::RegionGraph>(*std::move(region));
  }();
  {
    std::lock_guard<std::mutex> lock(shard.mutex);
    shard.map.erase(key);
  }
  if (loaded.ok()) {
    // Kept under the version actually read (a newer one if the map changed).
    const Key actual = MakeKey(map_id, (*loaded)->map_version(), box);
    Shard& target = *shards_[KeyHash()(actual) % shards_.size()];
    std::lock_guard<std::mutex> lock(target.mutex);
    Insert(target, actual, *loaded);
  }
  promise.set_value(loaded);
  if (!loaded.ok()) return loaded.status();
  return RegionLookup{*loaded, false};
}

void RegionCache::Forget(const std::string& map_id, std::optional<int64_t> version) {
  for (auto& shard : shards_) {
    std::lock_guard<std::mutex> lock(shard->mutex);
    for (auto it = shard->map.begin(); it != shard->map.end();) {
      if (it->first.map_id == map_id && (!version || it->first.version == *version) &&
          it->second.ready) {
        shard->lru.erase(it->second.lru);
        shard->bytes -= it->second.bytes;
        bytes_ -= it->second.bytes;
        --entries_;
        it = shard->map.erase(it);
      } else {
        ++it;
      }
    }
  }
}

}  // namespace lanercnn::server
