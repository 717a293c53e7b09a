// Printing forecasts: a human table, the proto3 JSON of the response, and
// GeoJSON (one LineString per history and per mode), in WGS84 when the map is
// geo-referenced and in the map's local metres otherwise; the collection says
// which.
#ifndef LANERCNN_CLIENT_SRC_OUTPUT_H_
#define LANERCNN_CLIENT_SRC_OUTPUT_H_

#include <string>

#include "absl/status/statusor.h"
#include "google/protobuf/message.h"
#include "lanercnn/geo/local_frame.h"
#include "lanercnn/v1/forecaster.pb.h"
#include "lanercnn/v1/map_service.pb.h"

namespace lanercnn::client {

// One line per mode: actor, type, mode rank, probability, final position,
// path length; then skipped actors with reasons; then the timings.
std::string FormatTable(const v1::PredictRequest& request, const v1::PredictResponse& response);

// proto3 JSON (lowerCamelCase, int64 as strings), indented.
std::string ToJson(const google::protobuf::Message& message);

// The WGS84 tie of a map's frame (from GetMap); FailedPrecondition for a frame
// without one (MAP_FRAME_KIND_LOCAL), whose coordinates stay local metres.
absl::StatusOr<geo::LocalFrame> Wgs84FrameOf(const v1::MapFrame& frame);

// FeatureCollection: each actor's history (kind "history") and each mode
// (kind "forecast", mode rank, probability). With `wgs84` the coordinates are
// [longitude, latitude] (RFC 7946, so it overlays the map's WGS84 lane export
// in QGIS or geojson.io); without it, local metres. Fails, naming the point,
// when a point cannot be projected.
absl::StatusOr<std::string> ToGeoJson(const v1::PredictRequest& request,
                                      const v1::PredictResponse& response,
                                      const geo::LocalFrame* wgs84 = nullptr);

// One line per map / lane for `maps list` and `maps lanes`.
std::string FormatMapTable(const std::vector<v1::MapInfo>& maps);
std::string FormatMapInfo(const v1::MapInfo& map);
std::string FormatLaneTable(const std::vector<v1::Lane>& lanes);

}  // namespace lanercnn::client

#endif  // LANERCNN_CLIENT_SRC_OUTPUT_H_
