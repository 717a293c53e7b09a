// Map importers: bytes of a map file in a supported format -> LaneGraph.
//
// Every importer takes the file's bytes (already gunzipped) and the file's
// name, so the CLI and the IngestMap RPC share one code path. An importer never
// throws: malformed input returns InvalidArgument naming the file and the
// element (and the line, where the parser knows it); nothing is partially
// returned.
#ifndef LANERCNN_MAPDB_IMPORTER_H_
#define LANERCNN_MAPDB_IMPORTER_H_

#include <optional>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::mapdb {

enum class MapFormat : int {
  kUnspecified = 0,
  kLanelet2Osm = 1,
  kCommonRoadXml = 2,
  kArgoverse2Json = 3,
  kArgoverse1Csv = 4,
  kOpenDrive = 5,
};
std::string_view MapFormatName(MapFormat f);  // "lanelet2_osm", "commonroad_xml", ..., "opendrive"
absl::StatusOr<MapFormat> ParseMapFormat(std::string_view name);

// How a Lanelet2 map's WGS84 lat/lon become local metres (docs/importers.md,
// "Lanelet2 OSM"). kUtm is the default and Autoware's LocalCartesianUTM; the
// others follow Autoware's map_projector_info.yaml projector types.
enum class Projector : int {
  kUtm = 0,                 // UTM of the origin's zone minus UTM(origin).
  kMgrs = 1,                // UTM minus the south-west corner of an MGRS 100 km square.
  kLocalCartesian = 2,      // East-north-up tangent plane at the origin (GeographicLib).
  kTransverseMercator = 3,  // UTM's k0 on the origin's meridian, minus TM(origin).
};
// "utm", "mgrs", "local_cartesian", "transverse_mercator" (also MapFrame::kind).
std::string_view ProjectorName(Projector p);
// Accepts the names above and Autoware's projector_type values (MGRS,
// LocalCartesianUTM, LocalCartesian, TransverseMercator); `field` names the
// option in the error.
absl::StatusOr<Projector> ParseProjector(std::string_view name, std::string_view field);

struct ImportOptions {
  // Lanelet2 OSM: the geodetic origin of the local frame. When unset, a map
  // whose coordinates all lie within 1 degree of (0, 0) uses the INTERACTION
  // convention (UTM zone 31 north, origin = projection of lat/lon 0,0);
  // otherwise the origin is the mean of the map's nodes and the UTM zone is
  // the origin's zone.
  std::optional<double> origin_lat;
  std::optional<double> origin_lon;
  // Lanelet2 OSM: the projector. kMgrs needs `mgrs_grid` (a 100 km square such
  // as "54SUE"); kLocalCartesian and kTransverseMercator need the origin.
  Projector projector = Projector::kUtm;
  std::string mgrs_grid;
  // Lanelet2 OSM, kLocalCartesian: ellipsoidal height, metres, of the tangent
  // plane's origin (default 0); every node is taken to lie at this height.
  std::optional<double> origin_alt;
  // Recorded with the frame (Autoware's vertical_datum, e.g. "WGS84"); not
  // applied, since the importer keeps only x, y.
  std::string vertical_datum;
  // Argoverse 1 CSV: end points closer than this join as successor/predecessor.
  double av1_successor_join_m = 0.05;
  // Argoverse 1 CSV: neighbour inference thresholds (lateral distance, angle).
  double av1_neighbor_max_distance_m = 5.0;
  double av1_neighbor_max_angle_deg = 30.0;
};

// Detects the format from the file name and the first bytes (a name ending in
// .xodr or .xodr.gz is OpenDRIVE whatever it holds).
absl::StatusOr<MapFormat> DetectMapFormat(std::string_view file_name, std::string_view bytes);

absl::StatusOr<LaneGraph> ImportLanelet2Osm(std::string_view bytes, std::string_view file_name,
                                            const ImportOptions& options);
absl::StatusOr<LaneGraph> ImportCommonRoad(std::string_view bytes, std::string_view file_name,
                                           const ImportOptions& options);
absl::StatusOr<LaneGraph> ImportArgoverse2Json(std::string_view bytes, std::string_view file_name,
                                               const ImportOptions& options);
absl::StatusOr<LaneGraph> ImportArgoverse1Csv(std::string_view bytes, std::string_view file_name,
                                              const ImportOptions& options);
// ASAM OpenDRIVE 1.4-1.7 (.xodr); docs/importers.md, "OpenDRIVE".
absl::StatusOr<LaneGraph> ImportOpenDrive(std::string_view bytes, std::string_view file_name,
                                          const ImportOptions& options);

// Dispatches on `format` (kUnspecified: detect), then validates the result.
absl::StatusOr<LaneGraph> ImportMap(std::string_view bytes, std::string_view file_name,
                                    MapFormat format, const ImportOptions& options);

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_IMPORTER_H_
