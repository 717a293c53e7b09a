// Conversions between the map store's types (lanercnn::mapdb) and the API's
// (lanercnn.v1): map metadata, lanes with attributes and relations.
#ifndef LANERCNN_SERVER_SRC_MAP_CONVERT_H_
#define LANERCNN_SERVER_SRC_MAP_CONVERT_H_

#include <cstdint>

#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/v1/common.pb.h"
#include "lanercnn/v1/map_service.pb.h"

namespace lanercnn::server {

// `total_lane_length` < 0 leaves MapStats.total_lane_length unset (0);
// `source_size_bytes` likewise (the store does not keep it).
v1::MapInfo ToProto(const mapdb::MapInfo& info, double total_lane_length = -1,
                    int64_t source_size_bytes = -1);
v1::MapFrame ToProto(const mapdb::MapFrame& frame);
v1::MapFormat ToProto(mapdb::MapFormat format);
mapdb::MapFormat FromProto(v1::MapFormat format);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_MAP_CONVERT_H_
