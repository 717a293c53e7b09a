// GeographicLib-backed projectors for Lanelet2 maps: Autoware's MGRS,
// LocalCartesian and TransverseMercator frames (UTM stays on PROJ,
// lanelet2_utm.h, so existing UTM maps keep their exact coordinates). The
// formulas are geo::LocalFrame's (lanercnn/geo/local_frame.h), the ones the
// client uses to put forecasts on WGS84; this file makes the frames.
//
// Private to mapdb. Promises: nothing here throws (GeographicLib's
// GeographicErr is caught and returned as InvalidArgument naming the point or
// the field), and Inverse(Forward(p)) == p to well under 1e-9 degrees.
#ifndef LANERCNN_MAPDB_SRC_GEO_PROJECTOR_H_
#define LANERCNN_MAPDB_SRC_GEO_PROJECTOR_H_

#include <optional>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "lanelet2_utm.h"
#include "lanercnn/geo/local_frame.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::mapdb::geo {

using lanelet2::LatLon;

// True for the frame kinds this file projects: "mgrs", "local_cartesian",
// "transverse_mercator".
bool IsGeoFrameKind(std::string_view kind);

// The frame record of projector `p` (not kUtm). kMgrs needs `mgrs_grid` (a 100
// km square, "54SUE"; the origin is ignored); the others need the origin.
// `altitude` is LocalCartesian's origin height (default 0). Errors name the
// option: "mgrs_grid", "origin".
absl::StatusOr<MapFrame> MakeGeoFrame(Projector p, std::optional<double> lat,
                                      std::optional<double> lon, std::optional<double> altitude,
                                      std::string_view mgrs_grid);

// The MGRS 100 km square holding a point, e.g. "54SUE" (UTM latitudes only).
absl::StatusOr<std::string> MgrsGridOf(double lat_deg, double lon_deg);

class GeoProjector {
 public:
  // From a frame made by MakeGeoFrame (possibly read back from the store).
  static absl::StatusOr<GeoProjector> Create(const MapFrame& frame);

  // Local x, y (metres) of a WGS84 point.
  absl::StatusOr<Point2> Forward(double lat_deg, double lon_deg) const;
  // The WGS84 point of local x, y (for LocalCartesian: on the plane origin's
  // height, the height every node was projected at).
  absl::StatusOr<LatLon> Inverse(const Point2& local) const;

 private:
  explicit GeoProjector(lanercnn::geo::LocalFrame frame) : frame_(std::move(frame)) {}
  lanercnn::geo::LocalFrame frame_;
};

}  // namespace lanercnn::mapdb::geo

#endif  // LANERCNN_MAPDB_SRC_GEO_PROJECTOR_H_
