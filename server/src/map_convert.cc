#include "map_convert.h"

#include "google/protobuf/util/time_util.h"

namespace lanercnn::server {

v1::MapFormat ToProto(mapdb::MapFormat format) {
  return static_cast<v1::MapFormat>(static_cast<int>(format));
}

mapdb::MapFormat FromProto(v1::MapFormat format) {
  return static_cast<mapdb::MapFormat>(static_cast<int>(format));
}

v1::MapFrame ToProto(const mapdb::MapFrame& f) {
  v1::MapFrame out;
  const bool utm = f.kind == "utm";
  const bool mgrs = f.kind == "mgrs";
  if (utm) {
    out.set_kind(v1::MAP_FRAME_KIND_UTM);
  } else if (mgrs) {
    out.set_kind(v1::MAP_FRAME_KIND_MGRS);
  } else if (f.kind == "local_cartesian") {
    out.set_kind(v1::MAP_FRAME_KIND_LOCAL_CARTESIAN);
  } else if (f.kind == "transverse_mercator") {
    out.set_kind(v1::MAP_FRAME_KIND_TRANSVERSE_MERCATOR);
  } else {
    out.set_kind(v1::MAP_FRAME_KIND_LOCAL);
  }
  out.set_mgrs_grid(f.mgrs_grid);
  if (f.origin_alt) out.set_origin_alt(*f.origin_alt);
  out.set_vertical_datum(f.vertical_datum);
  if (utm || mgrs) {
    out.set_utm_zone(f.utm_zone);
    out.set_utm_north(f.utm_north);
  }
  // A local frame may carry its source's geo-reference too (OpenDRIVE).
  out.set_origin_x(f.origin_x);
  out.set_origin_y(f.origin_y);
  out.set_proj_definition(f.proj_definition);
  if (f.origin_lat) out.set_origin_lat(*f.origin_lat);
  if (f.origin_lon) out.set_origin_lon(*f.origin_lon);
  out.set_description(f.description);
  return out;
}

v1::MapInfo ToProto(const mapdb::MapInfo& m, double total_lane_length, int64_t source_size_bytes) {
  v1::MapInfo out;
  out.set_map_id(m.map_id);
  out.set_version(m.version);
  v1::MapStats* s = out.mutable_stats();
  s->set_lane_count(m.lane_count);
  s->set_segment_count(m.segment_count);
  s->set_relation_count(m.relation_count);
  s->set_inferred_relation_count(m.inferred_relation_count);
  if (total_lane_length >= 0) s->set_total_lane_length(total_lane_length);
  v1::BoundingBox* b = out.mutable_bounds();
  b->set_min_x(m.bbox.min_x);
  b->set_min_y(m.bbox.min_y);
  b->set_max_x(m.bbox.max_x);
  b->set_max_y(m.bbox.max_y);
  *out.mutable_frame() = ToProto(m.frame);
  out.set_source_format(ToProto(m.format));
  out.set_source_file_name(m.source_name);
  out.set_source_sha256(m.source_sha256);
  if (source_size_bytes >= 0) out.set_source_size_bytes(source_size_bytes);
  google::protobuf::Timestamp ts;
  if (google::protobuf::util::TimeUtil::FromString(m.ingested_at, &ts)) {
    *out.mutable_ingest_time() = ts;
  }
  out.set_warning_count(static_cast<int64_t>(m.warnings.size()));
  return out;
}

}  // namespace lanercnn::server
