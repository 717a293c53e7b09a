#include "lanercnn/mapdb/region_source.h"

namespace lanercnn::mapdb {

absl::StatusOr<SharedRegion> StoreRegionSource::LoadRegion(const std::string& map_id,
                                                           const Box2& box,
                                                           const RegionOptions& options) {
  absl::StatusOr<RegionGraph> region = store_.LoadRegion(map_id, box, options);
  if (!region.ok()) return region.status();
  return std::make_shared<const RegionGraph>(*std::move(region));
}

}  // namespace lanercnn::mapdb
