// GeoJSON export of a stored lane graph, viewable in QGIS or geojson.io.
//
// Each lane is a Feature whose geometry is its centreline (LineString) and
// whose properties carry its attributes and relations by source id. Maps in a
// UTM-based frame are exported in WGS84 lon/lat (RFC 7946); maps in a local
// metric frame have no geodetic reference, so their coordinates are the local
// metres and the collection says so in its "lanercnn" member.
#ifndef LANERCNN_MAPDB_GEOJSON_H_
#define LANERCNN_MAPDB_GEOJSON_H_

#include <string>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/mapdb/map_store.h"

namespace lanercnn::mapdb {

struct GeoJsonOptions {
  bool local_coordinates = false;  // Force local metres even for UTM maps.
  bool include_boundaries = false; // Also emit each lane's boundaries as features.
};

absl::StatusOr<std::string> LaneGraphToGeoJson(const MapInfo& info, const LaneGraph& graph,
                                               const GeoJsonOptions& options = {});

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_GEOJSON_H_
