// Printing forecasts: a human table, the proto3 JSON of the response, and
// GeoJSON (one LineString per history and per mode, in the map's local
// metres: the client has no projection; the collection says so).
#ifndef LANERCNN_CLIENT_OUTPUT_H_
#define LANERCNN_CLIENT_OUTPUT_H_

#include <string>

#include "google/protobuf/message.h"
#include "lanercnn/v1/forecaster.pb.h"
#include "lanercnn/v1/map_service.pb.h"

namespace lanercnn::client {

// One line per mode: actor, type, mode rank, probability, final position,
// path length; then skipped actors with reasons; then the timings.
std::string FormatTable(const v1::PredictRequest& request, const v1::PredictResponse& response);

// proto3 JSON (lowerCamelCase, int64 as strings), indented.
std::string ToJson(const google::protobuf::Message& message);

// FeatureCollection: each actor's history (kind "history") and each mode
// (kind "forecast", mode rank, probability), coordinates in local metres.
std::string ToGeoJson(const v1::PredictRequest& request, const v1::PredictResponse& response);

// One line per map / lane for `maps list` and `maps lanes`.
std::string FormatMapTable(const std::vector<v1::MapInfo>& maps);
std::string FormatMapInfo(const v1::MapInfo& map);
std::string FormatLaneTable(const std::vector<v1::Lane>& lanes);

}  // namespace lanercnn::client

#endif  // LANERCNN_CLIENT_OUTPUT_H_
