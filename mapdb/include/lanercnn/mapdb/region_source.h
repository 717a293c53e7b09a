// RegionSource: where a forecaster gets the lane graph around a scene. It
// promises the region of one map covering at least the asked box, read from
// one version of the map (RegionGraph::map_version() says which), and that a
// region once returned never changes (it is shared, immutable). NotFound
// means the map does not exist; other errors are the source's own.
//
// The engine (model::Engine) and the evaluator's predictors take a
// RegionSource rather than a store, so the same code runs on the SQLite store
// (StoreRegionSource), on a cache of regions, or on regions made in memory.
#ifndef LANERCNN_MAPDB_REGION_SOURCE_H_
#define LANERCNN_MAPDB_REGION_SOURCE_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/mapdb/region_graph.h"

namespace lanercnn::mapdb {

using SharedRegion = std::shared_ptr<const RegionGraph>;

class RegionSource {
 public:
  virtual ~RegionSource() = default;
  virtual absl::StatusOr<SharedRegion> LoadRegion(const std::string& map_id, const Box2& box,
                                                  const RegionOptions& options = {}) = 0;
};

// Regions read from a MapStore at the map's current version, each read one
// transaction (MapStore::LoadRegion).
class StoreRegionSource final : public RegionSource {
 public:
  explicit StoreRegionSource(MapStore& store) : store_(store) {}
  absl::StatusOr<SharedRegion> LoadRegion(const std::string& map_id, const Box2& box,
                                          const RegionOptions& options = {}) override;

 private:
  MapStore& store_;
};

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_REGION_SOURCE_H_
