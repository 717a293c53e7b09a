// WGS84 lat/lon <-> UTM metres through PROJ, for the Lanelet2 importer (and
// any other mapdb code that must go back to lat/lon, e.g. GeoJSON export).
//
// Private to mapdb. A UtmProjector owns its own PROJ context, so importers on
// different threads never share PROJ state.
#ifndef LANERCNN_MAPDB_SRC_LANELET2_UTM_H_
#define LANERCNN_MAPDB_SRC_LANELET2_UTM_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::mapdb::lanelet2 {

// The standard UTM zone of a longitude (1..60). Ignores the Norway/Svalbard
// exceptions: the zone is recorded with the map, so any zone is consistent.
int UtmZoneOfLongitude(double lon_deg);

struct LatLon {
  double lat = 0.0;
  double lon = 0.0;
};

class UtmProjector {
 public:
  static absl::StatusOr<UtmProjector> Create(int zone, bool north);

  UtmProjector(UtmProjector&&) noexcept;
  UtmProjector& operator=(UtmProjector&&) noexcept;
  ~UtmProjector();

  // Easting/northing in metres. Fails (InvalidArgument) where PROJ cannot
  // project the point.
  absl::StatusOr<Point2> Forward(double lat_deg, double lon_deg) const;
  // Degrees from easting/northing in metres (UTM, not the map's local frame).
  absl::StatusOr<LatLon> Inverse(double easting, double northing) const;

  // The PROJ string of the projected CRS, e.g. "+proj=utm +zone=31 ...".
  const std::string& definition() const { return definition_; }

 private:
  struct State;
  explicit UtmProjector(std::unique_ptr<State> state, std::string definition);
  std::unique_ptr<State> state_;
  std::string definition_;
};

}  // namespace lanercnn::mapdb::lanelet2

#endif  // LANERCNN_MAPDB_SRC_LANELET2_UTM_H_
