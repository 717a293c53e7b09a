// CommonRoad XML importer: the lanelet network of a CommonRoad scenario file
// (schemas 2018b and 2020a) -> LaneGraph.
//
// Only top-level <lanelet> elements become lanes; <trafficSign>,
// <trafficLight>, <intersection> and <location> feed attributes and the frame.
// Scenario files are mostly obstacles: pugixml still builds their DOM (it is
// fast enough), but nothing below <dynamicObstacle>/<obstacle> is visited.
#include <pugixml.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <exception>
#include <numbers>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_format.h"
#include "lanercnn/base/numbers.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::mapdb {
namespace {

bool Is(const pugi::xml_node& n, const char* name) { return std::strcmp(n.name(), name) == 0; }



// Sign IDs as CommonRoad writes them per country (German StVO numbers, US
// MUTCD codes, Spanish R-codes) plus the enum names some converters emit.
// Speeds in <additionalValue> are SI (m/s) in every CommonRoad file.
bool IsMaxSpeedSign(std::string_view id) {
  return id == "274" || id == "274.1" || id == "R2-1" || id == "R301" || id == "MAX_SPEED";
}
bool IsStopSign(std::string_view id) {
  return id == "206" || id == "R1-1" || id == "R2" || id == "STOP";
}
bool IsYieldSign(std::string_view id) {
  return id == "205" || id == "R1-2" || id == "R1" || id == "YIELD";
}

struct SignInfo {
  std::optional<double> max_speed_mps;
  bool stop = false;
  bool yield = false;
};

// Bits for the intersection successor lists a lanelet appears in.
constexpr int kTurnLeftBit = 1;
constexpr int kTurnRightBit = 2;
constexpr int kTurnStraightBit = 4;

// Net heading change along a polyline, in degrees (left positive). The line
// is walked in ~1 m chords so near-duplicate vertices (common where bounds
// were merged) cannot flip a chord by 180 degrees and wreck the sum.
double HeadingChangeDeg(const Polyline& line) {
  const double length = PolylineLength(line);
  if (line.size() < 2 || length <= 0.0) return 0.0;
  // Clamped as a double: a huge length would not fit an int.
  const int chords = static_cast<int>(std::clamp(std::ceil(length), 4.0, 400.0));
  const double step = length / chords;
  std::vector<Point2> samples;
  samples.reserve(chords + 1);
  samples.push_back(line.front());
  double travelled = 0.0;  // Arc length at line[i - 1].
  double next = step;
  for (size_t i = 1; i < line.size() && static_cast<int>(samples.size()) < chords; ++i) {
    const double seg = std::hypot(line[i].x - line[i - 1].x, line[i].y - line[i - 1].y);
    while (seg > 0.0 && next <= travelled + seg && static_cast<int>(samples.size()) < chords) {
      const double a = (next - travelled) / seg;
      samples.push_back({line[i - 1].x + a * (line[i].x - line[i - 1].x),
                         line[i - 1].y + a * (line[i].y - line[i - 1].y)});
      next += step;
    }
    travelled += seg;
  }
  samples.push_back(line.back());
  double total = 0.0;
  std::optional<double> prev;
  for (size_t i = 1; i < samples.size(); ++i) {
    const double dx = samples[i].x - samples[i - 1].x;
    const double dy = samples[i].y - samples[i - 1].y;
    if (std::hypot(dx, dy) < 1e-6) continue;
    const double h = std::atan2(dy, dx);
    if (prev) {
      double d = h - *prev;
      while (d > std::numbers::pi) d -= 2 * std::numbers::pi;
      while (d <= -std::numbers::pi) d += 2 * std::numbers::pi;
      total += d;
    }
    prev = h;
  }
  return total * 180.0 / std::numbers::pi;
}

TurnDirection TurnFromGeometry(const Polyline& centerline) {
  const double deg = HeadingChangeDeg(centerline);
  if (deg > 30.0) return TurnDirection::kLeft;
  if (deg < -30.0) return TurnDirection::kRight;
  return TurnDirection::kStraight;
}

struct RawLanelet {
  pugi::xml_node node;
  std::string id;
  bool skipped = false;
  int32_t lane_index = -1;
};

class CommonRoadReader {
 public:
  CommonRoadReader(std::string_view bytes, std::string_view file_name)
      : bytes_(bytes), file_(file_name) {}

  absl::StatusOr<LaneGraph> Run();

 private:
  // "file:LINE" for a node; pugixml keeps byte offsets into its copy of the
  // buffer, which equals `bytes_` because no end-of-line conversion is asked.
  std::string At(const pugi::xml_node& node) const {
    const ptrdiff_t offset = node.offset_debug();
    if (offset < 0) return std::string(file_);
    return absl::StrFormat("%s:%d", file_, LineOfOffset(bytes_, static_cast<size_t>(offset)));
  }
  absl::Status Error(const pugi::xml_node& node, const std::string& what) const {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s", At(node), what));
  }
  void Warn(const std::string& what) { graph_.warnings.push_back(absl::StrFormat("%s: %s", file_, what)); }

  absl::Status CollectTopLevel(const pugi::xml_node& root);
  absl::Status ReadLocation(const pugi::xml_node& location);
  void ReadTrafficSign(const pugi::xml_node& sign);
  void ReadIntersection(const pugi::xml_node& intersection);
  absl::StatusOr<Polyline> ReadBound(const RawLanelet& raw, const char* which);
  absl::Status ReadLanelet(RawLanelet& raw);
  absl::Status ReadRelations(const RawLanelet& raw);

  std::string_view bytes_;
  std::string_view file_;
  LaneGraph graph_;
  std::vector<RawLanelet> lanelets_;
  std::unordered_map<std::string, size_t> lanelet_by_id_;
  std::unordered_map<std::string, SignInfo> signs_;
  std::unordered_set<std::string> lights_;
  std::unordered_map<std::string, int> turn_bits_;  // Lanelet id -> kTurn*Bit.
  std::set<std::tuple<int32_t, int32_t, int>> relation_keys_;
  int dropped_relations_ = 0;
};

absl::Status CommonRoadReader::CollectTopLevel(const pugi::xml_node& root) {
  for (pugi::xml_node n = root.first_child(); n; n = n.next_sibling()) {
    if (n.type() != pugi::node_element) continue;
    if (Is(n, "lanelet")) {
      RawLanelet raw;
      raw.node = n;
      raw.id = n.attribute("id").value();
      if (raw.id.empty()) return Error(n, "<lanelet> without an id attribute");
      if (!lanelet_by_id_.emplace(raw.id, lanelets_.size()).second) {
        return Error(n, absl::StrFormat("lanelet %s: duplicate lanelet id", raw.id));
      }
      lanelets_.push_back(std::move(raw));
    } else if (Is(n, "trafficSign")) {
      ReadTrafficSign(n);
    } else if (Is(n, "trafficLight")) {
      lights_.insert(n.attribute("id").value());
    } else if (Is(n, "intersection")) {
      ReadIntersection(n);
    } else if (Is(n, "location")) {
      if (auto s = ReadLocation(n); !s.ok()) return s;
    }
  }
  return absl::OkStatus();
}

absl::Status CommonRoadReader::ReadLocation(const pugi::xml_node& location) {
  const pugi::xml_node lat_node = location.child("gpsLatitude");
  const pugi::xml_node lon_node = location.child("gpsLongitude");
  if (!lat_node || !lon_node) return absl::OkStatus();
  const auto lat = base::ParseFiniteDouble(lat_node.child_value());
  const auto lon = base::ParseFiniteDouble(lon_node.child_value());
  if (!lat || !lon) {
    Warn("location: gpsLatitude/gpsLongitude are not numbers; ignored");
    return absl::OkStatus();
  }
  // CommonRoad writes 0/0 or 999/999 when the location is unknown.
  if ((*lat == 0.0 && *lon == 0.0) || *lat == 999.0 || *lon == 999.0) return absl::OkStatus();
  if (std::abs(*lat) > 90.0 || std::abs(*lon) > 180.0) {
    Warn(absl::StrFormat("location: gps (%g, %g) is out of range; ignored", *lat, *lon));
    return absl::OkStatus();
  }
  graph_.frame.origin_lat = *lat;
  graph_.frame.origin_lon = *lon;
  return absl::OkStatus();
}

void CommonRoadReader::ReadTrafficSign(const pugi::xml_node& sign) {
  const std::string id = sign.attribute("id").value();
  SignInfo info;
  for (pugi::xml_node el = sign.child("trafficSignElement"); el;
       el = el.next_sibling("trafficSignElement")) {
    const std::string_view sign_id = base::TrimWhitespace(el.child_value("trafficSignID"));
    if (IsMaxSpeedSign(sign_id)) {
      const pugi::xml_node value = el.child("additionalValue");
      const auto speed = base::ParseFiniteDouble(value.child_value());
      if (!speed || *speed <= 0.0) {
        Warn(absl::StrFormat("trafficSign %s: max-speed sign %s has no usable additionalValue",
                             id, sign_id));
        continue;
      }
      info.max_speed_mps = info.max_speed_mps ? std::min(*info.max_speed_mps, *speed) : *speed;
    } else if (IsStopSign(sign_id)) {
      info.stop = true;
    } else if (IsYieldSign(sign_id)) {
      info.yield = true;
    }
  }
  signs_[id] = info;
}

void CommonRoadReader::ReadIntersection(const pugi::xml_node& intersection) {
  for (pugi::xml_node incoming = intersection.child("incoming"); incoming;
       incoming = incoming.next_sibling("incoming")) {
    for (pugi::xml_node e = incoming.first_child(); e; e = e.next_sibling()) {
      int bit = 0;
      if (Is(e, "successorsLeft")) bit = kTurnLeftBit;
      else if (Is(e, "successorsRight")) bit = kTurnRightBit;
      else if (Is(e, "successorsStraight")) bit = kTurnStraightBit;
      else continue;
      turn_bits_[e.attribute("ref").value()] |= bit;
    }
  }
}

absl::StatusOr<Polyline> CommonRoadReader::ReadBound(const RawLanelet& raw, const char* which) {
  const pugi::xml_node bound = raw.node.child(which);
  if (!bound) return Error(raw.node, absl::StrFormat("lanelet %s: missing <%s>", raw.id, which));
  Polyline line;
  int index = 0;
  for (pugi::xml_node p = bound.child("point"); p; p = p.next_sibling("point"), ++index) {
    Point2 pt;
    for (const auto& [axis, target] : {std::pair<const char*, double*>{"x", &pt.x}, {"y", &pt.y}}) {
      const pugi::xml_node c = p.child(axis);
      if (!c) {
        return Error(p, absl::StrFormat("lanelet %s: %s point %d: missing <%s>", raw.id, which,
                                        index, axis));
      }
      const auto v = base::ParseFiniteDouble(c.child_value());
      if (!v) {
        return Error(p, absl::StrFormat("lanelet %s: %s point %d: %s '%s' is not a finite number",
                                        raw.id, which, index, axis, base::TrimWhitespace(c.child_value())));
      }
      *target = *v;
    }
    line.push_back(pt);
  }
  if (line.size() < 2) {
    return Error(bound, absl::StrFormat("lanelet %s: %s has %d point(s), need at least 2", raw.id,
                                        which, line.size()));
  }
  return line;
}

absl::Status CommonRoadReader::ReadLanelet(RawLanelet& raw) {
  LaneAttributes attrs;
  attrs.lane_type = LaneType::kVehicle;  // 2018b has no laneletType: lanelets are roads.
  bool bike = false, bus = false, highway = false, intersection_type = false;
  std::string_view pedestrian_type;
  std::optional<double> speed;
  bool light = false, stop = false, yield = false, stop_line = false;

  auto note_sign = [&](const pugi::xml_node& ref_node) {
    const std::string ref = ref_node.attribute("ref").value();
    const auto it = signs_.find(ref);
    if (it == signs_.end()) {
      Warn(absl::StrFormat("lanelet %s: trafficSignRef %s names no trafficSign; ignored", raw.id,
                           ref));
      return;
    }
    if (it->second.max_speed_mps) {
      speed = speed ? std::min(*speed, *it->second.max_speed_mps) : *it->second.max_speed_mps;
    }
    stop = stop || it->second.stop;
    yield = yield || it->second.yield;
  };
  auto note_light = [&](const pugi::xml_node& ref_node) {
    const std::string ref = ref_node.attribute("ref").value();
    if (!lights_.contains(ref)) {
      Warn(absl::StrFormat("lanelet %s: trafficLightRef %s names no trafficLight", raw.id, ref));
    }
    light = true;  // The reference says the lane is signalised even if the light is missing.
  };

  for (pugi::xml_node e = raw.node.first_child(); e; e = e.next_sibling()) {
    if (Is(e, "laneletType")) {
      const std::string_view t = base::TrimWhitespace(e.child_value());
      if (t == "crosswalk" || t == "sidewalk" || t == "walkway") pedestrian_type = t;
      else if (t == "bicycleLane") bike = true;
      else if (t == "busLane") bus = true;
      else if (t == "highway" || t == "interstate") highway = true;
      else if (t == "intersection") intersection_type = true;
    } else if (Is(e, "speedLimit")) {  // 2018b, m/s.
      const auto v = base::ParseFiniteDouble(e.child_value());
      if (!v || *v <= 0.0) {
        Warn(absl::StrFormat("lanelet %s: speedLimit '%s' is not a positive number; ignored",
                             raw.id, base::TrimWhitespace(e.child_value())));
      } else {
        speed = speed ? std::min(*speed, *v) : *v;
      }
    } else if (Is(e, "trafficSignRef")) {
      note_sign(e);
    } else if (Is(e, "trafficLightRef")) {
      note_light(e);
    } else if (Is(e, "stopLine")) {
      stop_line = true;
      for (pugi::xml_node r = e.child("trafficLightRef"); r; r = r.next_sibling("trafficLightRef")) {
        note_light(r);
      }
      for (pugi::xml_node r = e.child("trafficSignRef"); r; r = r.next_sibling("trafficSignRef")) {
        note_sign(r);
      }
    }
  }
  if (!pedestrian_type.empty()) {
    raw.skipped = true;
    Warn(absl::StrFormat("lanelet %s: skipped (laneletType %s is not a vehicle lane)", raw.id,
                         pedestrian_type));
    return absl::OkStatus();
  }
  if (bike) attrs.lane_type = LaneType::kBike;
  else if (bus) attrs.lane_type = LaneType::kBus;
  else if (highway) attrs.lane_type = LaneType::kHighway;
  attrs.speed_limit_mps = speed;
  if (light) attrs.traffic_control = TrafficControl::kTrafficLight;
  else if (stop || stop_line) attrs.traffic_control = TrafficControl::kStopSign;
  else if (yield) attrs.traffic_control = TrafficControl::kYield;
  else attrs.traffic_control = TrafficControl::kNone;

  auto left = ReadBound(raw, "leftBound");
  if (!left.ok()) return left.status();
  auto right = ReadBound(raw, "rightBound");
  if (!right.ok()) return right.status();

  Lane lane;
  lane.source_id = raw.id;
  lane.centerline = RemoveDuplicatePoints(CenterlineFromBounds(*left, *right));
  if (lane.centerline.size() < 2) {
    return Error(raw.node, absl::StrFormat("lanelet %s: bounds give a zero-length centreline",
                                           raw.id));
  }
  lane.left_boundary = *std::move(left);
  lane.right_boundary = *std::move(right);

  const auto bits_it = turn_bits_.find(raw.id);
  const int bits = bits_it == turn_bits_.end() ? 0 : bits_it->second;
  attrs.is_intersection = intersection_type || bits != 0;
  // A lanelet listed under one turn list takes it; one listed under several
  // (SinD lists some connectors as both right and left) falls back to geometry.
  if (bits == kTurnLeftBit) attrs.turn = TurnDirection::kLeft;
  else if (bits == kTurnRightBit) attrs.turn = TurnDirection::kRight;
  else if (bits == kTurnStraightBit) attrs.turn = TurnDirection::kStraight;
  else attrs.turn = TurnFromGeometry(lane.centerline);
  lane.attributes = attrs;

  raw.lane_index = static_cast<int32_t>(graph_.lanes.size());
  graph_.lanes.push_back(std::move(lane));
  return absl::OkStatus();
}

absl::Status CommonRoadReader::ReadRelations(const RawLanelet& raw) {
  for (pugi::xml_node e = raw.node.first_child(); e; e = e.next_sibling()) {
    const bool pred = Is(e, "predecessor");
    const bool succ = Is(e, "successor");
    const bool left = Is(e, "adjacentLeft");
    const bool right = Is(e, "adjacentRight");
    if (!pred && !succ && !left && !right) continue;
    const pugi::xml_attribute ref_attr = e.attribute("ref");
    const std::string ref = ref_attr.value();
    if (ref.empty()) {
      return Error(e, absl::StrFormat("lanelet %s: <%s> without a ref", raw.id, e.name()));
    }
    const auto it = lanelet_by_id_.find(ref);
    if (it == lanelet_by_id_.end()) {
      return Error(e, absl::StrFormat(
                          "lanelet %s: %s ref %s names no lanelet in the file (dangling reference)",
                          raw.id, e.name(), ref));
    }
    const RawLanelet& other = lanelets_[it->second];
    if (other.skipped) {
      ++dropped_relations_;
      continue;
    }
    if (other.lane_index == raw.lane_index) {
      Warn(absl::StrFormat("lanelet %s: %s refers to the lanelet itself; ignored", raw.id,
                           e.name()));
      continue;
    }
    LaneRelation rel;
    if (pred || succ) {
      // "A succ B" and "B pred A" are the same edge A -> B; keep it once.
      rel.type = LaneRelationType::kSuccessor;
      rel.from = succ ? raw.lane_index : other.lane_index;
      rel.to = succ ? other.lane_index : raw.lane_index;
    } else {
      rel.type = left ? LaneRelationType::kLeft : LaneRelationType::kRight;
      rel.from = raw.lane_index;
      rel.to = other.lane_index;
      const std::string_view dir = e.attribute("drivingDir").value();
      if (dir == "opposite") {
        rel.same_direction = false;
      } else if (dir != "same") {
        Warn(absl::StrFormat("lanelet %s: %s ref %s has drivingDir '%s'; assuming same", raw.id,
                             e.name(), ref, dir));
      }
    }
    if (relation_keys_.emplace(rel.from, rel.to, static_cast<int>(rel.type)).second) {
      graph_.relations.push_back(rel);
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<LaneGraph> CommonRoadReader::Run() {
  if (base::TrimWhitespace(bytes_).empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: the file is empty", file_));
  }
  pugi::xml_document doc;
  // No parse_eol (keeps node offsets equal to file offsets for line numbers)
  // and no whitespace PCDATA (the default): the DOM stays as small as it can.
  constexpr unsigned kParseOptions = pugi::parse_cdata | pugi::parse_escapes;
  const pugi::xml_parse_result result =
      doc.load_buffer(bytes_.data(), bytes_.size(), kParseOptions, pugi::encoding_utf8);
  if (!result) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s:%d: XML parse error: %s", file_,
                        LineOfOffset(bytes_, static_cast<size_t>(std::max<ptrdiff_t>(0, result.offset))),
                        result.description()));
  }
  const pugi::xml_node root = doc.document_element();
  if (!Is(root, "commonRoad")) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: root element is <%s>, expected <commonRoad> (not a CommonRoad scenario)", file_,
        root.name()));
  }
  std::string version = root.attribute("commonRoadVersion").value();
  if (version.empty()) {
    Warn("commonRoad: no commonRoadVersion attribute; reading as 2020a");
    version = "(version unknown)";
  } else if (version != "2018b" && version != "2020a") {
    Warn(absl::StrFormat("commonRoad: commonRoadVersion %s is not 2018b or 2020a; reading it "
                         "like 2020a",
                         version));
  }
  std::string benchmark = root.attribute("benchmarkID").value();
  if (benchmark.empty()) benchmark = FileStem(file_);

  if (auto s = CollectTopLevel(root); !s.ok()) return s;
  if (lanelets_.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: no <lanelet> elements", file_));
  }
  for (RawLanelet& raw : lanelets_) {
    if (auto s = ReadLanelet(raw); !s.ok()) return s;
  }
  for (const RawLanelet& raw : lanelets_) {
    if (raw.skipped) continue;
    if (auto s = ReadRelations(raw); !s.ok()) return s;
  }
  if (dropped_relations_ > 0) {
    Warn(absl::StrFormat("%d relation(s) to skipped pedestrian lanelets dropped",
                         dropped_relations_));
  }
  std::vector<std::string> unknown_turn_refs;
  for (const auto& [id, bits] : turn_bits_) {
    if (!lanelet_by_id_.contains(id)) unknown_turn_refs.push_back(id);
  }
  std::sort(unknown_turn_refs.begin(), unknown_turn_refs.end());  // Stable warning order.
  for (const std::string& id : unknown_turn_refs) {
    Warn(absl::StrFormat("intersection: successor ref %s names no lanelet; ignored", id));
  }

  graph_.frame.kind = "local";
  graph_.frame.description =
      absl::StrFormat("CommonRoad %s %s, local metric frame", version, benchmark);
  if (graph_.frame.origin_lat) {
    graph_.frame.description += absl::StrFormat(" (location gps %.6f, %.6f)",
                                                *graph_.frame.origin_lat,
                                                *graph_.frame.origin_lon);
  }
  return std::move(graph_);
}

}  // namespace

absl::StatusOr<LaneGraph> ImportCommonRoad(std::string_view bytes, std::string_view file_name,
                                           const ImportOptions& /*options*/) {
  // pugixml reports errors by value; only an allocation failure (a huge or
  // hostile file) could throw, and the importer contract forbids that escaping.
  try {
    CommonRoadReader reader(bytes, file_name);
    return reader.Run();
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrFormat("%s: CommonRoad import failed: %s", file_name,
                                               e.what()));
  }
}

}  // namespace lanercnn::mapdb
