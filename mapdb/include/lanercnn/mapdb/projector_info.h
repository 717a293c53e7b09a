// Autoware's map_projector_info.yaml -> the projector fields of ImportOptions.
//
// Autoware's map loader reads this file beside lanelet2_map.osm to know how the
// map's lat/lon became local metres; honouring it makes a map ingested here
// share the frame of an Autoware vehicle's logs. Fields: projector_type (MGRS,
// LocalCartesianUTM, LocalCartesian, TransverseMercator), vertical_datum,
// mgrs_grid, map_origin {latitude, longitude, altitude}.
//
// Promises: never throws (yaml-cpp's exceptions are caught); a bad file gives
// InvalidArgument "FILE:LINE: FIELD: problem"; on error `options` is unchanged.
#ifndef LANERCNN_MAPDB_PROJECTOR_INFO_H_
#define LANERCNN_MAPDB_PROJECTOR_INFO_H_

#include <string_view>

#include "absl/status/status.h"
#include "lanercnn/mapdb/importer.h"

namespace lanercnn::mapdb {

// The name Autoware gives the file, in the map's folder.
inline constexpr std::string_view kMapProjectorInfoFileName = "map_projector_info.yaml";

// Sets options.projector, mgrs_grid, origin_lat/lon/alt and vertical_datum
// from the YAML text (`file_name` is for messages). Fields the file lacks are
// cleared, so the file alone decides the frame. projector_type "Local" (x, y
// taken from the nodes' local_x/local_y tags) is refused as unsupported.
absl::Status ApplyMapProjectorInfo(std::string_view yaml, std::string_view file_name,
                                   ImportOptions& options);

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_PROJECTOR_INFO_H_
