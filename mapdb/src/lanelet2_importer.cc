// Lanelet2 OSM importer: lanelet relations of an OSM XML file -> LaneGraph.
//
// What becomes what (docs/importers.md, "Lanelet2 OSM", is the user-facing
// version of this comment):
//  - Nodes are WGS84 lat/lon, projected to UTM (lanelet2_utm.h) in the frame
//    chosen by ImportOptions' rule; maps near (0, 0) are INTERACTION maps.
//    ImportOptions::projector picks Autoware's MGRS, LocalCartesian or
//    TransverseMercator instead (geo_projector.h, GeographicLib).
//  - Every relation tagged type=lanelet with a vehicle subtype becomes a Lane;
//    its left/right member ways are the bounds, oriented so that both run in
//    the driving direction with the left bound on the left.
//  - A lanelet tagged one_way=no is drivable both ways (Lanelet2's meaning);
//    it becomes two lanes, the second ("<id>:inverted") being Lanelet2's
//    inverted lanelet.
//  - Successors: A's end points (left, right) are B's start points, by node
//    id, else by coordinates within 1 cm (then the relation is `inferred`).
//  - Neighbours: two lanelets that use the same way as a bound.
#include <pugixml.hpp>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <tuple>
#include <unordered_map>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "geo_projector.h"
#include "lanelet2_utm.h"
#include "lanercnn/base/numbers.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"

namespace lanercnn::mapdb {
namespace {

// Lanelet ends closer than this join as successor/predecessor when their node
// ids differ (maps stitched from separately drawn pieces).
constexpr double kJoinToleranceM = 0.01;
// A lanelet whose centreline turns by more than this is a left/right turn.
constexpr double kTurnThresholdDeg = 30.0;

// ---- Small parsing helpers (no exceptions, no locale) ------------------------


std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return out;
}

std::optional<int64_t> ParseInt64(std::string_view s) {
  s = base::TrimWhitespace(s);
  int64_t value = 0;
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, value);
  if (s.empty() || ec != std::errc() || ptr != end) return std::nullopt;
  return value;
}


// "25mph", "30kmh", "50 km/h", "13.9 m/s", "50" (Lanelet2's default unit is
// km/h) -> metres per second.
std::optional<double> ParseSpeedMps(std::string_view text) {
  text = base::TrimWhitespace(text);
  size_t n = 0;
  while (n < text.size() && ((text[n] >= '0' && text[n] <= '9') || text[n] == '.')) ++n;
  const std::optional<double> number = base::ParseFiniteDouble(text.substr(0, n));
  if (!number || *number <= 0.0) return std::nullopt;
  std::string unit;
  for (char c : Lower(text.substr(n))) {
    if (c != ' ') unit.push_back(c);
  }
  if (unit.empty() || unit == "kmh" || unit == "km/h" || unit == "kph") return *number / 3.6;
  if (unit == "mph") return *number * 0.44704;
  if (unit == "mps" || unit == "m/s") return *number;
  return std::nullopt;
}

std::optional<bool> ParseBool(std::string_view s) {
  const std::string v = Lower(base::TrimWhitespace(s));
  if (v == "yes" || v == "true" || v == "1") return true;
  if (v == "no" || v == "false" || v == "0") return false;
  return std::nullopt;
}

std::string_view Attr(pugi::xml_node el, const char* name) { return el.attribute(name).value(); }

std::optional<std::string_view> Tag(pugi::xml_node el, std::string_view key) {
  for (pugi::xml_node t : el.children("tag")) {
    if (key == t.attribute("k").value()) return std::string_view(t.attribute("v").value());
  }
  return std::nullopt;
}

std::string_view TagOr(pugi::xml_node el, std::string_view key, std::string_view fallback) {
  return Tag(el, key).value_or(fallback);
}

// JOSM keeps deleted elements in the file with action="delete".
bool IsDeleted(pugi::xml_node el) { return Attr(el, "action") == "delete"; }

// ---- Parsed OSM ------------------------------------------------------------------

struct OsmNode {
  double lat = 0.0;
  double lon = 0.0;
  Point2 xy;
};

struct OsmWay {
  std::vector<int64_t> refs;
  pugi::xml_node el;
};

// One bound of a lanelet after orientation. `reversed` says whether it runs
// against the way's node order, which is what neighbour matching compares.
struct Bound {
  int64_t way_id = 0;
  bool reversed = false;
  std::vector<int64_t> ids;
  Polyline points;
  void Reverse() {
    reversed = !reversed;
    std::reverse(ids.begin(), ids.end());
    std::reverse(points.begin(), points.end());
  }
};

// A vehicle lanelet, or the inverted twin of a bidirectional one.
struct LaneletRecord {
  int64_t id = 0;
  pugi::xml_node el;
  bool inverted = false;
  Bound left;
  Bound right;
};

class Importer {
 public:
  Importer(std::string_view bytes, std::string_view file, const ImportOptions& options)
      : bytes_(bytes), file_(file), options_(options) {}

  absl::StatusOr<LaneGraph> Run();

 private:
  // "file:line" of an element, for errors.
  std::string Where(pugi::xml_node el) const {
    const ptrdiff_t offset = el.offset_debug();
    if (offset < 0) return std::string(file_);
    return absl::StrFormat("%s:%d", file_, LineOfOffset(bytes_, static_cast<size_t>(offset)));
  }
  void Warn(std::string message) { graph_.warnings.push_back(std::move(message)); }

  absl::Status ParseNodes(pugi::xml_node root);
  absl::Status ChooseFrameAndProject();
  absl::Status ProjectWithGeographicLib();
  absl::Status ParseWaysAndRelations(pugi::xml_node root);
  absl::Status CollectLanelets(pugi::xml_node root);
  absl::StatusOr<Bound> ResolveBound(pugi::xml_node lanelet, int64_t lanelet_id,
                                     std::string_view role);
  void BuildSuccessors();
  void BuildNeighbours();
  void InferIntersections();
  void ApplyRegulatoryElements(const LaneletRecord& record, LaneAttributes& attributes);

  std::string_view bytes_;
  std::string_view file_;
  const ImportOptions& options_;
  LaneGraph graph_;

  std::unordered_map<int64_t, OsmNode> nodes_;
  std::unordered_map<int64_t, OsmWay> ways_;
  std::unordered_map<int64_t, pugi::xml_node> relations_;
  // Lanelet id -> (regulatory element id, role) for every regulatory element
  // that lists the lanelet as a member (roles yield, right_of_way, ...).
  std::unordered_map<int64_t, std::vector<std::pair<int64_t, std::string>>> regelem_members_;
  std::vector<LaneletRecord> records_;      // One per Lane, same order.
  std::vector<std::optional<bool>> intersection_tag_;  // Per lane, from tags.
  std::set<int64_t> warned_regelems_;
};

absl::Status Importer::ParseNodes(pugi::xml_node root) {
  for (pugi::xml_node el : root.children("node")) {
    if (IsDeleted(el)) continue;
    const std::optional<int64_t> id = ParseInt64(Attr(el, "id"));
    if (!id) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: node has an invalid id '%s'", Where(el), Attr(el, "id")));
    }
    const std::optional<double> lat = base::ParseFiniteDouble(Attr(el, "lat"));
    if (!lat || *lat < -90.0 || *lat > 90.0) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: node %d: invalid lat '%s' (expected a number in [-90, 90])",
                          Where(el), *id, Attr(el, "lat")));
    }
    const std::optional<double> lon = base::ParseFiniteDouble(Attr(el, "lon"));
    if (!lon || *lon < -180.0 || *lon > 180.0) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: node %d: invalid lon '%s' (expected a number in [-180, 180])",
                          Where(el), *id, Attr(el, "lon")));
    }
    if (!nodes_.emplace(*id, OsmNode{*lat, *lon, {}}).second) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: node %d: duplicate node id", Where(el), *id));
    }
  }
  if (nodes_.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: the map has no nodes", file_));
  }
  return absl::OkStatus();
}

absl::Status Importer::ChooseFrameAndProject() {
  if (options_.origin_lat.has_value() != options_.origin_lon.has_value()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: give both origin_lat and origin_lon, or neither", file_));
  }
  if (options_.projector != Projector::kUtm) return ProjectWithGeographicLib();
  MapFrame& frame = graph_.frame;
  frame.kind = "utm";
  frame.vertical_datum = options_.vertical_datum;
  double origin_lat = 0.0;
  double origin_lon = 0.0;
  bool interaction = false;
  if (options_.origin_lat.has_value()) {
    origin_lat = *options_.origin_lat;
    origin_lon = *options_.origin_lon;
    if (!std::isfinite(origin_lat) || !std::isfinite(origin_lon) || std::abs(origin_lat) > 90.0 ||
        std::abs(origin_lon) > 180.0) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: origin lat %g lon %g is not a valid geodetic point", file_, origin_lat, origin_lon));
    }
  } else {
    // INTERACTION maps put the scene near (0, 0) and their tracks are in
    // UTM31(lat, lon) - UTM31(0, 0); any real-world map is far from there.
    interaction = std::all_of(nodes_.begin(), nodes_.end(), [](const auto& kv) {
      return std::abs(kv.second.lat) <= 1.0 && std::abs(kv.second.lon) <= 1.0;
    });
    if (!interaction) {
      double sum_lat = 0.0;
      double sum_lon = 0.0;
      for (const auto& [id, node] : nodes_) {
        sum_lat += node.lat;
        sum_lon += node.lon;
      }
      origin_lat = sum_lat / static_cast<double>(nodes_.size());
      origin_lon = sum_lon / static_cast<double>(nodes_.size());
    }
  }
  frame.utm_zone = interaction ? 31 : lanelet2::UtmZoneOfLongitude(origin_lon);
  frame.utm_north = interaction || origin_lat >= 0.0;
  auto projector = lanelet2::UtmProjector::Create(frame.utm_zone, frame.utm_north);
  if (!projector.ok()) return projector.status();
  auto origin = projector->Forward(origin_lat, origin_lon);
  if (!origin.ok()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: origin: %s", file_, origin.status().message()));
  }
  frame.origin_x = origin->x;
  frame.origin_y = origin->y;
  frame.origin_lat = origin_lat;
  frame.origin_lon = origin_lon;
  frame.proj_definition = projector->definition();
  const char* hemisphere = frame.utm_north ? "N" : "S";
  if (interaction) {
    frame.description = "INTERACTION LL2XYProjector(0,0): UTM zone 31N (WGS84) of lat/lon minus "
                        "UTM zone 31N of lat 0, lon 0";
  } else if (options_.origin_lat.has_value()) {
    frame.description = absl::StrFormat(
        "UTM zone %d%s (WGS84) minus the given origin lat %.9g, lon %.9g", frame.utm_zone,
        hemisphere, origin_lat, origin_lon);
  } else {
    frame.description = absl::StrFormat(
        "UTM zone %d%s (WGS84) minus the mean of the map's %d nodes, lat %.9g, lon %.9g",
        frame.utm_zone, hemisphere, nodes_.size(), origin_lat, origin_lon);
  }
  for (auto& [id, node] : nodes_) {
    auto xy = projector->Forward(node.lat, node.lon);
    if (!xy.ok()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: node %d: %s", file_, id, xy.status().message()));
    }
    node.xy = {xy->x - frame.origin_x, xy->y - frame.origin_y};
  }
  return absl::OkStatus();
}

// MGRS, LocalCartesian and TransverseMercator (Autoware's projectors), all
// through GeographicLib; UTM stays on PROJ above so existing maps are unchanged.
absl::Status Importer::ProjectWithGeographicLib() {
  std::string grid = options_.mgrs_grid;
  std::string grid_source;
  if (options_.projector == Projector::kMgrs && grid.empty()) {
    // No grid given: the square of the origin, else of the nodes' mean (as
    // Autoware's deprecated loader derives it from the map).
    double lat = 0.0;
    double lon = 0.0;
    if (options_.origin_lat.has_value()) {
      lat = *options_.origin_lat;
      lon = *options_.origin_lon;
      grid_source = "the given origin";
    } else {
      for (const auto& [id, node] : nodes_) {
        lat += node.lat;
        lon += node.lon;
      }
      lat /= static_cast<double>(nodes_.size());
      lon /= static_cast<double>(nodes_.size());
      grid_source = absl::StrFormat("the mean of the map's %d nodes", nodes_.size());
    }
    auto derived = geo::MgrsGridOf(lat, lon);
    if (!derived.ok()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: mgrs_grid: %s", file_, derived.status().message()));
    }
    grid = *derived;
  }
  auto frame = geo::MakeGeoFrame(options_.projector, options_.origin_lat, options_.origin_lon,
                                 options_.origin_alt, grid);
  if (!frame.ok()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: %s", file_, frame.status().message()));
  }
  if (!grid_source.empty()) frame->description += " (square of " + grid_source + ")";
  frame->vertical_datum = options_.vertical_datum;
  auto projector = geo::GeoProjector::Create(*frame);
  if (!projector.ok()) return projector.status();
  for (auto& [id, node] : nodes_) {
    auto xy = projector->Forward(node.lat, node.lon);
    if (!xy.ok()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: node %d: %s", file_, id, xy.status().message()));
    }
    node.xy = *xy;
  }
  graph_.frame = std::move(*frame);
  return absl::OkStatus();
}

absl::Status Importer::ParseWaysAndRelations(pugi::xml_node root) {
  for (pugi::xml_node el : root.children("way")) {
    if (IsDeleted(el)) continue;
    const std::optional<int64_t> id = ParseInt64(Attr(el, "id"));
    if (!id) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: way has an invalid id '%s'", Where(el), Attr(el, "id")));
    }
    OsmWay way;
    way.el = el;
    for (pugi::xml_node nd : el.children("nd")) {
      const std::optional<int64_t> ref = ParseInt64(Attr(nd, "ref"));
      if (!ref) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "%s: way %d: invalid node reference '%s'", Where(nd), *id, Attr(nd, "ref")));
      }
      way.refs.push_back(*ref);
    }
    if (!ways_.emplace(*id, std::move(way)).second) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: way %d: duplicate way id", Where(el), *id));
    }
  }
  for (pugi::xml_node el : root.children("relation")) {
    if (IsDeleted(el)) continue;
    const std::optional<int64_t> id = ParseInt64(Attr(el, "id"));
    if (!id) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: relation has an invalid id '%s'", Where(el), Attr(el, "id")));
    }
    if (!relations_.emplace(*id, el).second) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: relation %d: duplicate relation id", Where(el), *id));
    }
    if (TagOr(el, "type", "") != "regulatory_element") continue;
    for (pugi::xml_node m : el.children("member")) {
      if (Attr(m, "type") != "relation") continue;
      if (const auto ref = ParseInt64(Attr(m, "ref"))) {
        regelem_members_[*ref].emplace_back(*id, std::string(Attr(m, "role")));
      }
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Bound> Importer::ResolveBound(pugi::xml_node lanelet, int64_t lanelet_id,
                                             std::string_view role) {
  pugi::xml_node member;
  for (pugi::xml_node m : lanelet.children("member")) {
    if (role != Attr(m, "role")) continue;
    if (member) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: lanelet %d: more than one %s bound", Where(m), lanelet_id, role));
    }
    member = m;
  }
  if (!member) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: lanelet %d: has no %s bound", Where(lanelet), lanelet_id, role));
  }
  if (Attr(member, "type") != "way") {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: lanelet %d: %s bound is a %s, not a way", Where(member), lanelet_id,
                        role, Attr(member, "type")));
  }
  const std::optional<int64_t> way_id = ParseInt64(Attr(member, "ref"));
  if (!way_id) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: lanelet %d: invalid %s bound reference '%s'", Where(member), lanelet_id, role,
        Attr(member, "ref")));
  }
  const auto way = ways_.find(*way_id);
  if (way == ways_.end()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: lanelet %d: %s bound way %d does not exist (dangling reference)", Where(member),
        lanelet_id, role, *way_id));
  }
  Bound bound;
  bound.way_id = *way_id;
  for (int64_t ref : way->second.refs) {
    const auto node = nodes_.find(ref);
    if (node == nodes_.end()) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: lanelet %d: node %d of %s bound way %d does not exist (dangling reference)",
          Where(way->second.el), lanelet_id, ref, role, *way_id));
    }
    bound.ids.push_back(ref);
    bound.points.push_back(node->second.xy);
  }
  return bound;
}

double Distance(const Point2& a, const Point2& b) { return std::hypot(a.x - b.x, a.y - b.y); }

// Twice the signed area of the ring left bound forward + right bound backward.
// Negative when the left bound lies to the left of travel (a clockwise ring).
double OrientationArea(const Polyline& left, const Polyline& right) {
  Polyline ring = left;
  ring.insert(ring.end(), right.rbegin(), right.rend());
  double area = 0.0;
  for (size_t i = 0; i < ring.size(); ++i) {
    const Point2& a = ring[i];
    const Point2& b = ring[(i + 1) % ring.size()];
    area += a.x * b.y - b.x * a.y;
  }
  return area;
}

// Total signed heading change along a polyline, degrees, counter-clockwise
// (left) positive.
double HeadingChangeDeg(const Polyline& line) {
  double total = 0.0;
  std::optional<double> previous;
  for (size_t i = 1; i < line.size(); ++i) {
    const double dx = line[i].x - line[i - 1].x;
    const double dy = line[i].y - line[i - 1].y;
    if (std::hypot(dx, dy) < 1e-6) continue;
    const double heading = std::atan2(dy, dx);
    if (previous) {
      double d = heading - *previous;
      while (d > std::numbers::pi) d -= 2.0 * std::numbers::pi;
      while (d < -std::numbers::pi) d += 2.0 * std::numbers::pi;
      total += d;
    }
    previous = heading;
  }
  return total * 180.0 / std::numbers::pi;
}

TurnDirection InferTurn(const Polyline& centerline) {
  const double change = HeadingChangeDeg(centerline);
  if (change > kTurnThresholdDeg) return TurnDirection::kLeft;
  if (change < -kTurnThresholdDeg) return TurnDirection::kRight;
  return TurnDirection::kStraight;
}

bool IsVehicleSubtype(std::string_view subtype, LaneType* type) {
  if (subtype == "road" || subtype == "play_street" || subtype == "emergency_lane") {
    *type = LaneType::kVehicle;
  } else if (subtype == "highway") {
    *type = LaneType::kHighway;
  } else if (subtype == "bus_lane") {
    *type = LaneType::kBus;
  } else if (subtype == "bicycle_lane") {
    *type = LaneType::kBike;
  } else {
    return false;
  }
  return true;
}

absl::Status Importer::CollectLanelets(pugi::xml_node root) {
  std::map<std::string, int> skipped;  // subtype -> count, sorted for a stable warning.
  int skipped_total = 0;
  for (pugi::xml_node el : root.children("relation")) {
    if (IsDeleted(el) || TagOr(el, "type", "") != "lanelet") continue;
    const int64_t id = *ParseInt64(Attr(el, "id"));  // Checked in ParseWaysAndRelations.
    // Lanelet2 treats a lanelet without subtype as a road.
    const std::string subtype(TagOr(el, "subtype", "road"));
    LaneType lane_type = LaneType::kUnknown;
    if (!IsVehicleSubtype(subtype, &lane_type)) {
      ++skipped[subtype];
      ++skipped_total;
      continue;
    }
    auto left = ResolveBound(el, id, "left");
    if (!left.ok()) return left.status();
    auto right = ResolveBound(el, id, "right");
    if (!right.ok()) return right.status();
    if (left->points.size() < 2 || right->points.size() < 2) {
      Warn(absl::StrFormat("%s: lanelet %d: a bound has fewer than two nodes; lanelet dropped",
                           file_, id));
      continue;
    }
    // Ways may be drawn in either direction: first make the right bound run
    // like the left one, then make travel keep the left bound on its left.
    const double same = Distance(left->points.front(), right->points.front()) +
                        Distance(left->points.back(), right->points.back());
    const double crossed = Distance(left->points.front(), right->points.back()) +
                           Distance(left->points.back(), right->points.front());
    if (crossed < same) right->Reverse();
    if (OrientationArea(left->points, right->points) > 0.0) {
      left->Reverse();
      right->Reverse();
    }

    Lane lane;
    lane.source_id = std::to_string(id);
    lane.left_boundary = left->points;
    lane.right_boundary = right->points;
    lane.centerline = RemoveDuplicatePoints(CenterlineFromBounds(left->points, right->points));
    if (lane.centerline.size() < 2 || PolylineLength(lane.centerline) <= 0.0) {
      Warn(absl::StrFormat("%s: lanelet %d: centreline has zero length; lanelet dropped", file_,
                           id));
      continue;
    }
    LaneAttributes& a = lane.attributes;
    a.lane_type = lane_type;

    std::optional<TurnDirection> tagged_turn;
    if (const auto turn = Tag(el, "turn_direction")) {
      const std::string v = Lower(base::TrimWhitespace(*turn));
      if (v == "left") {
        tagged_turn = TurnDirection::kLeft;
      } else if (v == "right") {
        tagged_turn = TurnDirection::kRight;
      } else if (v == "straight") {
        tagged_turn = TurnDirection::kStraight;
      } else {
        Warn(absl::StrFormat("%s: lanelet %d: unknown turn_direction '%s'; inferred from shape",
                             file_, id, *turn));
      }
    }
    a.turn = tagged_turn.value_or(InferTurn(lane.centerline));

    std::optional<bool> intersection;
    for (const char* key : {"intersection", "is_intersection"}) {
      if (const auto v = Tag(el, key)) {
        intersection = ParseBool(*v);
        if (!intersection) {
          Warn(absl::StrFormat("%s: lanelet %d: %s='%s' is not yes/no; inferred from topology",
                               file_, id, key, *v));
        }
      }
    }

    LaneletRecord record{id, el, false, *left, *right};
    ApplyRegulatoryElements(record, a);
    // The lanelet's own tag is more specific than a regulatory element.
    if (const auto v = Tag(el, "speed_limit")) {
      if (const auto mps = ParseSpeedMps(*v)) {
        a.speed_limit_mps = mps;
      } else {
        Warn(absl::StrFormat("%s: lanelet %d: cannot parse speed_limit '%s'", file_, id, *v));
      }
    }

    const std::optional<bool> one_way = ParseBool(TagOr(el, "one_way", "yes"));
    const bool bidirectional = one_way.has_value() && !*one_way;

    graph_.lanes.push_back(lane);
    records_.push_back(record);
    intersection_tag_.push_back(intersection);
    if (bidirectional) {
      // Lanelet2's inverted lanelet: left bound = right bound reversed.
      Lane twin = lane;
      twin.source_id = std::to_string(id) + ":inverted";
      twin.left_boundary.assign(lane.right_boundary.rbegin(), lane.right_boundary.rend());
      twin.right_boundary.assign(lane.left_boundary.rbegin(), lane.left_boundary.rend());
      twin.centerline.assign(lane.centerline.rbegin(), lane.centerline.rend());
      // A turn tag names the forward direction only; the twin's is inferred.
      twin.attributes.turn = InferTurn(twin.centerline);
      LaneletRecord twin_record{id, el, true, record.right, record.left};
      twin_record.left.Reverse();
      twin_record.right.Reverse();
      graph_.lanes.push_back(std::move(twin));
      records_.push_back(std::move(twin_record));
      intersection_tag_.push_back(intersection);
    }
  }
  if (skipped_total > 0) {
    std::string detail;
    for (const auto& [subtype, count] : skipped) {
      detail += absl::StrFormat("%s%s %d", detail.empty() ? "" : ", ", subtype, count);
    }
    Warn(absl::StrFormat("%s: skipped %d lanelets that are not for vehicles (%s)", file_,
                         skipped_total, detail));
  }
  if (graph_.lanes.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: the map has no vehicle lanelets (%d lanelets skipped)", file_, skipped_total));
  }
  return absl::OkStatus();
}

// Precedence when a lanelet is governed by several elements: the strongest
// control wins (a signal overrides the signs posted for when it is dark).
int ControlRank(TrafficControl c) {
  switch (c) {
    case TrafficControl::kTrafficLight: return 5;
    case TrafficControl::kAllWayStop: return 4;
    case TrafficControl::kStopSign: return 3;
    case TrafficControl::kYield: return 2;
    case TrafficControl::kNone: return 1;
    case TrafficControl::kUnknown: break;
  }
  return 0;
}

// US MUTCD and German StVO sign codes as Lanelet2 writes them.
bool IsStopSignCode(std::string_view code) {
  const std::string c = Lower(base::TrimWhitespace(code));
  return c == "usr1-1" || c == "de206";
}
bool IsYieldSignCode(std::string_view code) {
  const std::string c = Lower(base::TrimWhitespace(code));
  return c == "usr1-2" || c == "de205";
}

void Importer::ApplyRegulatoryElements(const LaneletRecord& record, LaneAttributes& a) {
  // Which regulatory elements govern the lanelet, and in which role: those it
  // references, plus those that list it as a member (role yield etc.).
  std::map<int64_t, std::string> governing;
  for (pugi::xml_node m : record.el.children("member")) {
    if (Attr(m, "type") != "relation" || Attr(m, "role") != "regulatory_element") continue;
    const std::optional<int64_t> ref = ParseInt64(Attr(m, "ref"));
    if (!ref) continue;
    if (!relations_.contains(*ref)) {
      Warn(absl::StrFormat("%s: lanelet %d: regulatory element %d does not exist; ignored", file_,
                           record.id, *ref));
      continue;
    }
    governing.emplace(*ref, "");
  }
  if (const auto it = regelem_members_.find(record.id); it != regelem_members_.end()) {
    for (const auto& [regelem, role] : it->second) governing[regelem] = role;
  }

  TrafficControl control = TrafficControl::kNone;
  auto consider = [&](TrafficControl c) {
    if (ControlRank(c) > ControlRank(control)) control = c;
  };
  for (const auto& [regelem_id, role] : governing) {
    const auto found = relations_.find(regelem_id);
    if (found == relations_.end()) continue;
    const pugi::xml_node re = found->second;
    if (TagOr(re, "type", "") != "regulatory_element") continue;
    const std::string_view subtype = TagOr(re, "subtype", "");
    // Sign codes of the ways the element refers to (traffic_sign ways).
    bool stop_sign = false;
    bool yield_sign = false;
    for (pugi::xml_node m : re.children("member")) {
      if (Attr(m, "type") != "way" || Attr(m, "role") != "refers") continue;
      const auto ref = ParseInt64(Attr(m, "ref"));
      const auto way = ref ? ways_.find(*ref) : ways_.end();
      if (way == ways_.end()) continue;
      const std::string_view code = TagOr(way->second.el, "subtype", "");
      stop_sign = stop_sign || IsStopSignCode(code);
      yield_sign = yield_sign || IsYieldSignCode(code);
    }
    if (const auto sign_type = Tag(re, "sign_type")) {
      stop_sign = stop_sign || IsStopSignCode(*sign_type);
      yield_sign = yield_sign || IsYieldSignCode(*sign_type);
    }
    if (subtype == "traffic_light") {
      consider(TrafficControl::kTrafficLight);
    } else if (subtype == "all_way_stop") {
      consider(TrafficControl::kAllWayStop);
    } else if (subtype == "right_of_way") {
      // Only the lanelets that must yield are controlled; the priority road
      // ("right_of_way" members) drives through.
      if (role == "yield") consider(stop_sign ? TrafficControl::kStopSign : TrafficControl::kYield);
    } else if (subtype == "traffic_sign") {
      if (stop_sign) consider(TrafficControl::kStopSign);
      else if (yield_sign) consider(TrafficControl::kYield);
    } else if (subtype == "speed_limit") {
      std::optional<double> mps;
      for (const char* key : {"sign_type", "speed_limit", "limit"}) {
        if (const auto v = Tag(re, key); v && !mps) mps = ParseSpeedMps(*v);
      }
      if (mps) {
        a.speed_limit_mps = mps;
      } else if (warned_regelems_.insert(regelem_id).second) {
        Warn(absl::StrFormat(
            "%s: regulatory element %d: speed_limit without a parsable sign_type; speed unknown",
            file_, regelem_id));
      }
    }
  }
  a.traffic_control = control;
}

void Importer::BuildSuccessors() {
  // Buckets of lanes by the cell of their left start point; a 3x3 lookup
  // around a lane's left end point finds every start within the tolerance.
  constexpr double kCell = 1.0;
  auto key = [](int64_t cx, int64_t cy) {
    return (static_cast<uint64_t>(cx) << 32) ^ static_cast<uint32_t>(cy);
  };
  // Clamped before the cast: a coordinate far outside any map would not fit.
  auto cell = [](double v) {
    return static_cast<int64_t>(std::floor(std::clamp(v / kCell, -1e15, 1e15)));
  };
  std::unordered_map<uint64_t, std::vector<int32_t>> starts;
  for (size_t i = 0; i < records_.size(); ++i) {
    const Point2& p = records_[i].left.points.front();
    starts[key(cell(p.x), cell(p.y))].push_back(static_cast<int32_t>(i));
  }
  std::vector<LaneRelation> found;
  for (size_t a = 0; a < records_.size(); ++a) {
    const LaneletRecord& ra = records_[a];
    const Point2& end = ra.left.points.back();
    for (int64_t dx = -1; dx <= 1; ++dx) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        const auto bucket = starts.find(key(cell(end.x) + dx, cell(end.y) + dy));
        if (bucket == starts.end()) continue;
        for (int32_t b : bucket->second) {
          const LaneletRecord& rb = records_[b];
          // Never a lane to itself or to its own inverted twin (a U-turn).
          if (rb.id == ra.id) continue;
          const bool by_id = ra.left.ids.back() == rb.left.ids.front() &&
                             ra.right.ids.back() == rb.right.ids.front();
          const bool by_position =
              Distance(ra.left.points.back(), rb.left.points.front()) <= kJoinToleranceM &&
              Distance(ra.right.points.back(), rb.right.points.front()) <= kJoinToleranceM;
          if (!by_id && !by_position) continue;
          found.push_back({static_cast<int32_t>(a), b, LaneRelationType::kSuccessor, true, !by_id});
        }
      }
    }
  }
  std::sort(found.begin(), found.end(), [](const LaneRelation& x, const LaneRelation& y) {
    return std::pair(x.from, x.to) < std::pair(y.from, y.to);
  });
  graph_.relations.insert(graph_.relations.end(), found.begin(), found.end());
}

void Importer::BuildNeighbours() {
  struct Use {
    int32_t lane;
    bool is_left;
    bool reversed;
  };
  std::map<int64_t, std::vector<Use>> by_way;  // Ordered: deterministic output.
  for (size_t i = 0; i < records_.size(); ++i) {
    const auto lane = static_cast<int32_t>(i);
    by_way[records_[i].left.way_id].push_back({lane, true, records_[i].left.reversed});
    by_way[records_[i].right.way_id].push_back({lane, false, records_[i].right.reversed});
  }
  std::set<std::tuple<int32_t, int32_t, int, bool>> seen;
  std::vector<LaneRelation> found;
  auto emit = [&](int32_t from, int32_t to, LaneRelationType type, bool same) {
    if (seen.emplace(from, to, static_cast<int>(type), same).second) {
      found.push_back({from, to, type, same, false});
    }
  };
  for (const auto& [way, uses] : by_way) {
    for (const Use& u : uses) {
      for (const Use& v : uses) {
        if (u.lane == v.lane) continue;
        if (u.is_left && !v.is_left && u.reversed == v.reversed) {
          // u's left line is v's right line, run the same way: v is beside u on its left.
          emit(u.lane, v.lane, LaneRelationType::kLeft, true);
          emit(v.lane, u.lane, LaneRelationType::kRight, true);
        } else if (u.is_left && v.is_left && u.reversed != v.reversed) {
          // Oncoming lanes back to back across a centre line.
          emit(u.lane, v.lane, LaneRelationType::kLeft, false);
        } else if (!u.is_left && !v.is_left && u.reversed != v.reversed) {
          emit(u.lane, v.lane, LaneRelationType::kRight, false);
        }
        // Any other sharing (one line used as left by one lane and as the
        // reversed right by another) means the lanes overlap, as a lanelet
        // and its inverted twin do: not neighbours.
      }
    }
  }
  std::sort(found.begin(), found.end(), [](const LaneRelation& x, const LaneRelation& y) {
    return std::tuple(static_cast<int>(x.type), x.from, x.to) <
           std::tuple(static_cast<int>(y.type), y.from, y.to);
  });
  graph_.relations.insert(graph_.relations.end(), found.begin(), found.end());
}

// Lanelet2 has no intersection flag, so unless a lanelet is tagged, it is
// inside an intersection when the topology branches at one of its ends: its
// predecessor has two or more successors (it is one of several ways out of a
// lane) or its successor has two or more predecessors (several ways merge
// into the same lane). A connector through a junction meets both; the
// approach and exit lanes meet neither. Lane splits and merges outside
// junctions (turn pockets, ramps) are flagged too.
void Importer::InferIntersections() {
  const size_t n = graph_.lanes.size();
  std::vector<std::vector<int32_t>> successors(n);
  std::vector<std::vector<int32_t>> predecessors(n);
  for (const LaneRelation& r : graph_.relations) {
    if (r.type != LaneRelationType::kSuccessor) continue;
    successors[r.from].push_back(r.to);
    predecessors[r.to].push_back(r.from);
  }
  for (size_t i = 0; i < n; ++i) {
    if (intersection_tag_[i].has_value()) {
      graph_.lanes[i].attributes.is_intersection = *intersection_tag_[i];
      continue;
    }
    bool branching = false;
    for (int32_t p : predecessors[i]) branching = branching || successors[p].size() >= 2;
    for (int32_t s : successors[i]) branching = branching || predecessors[s].size() >= 2;
    graph_.lanes[i].attributes.is_intersection = branching;
  }
}

absl::StatusOr<LaneGraph> Importer::Run() {
  if (bytes_.find_first_not_of(" \t\r\n") == std::string_view::npos) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: the file is empty", file_));
  }
  pugi::xml_document doc;
  const pugi::xml_parse_result result =
      doc.load_buffer(bytes_.data(), bytes_.size(), pugi::parse_default, pugi::encoding_auto);
  if (!result) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s:%d: XML parse error: %s", file_,
                        LineOfOffset(bytes_, static_cast<size_t>(std::max<ptrdiff_t>(result.offset, 0))),
                        result.description()));
  }
  const pugi::xml_node root = doc.document_element();
  if (std::string_view(root.name()) != "osm") {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: the root element is <%s>, not <osm> (not an OSM file)", Where(root), root.name()));
  }
  if (auto s = ParseNodes(root); !s.ok()) return s;
  if (auto s = ChooseFrameAndProject(); !s.ok()) return s;
  if (auto s = ParseWaysAndRelations(root); !s.ok()) return s;
  if (auto s = CollectLanelets(root); !s.ok()) return s;
  BuildSuccessors();
  BuildNeighbours();
  InferIntersections();
  return std::move(graph_);
}

}  // namespace

absl::StatusOr<LaneGraph> ImportLanelet2Osm(std::string_view bytes, std::string_view file_name,
                                            const ImportOptions& options) {
  Importer importer(bytes, file_name, options);
  return importer.Run();
}

}  // namespace lanercnn::mapdb
