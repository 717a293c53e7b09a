// Argoverse 2 map JSON importer: log_map_archive_*.json (`lane_segments`) -> LaneGraph.
//
// The archives are crops of a city map, so references to lane segments outside
// the file are normal; they are dropped and counted in one warning per file.
// Lane boundaries are kept; when a segment has no centerline (older sensor-log
// archives store only boundaries) it is derived from the two boundaries the way
// av2-api's compute_midpoint_line does.
#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "argoverse_geometry.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"

namespace lanercnn::mapdb {

namespace {

using nlohmann::json;

// The non-throwing parse says only that the input is malformed; a second,
// SAX-only pass over bad input recovers nlohmann's message with its position.
class ParseErrorRecorder final : public nlohmann::json_sax<json> {
 public:
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return true; }
  bool key(string_t&) override { return true; }
  bool end_object() override { return true; }
  bool start_array(std::size_t) override { return true; }
  bool end_array() override { return true; }
  bool parse_error(std::size_t position, const std::string&,
                   const nlohmann::detail::exception& ex) override {
    position_ = position;
    message_ = ex.what();
    // Drop the "[json.exception.parse_error.101] " tag: users want the reason.
    if (const size_t close = message_.find("] "); message_.starts_with("[") &&
                                                  close != std::string::npos) {
      message_.erase(0, close + 2);
    }
    return false;
  }
  size_t position() const { return position_; }
  const std::string& message() const { return message_; }

 private:
  size_t position_ = 0;
  std::string message_ = "malformed JSON";
};

absl::Status MalformedJson(std::string_view bytes, std::string_view file_name) {
  ParseErrorRecorder recorder;
  json::sax_parse(bytes.begin(), bytes.end(), &recorder);
  // nlohmann reports one past the end for input that stops mid-token.
  const size_t offset = std::min(recorder.position(), bytes.size());
  return absl::InvalidArgumentError(
      absl::StrFormat("%s: malformed JSON at byte %d (line %d): %s", file_name, offset,
                      LineOfOffset(bytes, offset), recorder.message()));
}

// Python's json module writes NaN/Infinity as bare tokens, which JSON forbids.
// Replacing them with null lets the importer name the lane segment and field
// that holds one instead of reporting only a byte offset.
std::optional<std::string> ReplaceNonFiniteTokens(std::string_view bytes) {
  std::string out;
  out.reserve(bytes.size());
  bool in_string = false;
  bool replaced = false;
  for (size_t i = 0; i < bytes.size(); ++i) {
    const char c = bytes[i];
    if (in_string) {
      out.push_back(c);
      if (c == '\\' && i + 1 < bytes.size()) {
        out.push_back(bytes[++i]);
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') in_string = true;
    const std::string_view rest = bytes.substr(i);
    size_t token = 0;
    if (rest.starts_with("NaN")) token = 3;
    else if (rest.starts_with("-Infinity")) token = 9;
    else if (rest.starts_with("Infinity")) token = 8;
    if (token > 0) {
      out += "null";
      i += token - 1;
      replaced = true;
      continue;
    }
    out.push_back(c);
  }
  if (!replaced) return std::nullopt;
  return out;
}

struct RawSegment {
  std::string id;
  Lane lane;
  std::vector<std::string> successors;
  std::vector<std::string> predecessors;
  std::optional<std::string> left;
  std::optional<std::string> right;
};

class SegmentReader {
 public:
  SegmentReader(std::string_view file_name, bool had_non_finite_tokens)
      : file_name_(file_name), had_non_finite_tokens_(had_non_finite_tokens) {}

  absl::Status Read(const std::string& id, const json& value, RawSegment& out) {
    id_ = id;
    out.id = id;
    out.lane.source_id = id;
    if (!value.is_object()) return Error("", "is not an object");

    if (auto s = ReadOptionalPolyline(value, "left_lane_boundary", out.lane.left_boundary); !s.ok())
      return s;
    if (auto s = ReadOptionalPolyline(value, "right_lane_boundary", out.lane.right_boundary);
        !s.ok())
      return s;
    if (const auto it = value.find("centerline"); it != value.end() && !it->is_null()) {
      if (auto s = ReadPolyline(*it, "centerline", out.lane.centerline); !s.ok()) return s;
    } else if (out.lane.left_boundary.size() >= 2 && out.lane.right_boundary.size() >= 2) {
      out.lane.centerline = CenterlineFromBounds(out.lane.left_boundary, out.lane.right_boundary);
    } else {
      return Error("centerline",
                   "is missing and cannot be derived (needs left_lane_boundary and "
                   "right_lane_boundary with at least 2 points each)");
    }
    if (out.lane.centerline.size() < 2 || PolylineLength(out.lane.centerline) <= 0.0) {
      return Error("centerline", absl::StrFormat("has zero length (%d points)",
                                                 out.lane.centerline.size()));
    }

    if (const auto it = value.find("is_intersection"); it != value.end() && !it->is_null()) {
      if (!it->is_boolean()) return Error("is_intersection", "is not a boolean");
      out.lane.attributes.is_intersection = it->get<bool>();
    }
    if (const auto it = value.find("lane_type"); it != value.end() && !it->is_null()) {
      if (!it->is_string()) return Error("lane_type", "is not a string");
      const std::string& type = it->get_ref<const std::string&>();
      if (type == "VEHICLE") out.lane.attributes.lane_type = LaneType::kVehicle;
      else if (type == "BUS") out.lane.attributes.lane_type = LaneType::kBus;
      else if (type == "BIKE") out.lane.attributes.lane_type = LaneType::kBike;
      else ++unknown_lane_types_;
    }
    out.lane.attributes.turn = argoverse::InferTurn(out.lane.centerline);
    out.lane.attributes.traffic_control = TrafficControl::kUnknown;

    if (auto s = ReadIdList(value, "successors", out.successors); !s.ok()) return s;
    if (auto s = ReadIdList(value, "predecessors", out.predecessors); !s.ok()) return s;
    if (auto s = ReadOptionalId(value, "left_neighbor_id", out.left); !s.ok()) return s;
    if (auto s = ReadOptionalId(value, "right_neighbor_id", out.right); !s.ok()) return s;
    return absl::OkStatus();
  }

  int unknown_lane_types() const { return unknown_lane_types_; }

 private:
  absl::Status Error(std::string_view field, std::string_view what) const {
    return absl::InvalidArgumentError(absl::StrFormat("%s: lane segment %s: %s%s%s", file_name_,
                                                      id_, field, field.empty() ? "" : " ", what));
  }

  absl::Status ReadCoordinate(const json& point, const char* axis, const std::string& field,
                              bool required, double& out) const {
    const auto it = point.find(axis);
    const std::string name = absl::StrFormat("%s.%s", field, axis);
    if (it == point.end()) {
      if (!required) return absl::OkStatus();
      return Error(name, "is missing");
    }
    if (it->is_null() && had_non_finite_tokens_) return Error(name, "is NaN or infinite");
    if (!it->is_number()) return Error(name, "is not a number");
    out = it->get<double>();
    if (!std::isfinite(out)) return Error(name, "is NaN or infinite");
    return absl::OkStatus();
  }

  absl::Status ReadPolyline(const json& value, const std::string& field, Polyline& out) const {
    if (!value.is_array()) return Error(field, "is not an array of points");
    out.clear();
    out.reserve(value.size());
    for (size_t i = 0; i < value.size(); ++i) {
      const json& p = value[i];
      const std::string name = absl::StrFormat("%s[%d]", field, i);
      if (!p.is_object()) return Error(name, "is not an {x, y, z} object");
      Point2 q;
      double z = 0.0;
      if (auto s = ReadCoordinate(p, "x", name, true, q.x); !s.ok()) return s;
      if (auto s = ReadCoordinate(p, "y", name, true, q.y); !s.ok()) return s;
      if (auto s = ReadCoordinate(p, "z", name, false, z); !s.ok()) return s;
      out.push_back(q);
    }
    return absl::OkStatus();
  }

  absl::Status ReadOptionalPolyline(const json& value, const std::string& field,
                                    Polyline& out) const {
    const auto it = value.find(field);
    if (it == value.end() || it->is_null()) return absl::OkStatus();
    return ReadPolyline(*it, field, out);
  }

  // AV2 writes ids as integers; strings are accepted too since the object keys are strings.
  absl::Status IdToString(const json& v, const std::string& field, std::string& out) const {
    if (v.is_number_unsigned()) out = std::to_string(v.get<uint64_t>());
    else if (v.is_number_integer()) out = std::to_string(v.get<int64_t>());
    else if (v.is_string()) out = v.get<std::string>();
    else return Error(field, "is not a lane segment id (integer or string)");
    return absl::OkStatus();
  }

  absl::Status ReadIdList(const json& value, const char* field,
                          std::vector<std::string>& out) const {
    const auto it = value.find(field);
    if (it == value.end() || it->is_null()) return absl::OkStatus();
    if (!it->is_array()) return Error(field, "is not an array of lane segment ids");
    for (size_t i = 0; i < it->size(); ++i) {
      std::string id;
      if (auto s = IdToString((*it)[i], absl::StrFormat("%s[%d]", field, i), id); !s.ok()) return s;
      out.push_back(std::move(id));
    }
    return absl::OkStatus();
  }

  absl::Status ReadOptionalId(const json& value, const char* field,
                              std::optional<std::string>& out) const {
    const auto it = value.find(field);
    if (it == value.end() || it->is_null()) return absl::OkStatus();
    std::string id;
    if (auto s = IdToString(*it, field, id); !s.ok()) return s;
    out = std::move(id);
    return absl::OkStatus();
  }

  std::string_view file_name_;
  bool had_non_finite_tokens_;
  std::string id_;
  int unknown_lane_types_ = 0;
};

// "log_map_archive_<log>____PIT_city_57819.json" -> "PIT (map PIT_city_57819)".
std::string CityFromFileName(std::string_view file_name) {
  const std::string_view base = argoverse::BaseName(file_name);
  const size_t marker = base.find("____");
  if (marker == std::string_view::npos) return "";
  std::string_view rest = base.substr(marker + 4);
  if (const size_t dot = rest.find('.'); dot != std::string_view::npos) rest = rest.substr(0, dot);
  const size_t city_end = rest.find("_city_");
  if (city_end == std::string_view::npos || city_end == 0) return "";
  return absl::StrFormat("%s (map %s)", rest.substr(0, city_end), rest);
}

absl::StatusOr<LaneGraph> ImportParsed(const json& root, std::string_view bytes,
                                       std::string_view file_name, bool had_non_finite_tokens) {
  if (!root.is_object()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: top level is not a JSON object (not an Argoverse 2 map)", file_name));
  }
  const auto segments_it = root.find("lane_segments");
  if (segments_it == root.end()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: JSON has no \"lane_segments\" key (not an Argoverse 2 map)", file_name));
  }
  if (!segments_it->is_object()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: \"lane_segments\" is not an object of id -> lane segment", file_name));
  }
  if (segments_it->empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: \"lane_segments\" is empty", file_name));
  }

  // nlohmann::json keeps object keys sorted, so lanes come out in id order.
  SegmentReader reader(file_name, had_non_finite_tokens);
  std::vector<RawSegment> raw;
  raw.reserve(segments_it->size());
  std::map<std::string, int32_t> index;
  for (const auto& [id, value] : segments_it->items()) {
    RawSegment segment;
    if (auto s = reader.Read(id, value, segment); !s.ok()) return s;
    index.emplace(id, static_cast<int32_t>(raw.size()));
    raw.push_back(std::move(segment));
  }
  if (had_non_finite_tokens) {
    // NaN/Infinity sat somewhere the lanes do not use; the file is still not JSON.
    return MalformedJson(bytes, file_name);
  }

  LaneGraph graph;
  graph.frame.kind = "local";
  const std::string city = CityFromFileName(file_name);
  graph.frame.description = city.empty() ? "Argoverse 2 city frame"
                                         : absl::StrFormat("Argoverse 2 city frame %s", city);

  int dangling = 0;
  auto lookup = [&](const std::string& id) -> std::optional<int32_t> {
    const auto it = index.find(id);
    if (it == index.end()) {
      ++dangling;
      return std::nullopt;
    }
    return it->second;
  };
  std::set<std::tuple<int32_t, int, int32_t>> seen;
  auto add = [&](int32_t from, int32_t to, LaneRelationType type, bool same_direction) {
    if (seen.emplace(from, static_cast<int>(type), to).second) {
      graph.relations.push_back({from, to, type, same_direction, /*inferred=*/false});
    }
  };
  for (int32_t i = 0; i < static_cast<int32_t>(raw.size()); ++i) {
    const RawSegment& s = raw[i];
    for (const std::string& id : s.successors) {
      if (auto j = lookup(id)) add(i, *j, LaneRelationType::kSuccessor, true);
    }
    for (const std::string& id : s.predecessors) {
      if (auto j = lookup(id)) add(*j, i, LaneRelationType::kSuccessor, true);
    }
    // AV2's docs call neighbours same-direction, but the archives also list the
    // lane across the centre line (a third to a half of all neighbour links), so
    // the direction is measured rather than assumed.
    for (const auto& [neighbour, type] : {std::pair{&s.left, LaneRelationType::kLeft},
                                          std::pair{&s.right, LaneRelationType::kRight}}) {
      if (!neighbour->has_value()) continue;
      if (auto j = lookup(**neighbour)) {
        add(i, *j, type, argoverse::SameDirection(s.lane.centerline, raw[*j].lane.centerline));
      }
    }
  }
  std::sort(graph.relations.begin(), graph.relations.end(),
            [](const LaneRelation& a, const LaneRelation& b) {
              return std::tie(a.from, a.type, a.to) < std::tie(b.from, b.type, b.to);
            });

  graph.lanes.reserve(raw.size());
  for (RawSegment& s : raw) graph.lanes.push_back(std::move(s.lane));
  if (dangling > 0) {
    graph.warnings.push_back(absl::StrFormat(
        "%s: %d references to lane segments outside the file were dropped",
        argoverse::BaseName(file_name), dangling));
  }
  if (reader.unknown_lane_types() > 0) {
    graph.warnings.push_back(absl::StrFormat(
        "%s: %d lane segments have a lane_type other than VEHICLE, BUS or BIKE (imported as "
        "unknown)",
        argoverse::BaseName(file_name), reader.unknown_lane_types()));
  }
  return graph;
}

}  // namespace

absl::StatusOr<LaneGraph> ImportArgoverse2Json(std::string_view bytes, std::string_view file_name,
                                               const ImportOptions& /*options*/) {
  if (bytes.find_first_not_of(" \t\r\n") == std::string_view::npos) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: the file is empty", file_name));
  }
  try {
    json root = json::parse(bytes.begin(), bytes.end(), nullptr, /*allow_exceptions=*/false);
    if (!root.is_discarded()) return ImportParsed(root, bytes, file_name, false);
    if (std::optional<std::string> patched = ReplaceNonFiniteTokens(bytes)) {
      root = json::parse(patched->begin(), patched->end(), nullptr, false);
      if (!root.is_discarded()) return ImportParsed(root, bytes, file_name, true);
    }
    return MalformedJson(bytes, file_name);
  } catch (const std::exception& e) {
    // Not expected (every access is type-checked); kept so nothing escapes.
    return absl::InternalError(absl::StrFormat("%s: unexpected error reading Argoverse 2 JSON: %s",
                                               file_name, e.what()));
  }
}

}  // namespace lanercnn::mapdb
