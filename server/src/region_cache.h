// RegionCache: in-memory lane graphs of map regions, shared by requests.
//
// A request's region (model::SceneRegion of its tracks) is snapped outward to
// a grid of `tile_m` tiles, so nearby scenes ask for the same box, and looked
// up under the key (map id, map version, tile range). A miss loads the box of
// that version from the store (MapStore::LoadRegion, one read transaction:
// one version, read whole); concurrent misses of one key wait for the same
// load. Several versions of one map are cached side by side (a fleet pinned
// to an older version keeps its regions when a newer one is ingested). A
// request holds its region (a shared_ptr), so a version pruned or deleted
// after the load never changes what the request reads: it finishes on memory
// it holds. Entries are evicted least-recently-used when the estimated
// bytes exceed the budget (a region larger than a shard's share of the
// budget is used but not kept).
//
// Sharded by key hash: each shard has its own mutex, held only for the map
// lookup, never while loading.
#ifndef LANERCNN_SERVER_SRC_REGION_CACHE_H_
#define LANERCNN_SERVER_SRC_REGION_CACHE_H_

#include <atomic>
#include <cstdint>
#include <future>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/mapdb/region_graph.h"

namespace lanercnn::server {

using RegionPtr = std::shared_ptr<const mapdb::RegionGraph>;

struct RegionLookup {
  RegionPtr region;
  bool hit = false;  // Served from memory (or by another request's load).
};

// Rough bytes a RegionGraph holds (segments, lanes, relations, index).
int64_t EstimateRegionBytes(const mapdb::RegionGraph& region);

class RegionCache {
 public:
  RegionCache(mapdb::MapStore& store, int64_t budget_bytes, double tile_m, int shards = 8);

  // The region of `map_id` covering `box`, at `version` while the store holds
  // it. A version pruned or deleted since the caller resolved it is not read
  // at all: the latest held version is returned instead, and the caller
  // checks region->map_version() (a pinned request then fails as not held;
  // an unpinned one serves the newer version).
  absl::StatusOr<RegionLookup> Get(const std::string& map_id, int64_t version,
                                   const mapdb::Box2& box);

  // `box` snapped outward to the tile grid.
  mapdb::Box2 Snap(const mapdb::Box2& box) const;

  // Drops the entries of `map_id` at `version` (unset: every version), after a
  // delete or a prune; new versions need no invalidation since they have new
  // keys, but this frees memory early.
  void Forget(const std::string& map_id, std::optional<int64_t> version = std::nullopt);

  int64_t bytes() const { return bytes_.load(); }
  int64_t entries() const { return entries_.load(); }
  int64_t hits() const { return hits_.load(); }
  int64_t misses() const { return misses_.load(); }
  int64_t evictions() const { return evictions_.load(); }
  int64_t budget_bytes() const { return budget_; }

 private:
  struct Key {
    std::string map_id;
    int64_t version;
    int64_t x0, y0, x1, y1;
    bool operator==(const Key&) const = default;
  };
  struct KeyHash {
    size_t operator()(const Key& k) const;
  };
  using Loaded = absl::StatusOr<RegionPtr>;
  struct Entry {
    std::shared_future<Loaded> future;
    int64_t bytes = 0;  // 0 while loading.
    bool ready = false;
    std::list<Key>::iterator lru;
  };
  struct Shard {
    std::mutex mutex;
    std::unordered_map<Key, Entry, KeyHash> map;
    std::list<Key> lru;  // Front: most recent. Only ready entries.
    int64_t bytes = 0;
  };

  Key MakeKey(const std::string& map_id, int64_t version, const mapdb::Box2& box) const;
  void Insert(Shard& shard, const Key& key, const RegionPtr& region);

  mapdb::MapStore& store_;
  int64_t budget_;
  double tile_m_;
  std::vector<std::unique_ptr<Shard>> shards_;
  std::atomic<int64_t> bytes_{0}, entries_{0}, hits_{0}, misses_{0}, evictions_{0};
};

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_REGION_CACHE_H_
