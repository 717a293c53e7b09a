#include "map_ops.h"


#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <vector>

#include "absl/strings/str_format.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/projector_info.h"
#include "map_convert.h"

namespace lanercnn::server {
namespace {

using Clock = std::chrono::steady_clock;

std::string Hex(std::string_view s) {
  static const char* const kDigits = "0123456789abcdef";
  std::string out;
  for (unsigned char c : s) {
    out += kDigits[c >> 4];
    out += kDigits[c & 15];
  }
  return out;
}

bool Unhex(std::string_view s, std::string& out) {
  if (s.size() % 2 != 0) return false;
  out.clear();
  auto val = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
  };
  for (size_t i = 0; i < s.size(); i += 2) {
    const int a = val(s[i]), b = val(s[i + 1]);
    if (a < 0 || b < 0) return false;
    out += static_cast<char>(a * 16 + b);
  }
  return true;
}

uint64_t Fnv1a(std::string_view s) {
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}

RpcError BadPageToken(const std::string& why) {
  RpcError e = InvalidField("page_token", why);
  e.reason = v1::ERROR_REASON_INVALID_PAGE_TOKEN;
  return e;
}

RpcError VersionConflict(const std::string& map_id, int64_t expected, int64_t current) {
  RpcError e;
  e.code = absl::StatusCode::kAborted;
  e.reason = v1::ERROR_REASON_VERSION_CONFLICT;
  e.message =
      absl::StrFormat("map '%s' is at version %d, not the expected %d", map_id, current, expected);
  e.metadata["map_id"] = map_id;
  e.metadata["expected_version"] = std::to_string(expected);
  e.metadata["current_version"] = std::to_string(current);
  e.retry_delay_seconds = 0.1;
  return e;
}

RpcError StoreError(const absl::Status& s, const std::string& map_id) {
  if (absl::IsNotFound(s)) return MapNotFound(map_id);
  return FromAbsl(s);
}

bool IsLowerHex64(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

// Keeps every k-th point of `points` (the first and the last always).
void KeepEvery(google::protobuf::RepeatedPtrField<v1::Point2>& points, int k) {
  const int n = points.size();
  if (n <= 2 || k <= 1) return;
  google::protobuf::RepeatedPtrField<v1::Point2> kept;
  for (int i = 0; i < n - 1; i += k) *kept.Add() = points.Get(i);
  *kept.Add() = points.Get(n - 1);
  points.Swap(&kept);
}

}  // namespace

void ThinToFit(v1::Lane& lane, size_t max_bytes) {
  const v1::Lane whole = lane;
  for (int k = 2; lane.ByteSizeLong() > max_bytes && k < (1 << 30); k *= 2) {
    lane = whole;
    KeepEvery(*lane.mutable_centerline(), k);
    KeepEvery(*lane.mutable_left_boundary(), k);
    KeepEvery(*lane.mutable_right_boundary(), k);
    lane.set_simplified(true);
  }
}

MapOps::MapOps(mapdb::MapStore& store, MapCatalog& catalog, RegionCache& regions,
               LaneIndexCache& lanes, const ServerLimits& limits)
    : store_(store), catalog_(catalog), regions_(regions), lanes_(lanes), limits_(limits) {}

RpcError MapOps::CheckMapId(const std::string& map_id, const char* field) const {
  if (absl::Status s = mapdb::ValidateMapId(map_id); !s.ok()) {
    return InvalidField(field, std::string(s.message()));
  }
  return RpcError{};
}

double MapOps::TotalLength(const std::string& map_id, int64_t version) {
  {
    std::lock_guard<std::mutex> lock(length_mutex_);
    auto it = lengths_.find({map_id, version});
    if (it != lengths_.end()) return it->second;
  }
  auto index = lanes_.Get(map_id, version);
  if (!index.ok()) return -1;
  std::lock_guard<std::mutex> lock(length_mutex_);
  lengths_[{map_id, version}] = (*index)->total_length();
  return (*index)->total_length();
}

RpcError MapOps::List(const v1::ListMapsRequest& r, v1::ListMapsResponse& out) {
  if (r.page_size() < 0) return InvalidField("page_size", "must be >= 0");
  const int size = std::min(r.page_size() == 0 ? 100 : r.page_size(), limits_.max_list_page_size);
  std::string after;
  if (!r.page_token().empty()) {
    if (r.page_token().rfind("lm1:", 0) != 0 || !Unhex(r.page_token().substr(4), after)) {
      return BadPageToken("not a ListMaps page token");
    }
  }
  auto maps = store_.ListMaps();
  if (!maps.ok()) return FromAbsl(maps.status());
  for (const mapdb::MapInfo& m : *maps) {
    if (!after.empty() && m.map_id <= after) continue;
    if (out.maps_size() == size) {
      out.set_next_page_token("lm1:" + Hex(out.maps(out.maps_size() - 1).map_id()));
      break;
    }
    *out.add_maps() = ToProto(m, TotalLength(m.map_id, m.version));
  }
  return RpcError{};
}

RpcError MapOps::ListVersions(const v1::ListMapVersionsRequest& r,
                              v1::ListMapVersionsResponse& out) {
  RpcError e;
  if (absl::Status s = mapdb::ValidateMapId(r.map_id()); !s.ok()) {
    e.AddViolation("map_id", std::string(s.message()));
  }
  if (r.page_size() < 0) e.AddViolation("page_size", "must be >= 0");
  if (!e.violations.empty()) return InvalidArgument(std::move(e.violations));
  const int size = std::min(r.page_size() == 0 ? 100 : r.page_size(), limits_.max_list_page_size);
  // A token is the last version of the previous page, bound to the map id.
  const std::string prefix = "lv1:" + Hex(r.map_id()) + ":";
  int64_t before = INT64_MAX;
  if (!r.page_token().empty()) {
    long long v = 0;
    char extra = 0;
    if (r.page_token().rfind(prefix, 0) != 0 ||
        std::sscanf(r.page_token().c_str() + prefix.size(), "%lld%c", &v, &extra) != 1 || v < 1) {
      return BadPageToken("not a ListMapVersions page token of this map id");
    }
    before = v;
  }
  auto versions = store_.ListMapVersions(r.map_id());
  if (!versions.ok()) return StoreError(versions.status(), r.map_id());
  for (const mapdb::MapInfo& m : *versions) {  // Newest first.
    if (m.version >= before) continue;
    if (out.versions_size() == size) {
      out.set_next_page_token(
          absl::StrFormat("%s%d", prefix, out.versions(out.versions_size() - 1).version()));
      break;
    }
    *out.add_versions() = ToProto(m, TotalLength(m.map_id, m.version));
  }
  return RpcError{};
}

RpcError MapOps::All(int limit, std::vector<v1::MapInfo>& out, int64_t& count) {
  auto maps = store_.ListMaps();
  if (!maps.ok()) return FromAbsl(maps.status());
  count = static_cast<int64_t>(maps->size());
  for (const mapdb::MapInfo& m : *maps) {
    if (static_cast<int>(out.size()) >= limit) break;
    out.push_back(ToProto(m));
  }
  return RpcError{};
}

RpcError MapOps::Get(const v1::GetMapRequest& r, v1::MapInfo& out) {
  if (RpcError e = CheckMapId(r.map_id(), "map_id"); !e.ok()) return e;
  if (r.has_version() && r.version() < 1) return InvalidField("version", "must be >= 1 when set");
  const std::optional<int64_t> version =
      r.has_version() ? std::optional<int64_t>(r.version()) : std::nullopt;
  auto info = store_.GetMap(r.map_id(), version);
  if (!info.ok()) return catalog_.LookupError(info.status(), r.map_id(), version);
  out = ToProto(*info, TotalLength(info->map_id, info->version));
  return RpcError{};
}

RpcError MapOps::Delete(const v1::DeleteMapRequest& r, v1::DeleteMapResponse& out) {
  RpcError e;
  if (absl::Status s = mapdb::ValidateMapId(r.map_id()); !s.ok()) {
    e.AddViolation("map_id", std::string(s.message()));
  }
  if (r.has_expected_version() && r.expected_version() < 1) {
    e.AddViolation("expected_version", "must be >= 1 when set");
  }
  if (r.has_version() && r.version() < 1) e.AddViolation("version", "must be >= 1 when set");
  if (!e.violations.empty()) return InvalidArgument(std::move(e.violations));
  std::lock_guard<std::mutex> lock(write_mutex_);
  auto held = store_.ListMapVersions(r.map_id());  // Newest first.
  if (!held.ok()) return StoreError(held.status(), r.map_id());
  const int64_t latest = held->front().version;
  if (r.has_expected_version() && r.expected_version() != latest) {
    return VersionConflict(r.map_id(), r.expected_version(), latest);
  }
  out.set_map_id(r.map_id());
  if (r.has_version()) {
    if (absl::Status s = store_.DeleteMapVersion(r.map_id(), r.version()); !s.ok()) {
      return catalog_.LookupError(s, r.map_id(), r.version());
    }
    out.add_deleted_versions(r.version());
  } else {
    if (absl::Status s = store_.DeleteMap(r.map_id()); !s.ok()) return StoreError(s, r.map_id());
    for (const mapdb::MapInfo& m : *held) out.add_deleted_versions(m.version);
  }
  out.set_deleted_version(out.deleted_versions(0));
  catalog_.Invalidate(r.map_id());
  const std::optional<int64_t> one =
      r.has_version() ? std::optional<int64_t>(r.version()) : std::nullopt;
  regions_.Forget(r.map_id(), one);
  lanes_.Forget(r.map_id(), one);
  return RpcError{};
}

RpcError MapOps::Query(const v1::QueryLanesRequest& r, v1::QueryLanesResponse& out) {
  RpcError e;
  if (absl::Status s = mapdb::ValidateMapId(r.map_id()); !s.ok()) {
    e.AddViolation("map_id", std::string(s.message()));
  }
  if (r.has_map_version() && r.map_version() < 1) {
    e.AddViolation("map_version", "must be >= 1 when set");
  }
  if (r.max_results() < 0) e.AddViolation("max_results", "must be >= 0");
  mapdb::Box2 box;
  mapdb::Point2 center;
  double radius = 0;
  switch (r.region_case()) {
    case v1::QueryLanesRequest::kBbox: {
      const v1::BoundingBox& b = r.bbox();
      if (!(std::isfinite(b.min_x()) && std::isfinite(b.min_y()) && std::isfinite(b.max_x()) &&
            std::isfinite(b.max_y()) && b.min_x() <= b.max_x() && b.min_y() <= b.max_y())) {
        e.AddViolation("bbox", "must be finite with min_x <= max_x and min_y <= max_y");
      }
      box = {b.min_x(), b.min_y(), b.max_x(), b.max_y()};
      break;
    }
    case v1::QueryLanesRequest::kCircle: {
      const v1::Circle& c = r.circle();
      if (!c.has_center()) e.AddViolation("circle.center", "is required");
      if (!(std::isfinite(c.center().x()) && std::isfinite(c.center().y()))) {
        e.AddViolation("circle.center", "must be finite");
      }
      if (!(std::isfinite(c.radius()) && c.radius() > 0)) {
        e.AddViolation("circle.radius", "must be finite and > 0");
      }
      center = {c.center().x(), c.center().y()};
      radius = c.radius();
      break;
    }
    default:
      e.AddViolation("region", "set bbox or circle");
  }
  if (!e.violations.empty()) return InvalidArgument(std::move(e.violations));
  if (r.has_circle() && radius > limits_.max_query_radius) {
    return LimitExceeded("max_query_radius", std::llround(limits_.max_query_radius),
                         std::llround(std::ceil(radius)), "circle.radius",
                         absl::StrFormat("radius %.6g m is over the limit of %.6g m", radius,
                                         limits_.max_query_radius));
  }
  const int page =
      std::min(r.max_results() == 0 ? 1000 : r.max_results(), limits_.max_query_results);

  // The page token binds the version, the offset and every other field.
  v1::QueryLanesRequest canonical = r;
  canonical.clear_page_token();
  std::string serialized;
  canonical.SerializeToString(&serialized);
  const std::string fingerprint = absl::StrFormat("%016x", Fnv1a(serialized));
  int64_t token_version = 0;
  int64_t offset = 0;
  if (!r.page_token().empty()) {
    char fp[17] = {0};
    long long v = 0, o = 0;
    if (std::sscanf(r.page_token().c_str(), "ql1:%lld:%lld:%16s", &v, &o, fp) != 3 || v < 1 ||
        o < 0) {
      return BadPageToken("not a QueryLanes page token");
    }
    if (fingerprint != fp) return BadPageToken("the token was issued for a different query");
    token_version = v;
    offset = o;
  }

  // A page token pins the version of the first page (the fingerprint binds
  // map_version too, so a pinned request's token names the same version).
  std::optional<int64_t> want;
  if (r.has_map_version()) want = r.map_version();
  if (token_version != 0) want = token_version;
  auto index = lanes_.Get(r.map_id(), want);
  if (!index.ok()) {
    if (absl::IsNotFound(index.status()) && want) {
      return catalog_.VersionUnavailable(
          r.map_id(), *want, r.page_token().empty() ? "" : "; restart without page_token");
    }
    return StoreError(index.status(), r.map_id());
  }
  const mapdb::LaneIndex& lanes = **index;

  out.set_map_id(r.map_id());
  out.set_map_version(lanes.version());
  std::vector<std::pair<int32_t, double>> hits;
  if (r.has_bbox()) {
    for (int32_t lane : lanes.InBox(box)) hits.emplace_back(lane, -1.0);
  } else {
    hits = lanes.InCircle(center, radius);
  }
  // A page ends at `page` lanes or at kMaxQueryPageBytes; it always holds at
  // least one lane, thinned when that lane alone is over the bound.
  size_t bytes = 0;
  for (size_t i = offset; i < hits.size() && out.lanes_size() < page; ++i) {
    v1::Lane lane = LaneToProto(lanes, hits[i].first, r.include_boundaries());
    if (r.has_circle()) lane.set_distance(hits[i].second);
    ThinToFit(lane, kMaxQueryPageBytes);
    const size_t lane_bytes = lane.ByteSizeLong() + 8;  // The field's tag and length.
    if (out.lanes_size() > 0 && bytes + lane_bytes > kMaxQueryPageBytes) break;
    bytes += lane_bytes;
    *out.add_lanes() = std::move(lane);
  }
  if (offset + out.lanes_size() < static_cast<int64_t>(hits.size())) {
    out.set_next_page_token(
        absl::StrFormat("ql1:%d:%d:%s", lanes.version(), offset + out.lanes_size(), fingerprint));
  }
  return RpcError{};
}

MapOps::Upload::Upload(MapOps& ops) : ops_(ops), started_(Clock::now()) {}

RpcError MapOps::Upload::Add(const v1::IngestMapRequest& m) {
  ++messages_;
  if (!have_header_) {
    if (!m.has_header()) return InvalidField("header", "the first message must carry the header");
    header_ = m.header();
    have_header_ = true;
    const v1::IngestMapHeader& h = header_;
    RpcError e;
    if (absl::Status s = mapdb::ValidateMapId(h.map_id()); !s.ok()) {
      e.AddViolation("header.map_id", std::string(s.message()));
    }
    if (h.file_name().empty() || h.file_name().size() > 255 ||
        h.file_name().find('/') != std::string::npos ||
        h.file_name().find('\\') != std::string::npos ||
        h.file_name().find('\0') != std::string::npos) {
      e.AddViolation("header.file_name", "must be 1 to 255 bytes without directories");
    }
    if (!v1::MapFormat_IsValid(h.format())) {
      e.AddViolation("header.format", absl::StrFormat("unknown format %d", h.format()));
    }
    const v1::IngestOptions& o = h.options();
    if (o.has_origin_lat() != o.has_origin_lon()) {
      e.AddViolation(o.has_origin_lat() ? "header.options.origin_lon" : "header.options.origin_lat",
                     "origin_lat and origin_lon must be set together");
    }
    if (o.has_origin_lat() && !(std::isfinite(o.origin_lat()) && std::abs(o.origin_lat()) <= 90)) {
      e.AddViolation("header.options.origin_lat", "must be in [-90, 90]");
    }
    if (o.has_origin_lon() && !(std::isfinite(o.origin_lon()) && std::abs(o.origin_lon()) <= 180)) {
      e.AddViolation("header.options.origin_lon", "must be in [-180, 180]");
    }
    if (o.has_av1_successor_join_distance() &&
        !(o.av1_successor_join_distance() > 0 && o.av1_successor_join_distance() <= 5)) {
      e.AddViolation("header.options.av1_successor_join_distance", "must be in (0, 5]");
    }
    if (o.has_av1_neighbor_max_distance() &&
        !(o.av1_neighbor_max_distance() > 0 && o.av1_neighbor_max_distance() <= 20)) {
      e.AddViolation("header.options.av1_neighbor_max_distance", "must be in (0, 20]");
    }
    if (o.has_av1_neighbor_max_angle_deg() &&
        !(o.av1_neighbor_max_angle_deg() > 0 && o.av1_neighbor_max_angle_deg() <= 90)) {
      e.AddViolation("header.options.av1_neighbor_max_angle_deg", "must be in (0, 90]");
    }
    if (!v1::MapProjector_IsValid(o.projector())) {
      e.AddViolation("header.options.projector", absl::StrFormat("unknown projector %d", o.projector()));
    }
    if (o.has_origin_alt() && !(std::isfinite(o.origin_alt()) && std::abs(o.origin_alt()) <= 1e5)) {
      e.AddViolation("header.options.origin_alt", "must be in [-100000, 100000]");
    }
    if (o.mgrs_grid().size() > 16) {
      e.AddViolation("header.options.mgrs_grid", "must be at most 16 bytes, e.g. 54SUE");
    }
    if (o.vertical_datum().size() > 64) {
      e.AddViolation("header.options.vertical_datum", "must be at most 64 bytes");
    }
    if (o.projector_info_yaml().size() > 64 * 1024) {
      e.AddViolation("header.options.projector_info_yaml", "must be at most 64 KiB");
    }
    if (!o.projector_info_yaml().empty() &&
        (o.projector() != v1::MAP_PROJECTOR_UNSPECIFIED || !o.mgrs_grid().empty() ||
         o.has_origin_lat() || o.has_origin_lon() || o.has_origin_alt() ||
         !o.vertical_datum().empty())) {
      e.AddViolation("header.options.projector_info_yaml",
                     "set either projector_info_yaml or projector, mgrs_grid, origin_lat, "
                     "origin_lon, origin_alt and vertical_datum, not both");
    }
    if (h.has_total_size() && h.total_size() < 0) {
      e.AddViolation("header.total_size", "must be >= 0");
    }
    if (!h.sha256().empty() && !IsLowerHex64(h.sha256())) {
      e.AddViolation("header.sha256", "must be 64 lowercase hex digits");
    }
    if (h.has_expected_version() && h.expected_version() < 0) {
      e.AddViolation("header.expected_version", "must be >= 0 when set");
    }
    if (!e.violations.empty()) return InvalidArgument(std::move(e.violations));
    if (h.has_total_size() && h.total_size() > ops_.limits_.max_map_bytes) {
      return LimitExceeded("max_map_bytes", ops_.limits_.max_map_bytes, h.total_size(),
                           "header.total_size",
                           absl::StrFormat("%d bytes announced, at most %d allowed", h.total_size(),
                                           ops_.limits_.max_map_bytes));
    }
    return RpcError{};
  }
  if (!m.has_chunk()) {
    return InvalidField("header", absl::StrFormat("message %d carries a header again; only the "
                                                  "first message may",
                                                  messages_ - 1));
  }
  if (m.chunk().empty()) {
    return InvalidField("chunk", absl::StrFormat("message %d is an empty chunk", messages_ - 1));
  }
  if (static_cast<int64_t>(bytes_.size() + m.chunk().size()) > ops_.limits_.max_map_bytes) {
    return LimitExceeded("max_map_bytes", ops_.limits_.max_map_bytes,
                         static_cast<int64_t>(bytes_.size() + m.chunk().size()), "chunk",
                         absl::StrFormat("upload is over %d bytes", ops_.limits_.max_map_bytes));
  }
  bytes_ += m.chunk();
  return InflateArrived(/*at_end=*/false);
}

RpcError MapOps::Upload::InflateArrived(bool at_end) {
  // Whether the upload is gzip is known once two bytes have arrived.
  if (!inflater_ && !plain_) {
    if (header_.options().gzip() || base::HasGzipMagic(bytes_)) {
      base::InflateLimits limits;
      limits.max_output_bytes = ops_.limits_.max_map_bytes;
      inflater_ = std::make_unique<base::GzipInflater>(header_.file_name(), limits);
    } else if (bytes_.size() >= 2 || at_end) {
      plain_ = true;
    }
  }
  if (!inflater_) return RpcError{};
  const std::string_view arrived = std::string_view(bytes_).substr(inflated_upto_);
  inflated_upto_ = bytes_.size();
  absl::Status s = inflater_->Feed(arrived, inflated_);
  if (s.ok() && at_end) s = inflater_->Finish();
  if (s.ok()) return RpcError{};
  std::string().swap(inflated_);
  if (absl::IsResourceExhausted(s)) {
    return LimitExceeded("max_map_bytes", ops_.limits_.max_map_bytes, ops_.limits_.max_map_bytes + 1,
                         "chunk", std::string(s.message()));
  }
  return InvalidField("chunk", std::string(s.message()));
}

RpcError MapOps::Upload::Commit(const std::function<RpcError()>& abandoned,
                                v1::IngestMapResponse& out) {
  if (!have_header_) return InvalidField("header", "the stream carried no message");
  const v1::IngestMapHeader& h = header_;
  if (bytes_.empty()) return InvalidField("chunk", "no bytes were uploaded");
  const std::string sha = mapdb::Sha256Hex(bytes_);
  if (h.has_total_size() && h.total_size() != static_cast<int64_t>(bytes_.size())) {
    RpcError e = InvalidField(
        "header.total_size",
        absl::StrFormat("announced %d bytes, received %d", h.total_size(), bytes_.size()));
    e.reason = v1::ERROR_REASON_UPLOAD_MISMATCH;
    e.metadata["expected"] = std::to_string(h.total_size());
    e.metadata["actual"] = std::to_string(bytes_.size());
    return e;
  }
  if (!h.sha256().empty() && h.sha256() != sha) {
    RpcError e = InvalidField("header.sha256",
                              absl::StrFormat("announced %s, received %s", h.sha256(), sha));
    e.reason = v1::ERROR_REASON_UPLOAD_MISMATCH;
    e.metadata["expected"] = h.sha256();
    e.metadata["actual"] = sha;
    return e;
  }
  const int64_t uploaded = static_cast<int64_t>(bytes_.size());
  if (RpcError e = InflateArrived(/*at_end=*/true); !e.ok()) return e;
  std::string inflated;
  if (inflater_) {
    inflated.swap(inflated_);
    std::string().swap(bytes_);
  } else {
    inflated.swap(bytes_);
  }

  mapdb::MapFormat format = FromProto(h.format());
  if (format == mapdb::MapFormat::kUnspecified) {
    auto detected = mapdb::DetectMapFormat(h.file_name(), inflated);
    if (!detected.ok())
      return InvalidField("header.format", std::string(detected.status().message()));
    format = *detected;
  }
  mapdb::ImportOptions options;
  const v1::IngestOptions& o = h.options();
  if (o.has_origin_lat()) options.origin_lat = o.origin_lat();
  if (o.has_origin_lon()) options.origin_lon = o.origin_lon();
  if (o.has_origin_alt()) options.origin_alt = o.origin_alt();
  options.mgrs_grid = o.mgrs_grid();
  options.vertical_datum = o.vertical_datum();
  switch (o.projector()) {
    case v1::MAP_PROJECTOR_MGRS: options.projector = mapdb::Projector::kMgrs; break;
    case v1::MAP_PROJECTOR_LOCAL_CARTESIAN:
      options.projector = mapdb::Projector::kLocalCartesian;
      break;
    case v1::MAP_PROJECTOR_TRANSVERSE_MERCATOR:
      options.projector = mapdb::Projector::kTransverseMercator;
      break;
    default: options.projector = mapdb::Projector::kUtm; break;
  }
  if (!o.projector_info_yaml().empty()) {
    if (auto s = mapdb::ApplyMapProjectorInfo(o.projector_info_yaml(),
                                              mapdb::kMapProjectorInfoFileName, options);
        !s.ok()) {
      return InvalidField("header.options.projector_info_yaml", std::string(s.message()));
    }
  }
  if (o.has_av1_successor_join_distance())
    options.av1_successor_join_m = o.av1_successor_join_distance();
  if (o.has_av1_neighbor_max_distance())
    options.av1_neighbor_max_distance_m = o.av1_neighbor_max_distance();
  if (o.has_av1_neighbor_max_angle_deg())
    options.av1_neighbor_max_angle_deg = o.av1_neighbor_max_angle_deg();
  const auto parse_start = Clock::now();
  auto graph = mapdb::ImportMap(inflated, h.file_name(), format, options);
  auto parse_error = [&](const absl::Status& s) {
    RpcError e = InvalidField("chunk", std::string(s.message()));
    e.reason = v1::ERROR_REASON_MAP_PARSE_ERROR;
    e.metadata["file_name"] = h.file_name();
    return e;
  };
  if (!graph.ok()) return parse_error(graph.status());
  std::string().swap(inflated);

  mapdb::IngestRequest request;
  request.map_id = h.map_id();
  request.format = format;
  request.source_name = h.file_name();
  request.source_sha256 = sha;
  request.parse_seconds = std::chrono::duration<double>(Clock::now() - parse_start).count();

  std::lock_guard<std::mutex> lock(ops_.write_mutex_);
  int64_t previous = 0;
  if (auto current = ops_.store_.GetMap(h.map_id()); current.ok()) {
    previous = current->version;
  } else if (!absl::IsNotFound(current.status())) {
    return FromAbsl(current.status());
  }
  if (h.has_expected_version() && h.expected_version() != previous) {
    return VersionConflict(h.map_id(), h.expected_version(), previous);
  }
  if (RpcError e = abandoned(); !e.ok()) return e;
  std::vector<int64_t> pruned;
  auto info = ops_.store_.Ingest(request, *graph, nullptr, &pruned);
  if (!info.ok()) {
    if (absl::IsInvalidArgument(info.status())) return parse_error(info.status());
    return FromAbsl(info.status());
  }
  // The versions still held keep their cached regions and lanes.
  ops_.catalog_.Invalidate(h.map_id());
  for (int64_t v : pruned) {
    ops_.regions_.Forget(h.map_id(), v);
    ops_.lanes_.Forget(h.map_id(), v);
    out.add_pruned_versions(v);
  }

  out.set_map_id(info->map_id);
  out.set_version(info->version);
  out.set_previous_version(previous);
  out.set_format(ToProto(info->format));
  out.set_lane_count(info->lane_count);
  out.set_segment_count(info->segment_count);
  out.set_relation_count(info->relation_count);
  out.set_inferred_relation_count(info->inferred_relation_count);
  for (size_t i = 0; i < info->warnings.size() && i < 100; ++i) out.add_warnings(info->warnings[i]);
  out.set_warning_count(static_cast<int64_t>(info->warnings.size()));
  out.set_uploaded_bytes(uploaded);
  out.set_sha256(sha);
  out.set_elapsed_seconds(std::chrono::duration<double>(Clock::now() - started_).count());
  double length = 0;
  for (const mapdb::Lane& lane : graph->lanes) length += mapdb::PolylineLength(lane.centerline);
  {
    std::lock_guard<std::mutex> length_lock(ops_.length_mutex_);
    ops_.lengths_[{info->map_id, info->version}] = length;
  }
  *out.mutable_map() = ToProto(*info, length, uploaded);
  return RpcError{};
}

}  // namespace lanercnn::server
