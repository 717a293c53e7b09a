// OpenDRIVE importer: the roads, lane sections and junctions of an ASAM
// OpenDRIVE 1.4-1.7 file (.xodr) -> LaneGraph.
//
// What becomes what (docs/importers.md, "OpenDRIVE", is the user-facing
// version of this comment):
//  - Every lane of every <laneSection> whose type carries vehicles becomes a
//    Lane "<road id>:<section index>:<lane id>"; other lane types are skipped
//    and counted. Elevation, superelevation, lateral shape, objects and
//    signals are not read (the graph is 2-D).
//  - Geometry: the reference line (opendrive_geometry.h) shifted by
//    laneOffset and the widths (or borders) of the lanes inside, sampled at
//    <= 1 m with a chord error <= 1 cm. A lane runs in its driving
//    direction: with right-hand traffic (the default; road @rule) the right
//    lanes (negative ids) follow the reference line and the left ones are
//    reversed, with left-hand traffic the other way round.
//  - Successors come from the file's links only: lane <predecessor>/<successor>
//    between sections and, at a road's ends, through road <link>s (with their
//    contactPoint); through junctions from <connection>/<laneLink>. Each link
//    joins two lane ends; the edge points the way traffic flows across it.
//  - Neighbours: lanes next to each other in a section (ids one apart, or 1
//    and -1 across the centre lane).
#include <pugixml.hpp>
#include <proj.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <exception>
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

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_format.h"
#include "lanercnn/base/numbers.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/lane_graph.h"
#include "opendrive_geometry.h"

namespace lanercnn::mapdb {
namespace {

using opendrive::CubicRecord;
using opendrive::GeometryKind;
using opendrive::GeometryRecord;
using opendrive::PiecewiseCubic;
using opendrive::Pose;
using opendrive::ReferenceLine;

// A junction lane whose centreline turns by more than this is a left/right turn.
constexpr double kTurnThresholdDeg = 30.0;
// Linked lane ends farther apart than this are reported (the link is kept).
constexpr double kLinkGapWarnM = 0.1;
// Whole-map bound on sampled points (centrelines and both boundaries): a
// 64 KiB file can declare thousands of kilometres of road; real maps stay
// far below (multi_intersections.xodr: ~0.1 M).
constexpr int64_t kMaxSampledPoints = 20'000'000;

bool Is(const pugi::xml_node& n, const char* name) { return std::strcmp(n.name(), name) == 0; }




// Lane types that carry motor vehicles, by what the graph calls them. The
// 1.4 names (mwyEntry, mwyExit) and 1.5+ names are both accepted.
std::optional<LaneType> VehicleLaneType(std::string_view type) {
  static constexpr std::string_view kVehicle[] = {
      "driving", "entry",  "exit",     "onRamp",        "offRamp", "connectingRamp",
      "mwyEntry", "mwyExit", "slipLane", "bidirectional", "taxi",    "HOV"};
  for (std::string_view t : kVehicle) {
    if (type == t) return LaneType::kVehicle;
  }
  if (type == "bus") return LaneType::kBus;
  // Bike lanes are kept as bike lanes, as the Lanelet2 and CommonRoad importers do.
  if (type == "biking") return LaneType::kBike;
  return std::nullopt;
}

// <speed max unit>: m/s (the default), km/h or mph; "no limit" and the like give nothing.
std::optional<double> SpeedMps(const pugi::xml_node& speed) {
  const auto max = base::ParseFiniteDouble(speed.attribute("max").value());
  if (!max || *max <= 0.0) return std::nullopt;
  const std::string_view unit = base::TrimWhitespace(speed.attribute("unit").value());
  if (unit == "km/h") return *max / 3.6;
  if (unit == "mph") return *max * 0.44704;
  return *max;
}

struct LaneDef {
  int id = 0;
  std::string type;
  pugi::xml_node node;
  PiecewiseCubic width;   // sOffset from the section start.
  PiecewiseCubic border;  // Used when there is no <width> (t from the reference line).
  bool use_border = false;
  std::optional<int> predecessor;
  std::optional<int> successor;
  bool reversed = false;  // 1.7 @direction="reversed".
  std::optional<double> speed_mps;
  std::optional<LaneType> vehicle_type;
  int32_t lane_index = -1;  // Index in LaneGraph::lanes, -1 when not a lane.
};

struct SectionDef {
  double s0 = 0.0;
  double s1 = 0.0;
  pugi::xml_node node;
  std::vector<LaneDef> left;   // Ids 1, 2, ... (inside out).
  std::vector<LaneDef> right;  // Ids -1, -2, ...
  const LaneDef* Find(int id) const {
    for (const auto* side : {&left, &right}) {
      for (const LaneDef& l : *side) {
        if (l.id == id) return &l;
      }
    }
    return nullptr;
  }
};

struct RoadLink {
  bool present = false;
  std::string element_type;  // "road" or "junction".
  std::string element_id;
  std::string contact_point;  // "start", "end" or "".
  pugi::xml_node node;
};

struct RoadTypeRecord {
  double s = 0.0;
  std::string type;
  std::optional<double> speed_mps;
};

struct RoadDef {
  std::string id;
  std::string junction;  // "-1" outside junctions.
  bool left_hand = false;
  double length = 0.0;
  pugi::xml_node node;
  ReferenceLine reference{{}};
  PiecewiseCubic lane_offset;
  std::vector<SectionDef> sections;
  RoadLink predecessor;
  RoadLink successor;
  std::vector<RoadTypeRecord> types;
};

// One end of a lane: the section's start (s0) or end (s1) of the lane.
struct LaneEnd {
  size_t road = 0;
  size_t section = 0;
  int lane = 0;
  bool at_s_end = false;
  auto Key() const { return std::tuple(road, section, lane, at_s_end); }
};

class OpenDriveReader {
 public:
  OpenDriveReader(std::string_view bytes, std::string_view file_name)
      : bytes_(bytes), file_(file_name) {}

  absl::StatusOr<LaneGraph> Run();

 private:
  std::string At(const pugi::xml_node& node) const {
    const ptrdiff_t offset = node.offset_debug();
    if (offset < 0) return std::string(file_);
    return absl::StrFormat("%s:%d", file_, LineOfOffset(bytes_, static_cast<size_t>(offset)));
  }
  absl::Status Error(const pugi::xml_node& node, const std::string& what) const {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s", At(node), what));
  }
  void Warn(const std::string& what) {
    graph_.warnings.push_back(absl::StrFormat("%s: %s", file_, what));
  }
  // A required finite number attribute.
  absl::StatusOr<double> Number(const pugi::xml_node& el, const char* attr,
                                const std::string& context) const {
    const pugi::xml_attribute a = el.attribute(attr);
    if (!a) return Error(el, absl::StrFormat("%s: <%s> has no %s attribute", context, el.name(), attr));
    const auto v = base::ParseFiniteDouble(a.value());
    if (!v) {
      return Error(el, absl::StrFormat("%s: <%s> %s '%s' is not a finite number", context,
                                       el.name(), attr, a.value()));
    }
    return *v;
  }
  absl::StatusOr<CubicRecord> Cubic(const pugi::xml_node& el, const char* start_attr,
                                    const std::string& context) const;

  absl::Status ReadHeader(const pugi::xml_node& header);
  absl::Status ReadRoad(const pugi::xml_node& road_node);
  absl::Status ReadPlanView(const pugi::xml_node& plan_view, RoadDef& road);
  absl::Status ReadLanes(const pugi::xml_node& lanes, RoadDef& road);
  absl::Status ReadLane(const pugi::xml_node& lane_node, const std::string& context, LaneDef& lane);
  absl::Status BuildLanes(RoadDef& road);
  void LinkWithinRoads();
  void LinkJunctions(const pugi::xml_node& root);
  void Connect(const LaneEnd& a, const LaneEnd& b, const pugi::xml_node& where);
  bool Forward(const RoadDef& road, const LaneDef& lane) const {
    return ((lane.id < 0) != road.left_hand) != lane.reversed;
  }
  const LaneDef* Resolve(const LaneEnd& end) const;
  Point2 ReferencePoint(size_t road, bool at_s_end) const;
  std::optional<bool> ContactEnd(const RoadLink& link, const RoadDef& from, bool from_end,
                                 size_t to_road);
  void BuildNeighbours();
  Point2 Transform(double x, double y) const {
    return {offset_cos_ * x - offset_sin_ * y, offset_sin_ * x + offset_cos_ * y};
  }

  std::string_view bytes_;
  std::string_view file_;
  LaneGraph graph_;
  std::string version_ = "1.?";
  std::string map_name_;
  std::string geo_reference_;
  double offset_x_ = 0.0, offset_y_ = 0.0, offset_hdg_ = 0.0;
  double offset_cos_ = 1.0, offset_sin_ = 0.0;
  std::optional<std::array<double, 4>> header_box_;  // north, south, east, west.
  std::vector<RoadDef> roads_;
  std::unordered_map<std::string, size_t> road_by_id_;
  std::map<std::string, int> skipped_types_;
  int skipped_lanes_ = 0;
  int64_t sampled_points_ = 0;
  std::set<std::tuple<size_t, size_t, int, bool, size_t, size_t, int, bool>> links_seen_;
  std::set<std::pair<int32_t, int32_t>> successor_keys_;
  int links_to_skipped_ = 0;
  int dangling_links_ = 0;
  int wrong_way_links_ = 0;
  int self_links_ = 0;
  int points_outside_box_ = 0;
};

absl::StatusOr<CubicRecord> OpenDriveReader::Cubic(const pugi::xml_node& el,
                                                   const char* start_attr,
                                                   const std::string& context) const {
  CubicRecord r;
  for (const auto& [name, target] :
       {std::pair<const char*, double*>{start_attr, &r.s}, {"a", &r.a}, {"b", &r.b}, {"c", &r.c},
        {"d", &r.d}}) {
    auto v = Number(el, name, context);
    if (!v.ok()) return v.status();
    *target = *v;
  }
  return r;
}

absl::Status OpenDriveReader::ReadHeader(const pugi::xml_node& header) {
  if (!header) {
    Warn("no <header>; reading as OpenDRIVE 1.7 in a local frame");
    return absl::OkStatus();
  }
  const auto major = base::ParseInt(header.attribute("revMajor").value());
  const auto minor = base::ParseInt(header.attribute("revMinor").value());
  if (major && minor) version_ = absl::StrFormat("%d.%d", *major, *minor);
  if (!major || !minor || *major != 1 || *minor < 4 || *minor > 8) {
    Warn(absl::StrFormat("header: revision %s is not 1.4-1.8; reading it like 1.7", version_));
  }
  map_name_ = std::string(base::TrimWhitespace(header.attribute("name").value()));
  std::array<double, 4> box{};
  bool have_box = true;
  const char* sides[] = {"north", "south", "east", "west"};
  for (int i = 0; i < 4; ++i) {
    const auto v = base::ParseFiniteDouble(header.attribute(sides[i]).value());
    have_box = have_box && v.has_value();
    if (v) box[i] = *v;
  }
  // Exporters write all zeros when they do not know the box.
  if (have_box && box[0] > box[1] && box[2] > box[3]) header_box_ = box;
  if (const pugi::xml_node geo = header.child("geoReference")) {
    std::string text;
    for (pugi::xml_node c = geo.first_child(); c; c = c.next_sibling()) {
      if (c.type() == pugi::node_pcdata || c.type() == pugi::node_cdata) text += c.value();
    }
    geo_reference_ = std::string(base::TrimWhitespace(text));
  }
  if (const pugi::xml_node offset = header.child("offset")) {
    for (const auto& [name, target] : {std::pair<const char*, double*>{"x", &offset_x_},
                                       {"y", &offset_y_}, {"hdg", &offset_hdg_}}) {
      const pugi::xml_attribute a = offset.attribute(name);
      if (!a) continue;  // Each part defaults to 0.
      auto v = Number(offset, name, "header");
      if (!v.ok()) return v.status();
      *target = *v;
    }
    offset_cos_ = std::cos(offset_hdg_);
    offset_sin_ = std::sin(offset_hdg_);
  }
  return absl::OkStatus();
}

absl::Status OpenDriveReader::ReadPlanView(const pugi::xml_node& plan_view, RoadDef& road) {
  const std::string context = absl::StrFormat("road %s: planView", road.id);
  std::vector<GeometryRecord> records;
  for (pugi::xml_node g = plan_view.child("geometry"); g; g = g.next_sibling("geometry")) {
    GeometryRecord r;
    for (const auto& [name, target] :
         {std::pair<const char*, double*>{"s", &r.s}, {"x", &r.x}, {"y", &r.y}, {"hdg", &r.hdg},
          {"length", &r.length}}) {
      auto v = Number(g, name, context);
      if (!v.ok()) return v.status();
      *target = *v;
    }
    if (r.length < 0.0 || r.length > kMaxLaneLengthM) {
      return Error(g, absl::StrFormat("%s: geometry length %g is outside [0, %g] m", context,
                                      r.length, kMaxLaneLengthM));
    }
    pugi::xml_node shape;
    for (pugi::xml_node c = g.first_child(); c; c = c.next_sibling()) {
      if (c.type() == pugi::node_element) {
        shape = c;
        break;
      }
    }
    if (!shape) return Error(g, absl::StrFormat("%s: <geometry> has no shape element", context));
    if (Is(shape, "line")) {
      r.kind = GeometryKind::kLine;
    } else if (Is(shape, "arc")) {
      r.kind = GeometryKind::kArc;
      auto k = Number(shape, "curvature", context);
      if (!k.ok()) return k.status();
      r.curvature = *k;
    } else if (Is(shape, "spiral")) {
      r.kind = GeometryKind::kSpiral;
      auto k0 = Number(shape, "curvStart", context);
      if (!k0.ok()) return k0.status();
      auto k1 = Number(shape, "curvEnd", context);
      if (!k1.ok()) return k1.status();
      r.curv_start = *k0;
      r.curv_end = *k1;
    } else if (Is(shape, "poly3")) {
      r.kind = GeometryKind::kPoly3;
      for (const auto& [name, target] : {std::pair<const char*, double*>{"a", &r.a},
                                         {"b", &r.b}, {"c", &r.c}, {"d", &r.d}}) {
        auto v = Number(shape, name, context);
        if (!v.ok()) return v.status();
        *target = *v;
      }
    } else if (Is(shape, "paramPoly3")) {
      r.kind = GeometryKind::kParamPoly3;
      for (const auto& [name, target] : {std::pair<const char*, double*>{"aU", &r.au},
                                         {"bU", &r.bu}, {"cU", &r.cu}, {"dU", &r.du},
                                         {"aV", &r.av}, {"bV", &r.bv}, {"cV", &r.cv},
                                         {"dV", &r.dv}}) {
        auto v = Number(shape, name, context);
        if (!v.ok()) return v.status();
        *target = *v;
      }
      const std::string_view range = base::TrimWhitespace(shape.attribute("pRange").value());
      if (range == "arcLength") {
        r.normalized = false;
      } else if (range != "normalized" && !range.empty()) {
        return Error(shape, absl::StrFormat("%s: paramPoly3 pRange '%s' is neither arcLength "
                                            "nor normalized",
                                            context, range));
      }
    } else {
      return Error(shape, absl::StrFormat("%s: unknown geometry <%s>", context, shape.name()));
    }
    records.push_back(r);
  }
  if (records.empty()) return Error(plan_view, absl::StrFormat("%s: no <geometry>", context));
  road.reference = ReferenceLine(std::move(records));
  // paramPoly3 records whose own arc length disagrees with @length are still
  // read (ds is scaled to the curve) but deserve a word.
  for (const auto& piece : road.reference.pieces()) {
    const double declared = piece.record().length;
    if (std::abs(piece.curve_length() - declared) > 0.01 + 0.01 * declared) {
      Warn(absl::StrFormat("road %s: paramPoly3 at s=%g is %.3f m long, its length says %.3f m; "
                           "evaluated at scaled arc length",
                           road.id, piece.record().s, piece.curve_length(), declared));
    }
  }
  return absl::OkStatus();
}

absl::Status OpenDriveReader::ReadLane(const pugi::xml_node& lane_node,
                                       const std::string& context, LaneDef& lane) {
  const auto id = base::ParseInt(lane_node.attribute("id").value());
  if (!id) {
    return Error(lane_node, absl::StrFormat("%s: lane id '%s' is not an integer", context,
                                            lane_node.attribute("id").value()));
  }
  lane.id = *id;
  lane.node = lane_node;
  lane.type = std::string(base::TrimWhitespace(lane_node.attribute("type").value()));
  const std::string lane_context = absl::StrFormat("%s: lane %d", context, lane.id);
  std::vector<CubicRecord> widths, borders;
  for (pugi::xml_node c = lane_node.first_child(); c; c = c.next_sibling()) {
    if (Is(c, "width") || Is(c, "border")) {
      auto r = Cubic(c, "sOffset", lane_context);
      if (!r.ok()) return r.status();
      (Is(c, "width") ? widths : borders).push_back(*r);
    } else if (Is(c, "link")) {
      for (pugi::xml_node l = c.first_child(); l; l = l.next_sibling()) {
        const bool pred = Is(l, "predecessor");
        if (!pred && !Is(l, "successor")) continue;
        const auto to = base::ParseInt(l.attribute("id").value());
        if (!to) {
          return Error(l, absl::StrFormat("%s: <%s> id '%s' is not an integer", lane_context,
                                          l.name(), l.attribute("id").value()));
        }
        (pred ? lane.predecessor : lane.successor) = *to;
      }
    } else if (Is(c, "speed") && !lane.speed_mps) {
      lane.speed_mps = SpeedMps(c);
    }
  }
  // Widths win over borders when a lane has both, as the standard says.
  lane.use_border = widths.empty() && !borders.empty();
  lane.width = PiecewiseCubic(std::move(widths));
  lane.border = PiecewiseCubic(std::move(borders));
  const std::string_view direction = base::TrimWhitespace(lane_node.attribute("direction").value());
  if (direction == "reversed") {
    lane.reversed = true;
  } else if (direction == "both") {
    Warn(absl::StrFormat("%s: direction 'both' is read as the standard direction", lane_context));
  }
  lane.vehicle_type = VehicleLaneType(lane.type);
  return absl::OkStatus();
}

absl::Status OpenDriveReader::ReadLanes(const pugi::xml_node& lanes, RoadDef& road) {
  std::vector<CubicRecord> offsets;
  for (pugi::xml_node o = lanes.child("laneOffset"); o; o = o.next_sibling("laneOffset")) {
    auto r = Cubic(o, "s", absl::StrFormat("road %s", road.id));
    if (!r.ok()) return r.status();
    offsets.push_back(*r);
  }
  road.lane_offset = PiecewiseCubic(std::move(offsets));
  for (pugi::xml_node sec = lanes.child("laneSection"); sec; sec = sec.next_sibling("laneSection")) {
    SectionDef section;
    section.node = sec;
    auto s = Number(sec, "s", absl::StrFormat("road %s", road.id));
    if (!s.ok()) return s.status();
    section.s0 = std::clamp(*s, 0.0, road.length);
    if (section.s0 != *s) {
      Warn(absl::StrFormat("%s: road %s: laneSection s=%g is outside the road's [0, %g]; "
                           "clamped",
                           At(sec), road.id, *s, road.length));
    }
    road.sections.push_back(std::move(section));
  }
  if (road.sections.empty()) {
    return Error(lanes, absl::StrFormat("road %s: <lanes> has no <laneSection>", road.id));
  }
  if (!std::is_sorted(road.sections.begin(), road.sections.end(),
                      [](const SectionDef& a, const SectionDef& b) { return a.s0 < b.s0; })) {
    Warn(absl::StrFormat("road %s: lane sections are not in s order; sorted", road.id));
    std::stable_sort(road.sections.begin(), road.sections.end(),
                     [](const SectionDef& a, const SectionDef& b) { return a.s0 < b.s0; });
  }
  for (size_t k = 0; k < road.sections.size(); ++k) {
    SectionDef& section = road.sections[k];
    section.s1 = k + 1 < road.sections.size() ? road.sections[k + 1].s0 : road.length;
    const std::string context = absl::StrFormat("road %s: laneSection %d", road.id, k);
    for (const char* side_name : {"left", "right"}) {
      const bool left = std::strcmp(side_name, "left") == 0;
      std::vector<LaneDef>& side = left ? section.left : section.right;
      for (pugi::xml_node l = section.node.child(side_name).child("lane"); l;
           l = l.next_sibling("lane")) {
        LaneDef lane;
        if (auto st = ReadLane(l, context, lane); !st.ok()) return st;
        if ((lane.id > 0) != left) {
          return Error(l, absl::StrFormat("%s: lane %d is under <%s>", context, lane.id,
                                          side_name));
        }
        if (section.Find(lane.id) != nullptr) {
          return Error(l, absl::StrFormat("%s: duplicate lane id %d", context, lane.id));
        }
        side.push_back(std::move(lane));
      }
      std::sort(side.begin(), side.end(), [](const LaneDef& a, const LaneDef& b) {
        return std::abs(a.id) < std::abs(b.id);
      });
      for (size_t i = 0; i < side.size(); ++i) {
        if (std::abs(side[i].id) != static_cast<int>(i) + 1) {
          Warn(absl::StrFormat("%s: %s lane ids are not 1, 2, ... in order; lanes are stacked "
                               "by |id|",
                               context, side_name));
          break;
        }
      }
    }
  }
  return absl::OkStatus();
}

absl::Status OpenDriveReader::ReadRoad(const pugi::xml_node& road_node) {
  RoadDef road;
  road.node = road_node;
  road.id = std::string(base::TrimWhitespace(road_node.attribute("id").value()));
  if (road.id.empty()) return Error(road_node, "<road> without an id attribute");
  if (!road_by_id_.emplace(road.id, roads_.size()).second) {
    return Error(road_node, absl::StrFormat("road %s: duplicate road id", road.id));
  }
  road.junction = std::string(base::TrimWhitespace(road_node.attribute("junction").value()));
  if (road.junction.empty()) road.junction = "-1";
  const std::string_view rule = base::TrimWhitespace(road_node.attribute("rule").value());
  road.left_hand = rule == "LHT";
  if (!rule.empty() && rule != "RHT" && rule != "LHT") {
    Warn(absl::StrFormat("road %s: rule '%s' is neither RHT nor LHT; right-hand traffic assumed",
                         road.id, rule));
  }
  auto length = Number(road_node, "length", absl::StrFormat("road %s", road.id));
  if (!length.ok()) return length.status();
  if (*length < 0.0 || *length > kMaxLaneLengthM) {
    return Error(road_node, absl::StrFormat("road %s: length %g is outside [0, %g] m", road.id,
                                            *length, kMaxLaneLengthM));
  }
  road.length = *length;

  const pugi::xml_node plan_view = road_node.child("planView");
  if (!plan_view) return Error(road_node, absl::StrFormat("road %s: no <planView>", road.id));
  if (auto s = ReadPlanView(plan_view, road); !s.ok()) return s;
  if (road.reference.end_s() + 0.01 < road.length) {
    Warn(absl::StrFormat("road %s: planView ends at s=%.3f, before the road's length %.3f; the "
                         "last geometry is held to its end",
                         road.id, road.reference.end_s(), road.length));
  }

  if (const pugi::xml_node link = road_node.child("link")) {
    for (pugi::xml_node l = link.first_child(); l; l = l.next_sibling()) {
      const bool pred = Is(l, "predecessor");
      if (!pred && !Is(l, "successor")) continue;
      RoadLink& r = pred ? road.predecessor : road.successor;
      r.present = true;
      r.node = l;
      r.element_type = std::string(base::TrimWhitespace(l.attribute("elementType").value()));
      if (r.element_type.empty()) r.element_type = "road";
      r.element_id = std::string(base::TrimWhitespace(l.attribute("elementId").value()));
      r.contact_point = std::string(base::TrimWhitespace(l.attribute("contactPoint").value()));
    }
  }
  for (pugi::xml_node t = road_node.child("type"); t; t = t.next_sibling("type")) {
    RoadTypeRecord rt;
    rt.s = base::ParseFiniteDouble(t.attribute("s").value()).value_or(0.0);
    rt.type = std::string(base::TrimWhitespace(t.attribute("type").value()));
    if (const pugi::xml_node speed = t.child("speed")) rt.speed_mps = SpeedMps(speed);
    road.types.push_back(std::move(rt));
  }
  std::stable_sort(road.types.begin(), road.types.end(),
                   [](const RoadTypeRecord& a, const RoadTypeRecord& b) { return a.s < b.s; });

  const pugi::xml_node lanes = road_node.child("lanes");
  if (!lanes) return Error(road_node, absl::StrFormat("road %s: no <lanes>", road.id));
  if (auto s = ReadLanes(lanes, road); !s.ok()) return s;
  roads_.push_back(std::move(road));
  return absl::OkStatus();
}

// Samples every lane of every section of `road` and appends its vehicle lanes.
absl::Status OpenDriveReader::BuildLanes(RoadDef& road) {
  const bool in_junction = road.junction != "-1";
  for (size_t k = 0; k < road.sections.size(); ++k) {
    SectionDef& sec = road.sections[k];
    const double s0 = sec.s0, s1 = sec.s1;
    auto count_skipped = [&](const LaneDef& lane) {
      ++skipped_types_[lane.type.empty() ? std::string("(no type)") : lane.type];
      ++skipped_lanes_;
    };
    if (!(s1 - s0 > 1e-6)) {
      Warn(absl::StrFormat("road %s: laneSection %d spans s=[%g, %g]: no lanes taken from it",
                           road.id, k, s0, s1));
      for (const auto* side : {&sec.left, &sec.right}) {
        for (const LaneDef& lane : *side) {
          if (!lane.vehicle_type) count_skipped(lane);
        }
      }
      continue;
    }
    // The t of every lane's inner and outer border at road coordinate s.
    auto borders = [&](double s, const std::vector<LaneDef>& side, bool left,
                       std::vector<std::pair<double, double>>& out) {
      out.clear();
      double inner = road.lane_offset.At(s);
      for (const LaneDef& lane : side) {
        const double ds = s - s0;
        const double outer = lane.use_border ? lane.border.At(ds)
                                             : inner + (left ? 1.0 : -1.0) * lane.width.At(ds);
        out.emplace_back(inner, outer);
        inner = outer;
      }
    };
    std::vector<double> breaks = road.reference.RecordStarts();
    for (const CubicRecord& r : road.lane_offset.records()) breaks.push_back(r.s);
    // Bounds on |t'| and |t''| of any lane line: the offset's plus the sum
    // over the lanes inside it (a border is its own line, counted alike).
    double width_slope = 0.0, width_curvature = 0.0;
    for (const auto* side : {&sec.left, &sec.right}) {
      double slope = road.lane_offset.MaxAbsFirstDerivative(s0, s1);
      double curvature = road.lane_offset.MaxAbsSecondDerivative(s0, s1);
      for (const LaneDef& lane : *side) {
        const PiecewiseCubic& profile = lane.use_border ? lane.border : lane.width;
        for (const CubicRecord& r : profile.records()) breaks.push_back(s0 + r.s);
        slope += profile.MaxAbsFirstDerivative(0.0, s1 - s0);
        curvature += profile.MaxAbsSecondDerivative(0.0, s1 - s0);
      }
      width_slope = std::max(width_slope, slope);
      width_curvature = std::max(width_curvature, curvature);
    }
    std::vector<std::pair<double, double>> scratch;
    auto max_abs_t = [&](double s) {
      double m = std::abs(road.lane_offset.At(s));
      for (const auto* side : {&sec.left, &sec.right}) {
        borders(s, *side, side == &sec.left, scratch);
        for (const auto& [inner, outer] : scratch) m = std::max({m, std::abs(inner), std::abs(outer)});
      }
      return m;
    };
    // A lane line at lateral offset t from a reference line of curvature k
    // has curvature k / (1 - k t); the offset profile's own bend adds t''.
    // A step ds along s is a chord of at most (1 + k t + |t'|) ds on the line,
    // so the s step is the line's chord step divided by that stretch.
    auto step = [&](double a, double b) {
      const double k = road.reference.MaxAbsCurvature(a, b);
      const double t = std::max({max_abs_t(a), max_abs_t(0.5 * (a + b)), max_abs_t(b)});
      const double k_line = k / std::max(0.1, 1.0 - k * t) + width_curvature;
      const double stretch = 1.0 + k * t + width_slope;
      return std::max(opendrive::kMinSampleStepM, opendrive::ChordStep(k_line) / stretch);
    };
    const std::vector<double> stations = opendrive::Stations(s0, s1, breaks, step);
    // Every lane's borders are kept per station while the section is built,
    // skipped lanes too: they count against the budget like lane points.
    const auto lane_count = static_cast<int64_t>(sec.left.size() + sec.right.size());
    sampled_points_ += static_cast<int64_t>(stations.size()) * 3 * lane_count;
    if (sampled_points_ > kMaxSampledPoints) {
      return Error(sec.node, absl::StrFormat("road %s: laneSection %d: the map needs more than %d "
                                             "sampled points (too long or too curved to import)",
                                             road.id, k, kMaxSampledPoints));
    }
    std::vector<Pose> poses;
    poses.reserve(stations.size());
    for (double s : stations) poses.push_back(road.reference.At(s));
    if (header_box_) {
      const auto& box = *header_box_;
      for (const Pose& p : poses) {
        if (p.y > box[0] + 1.0 || p.y < box[1] - 1.0 || p.x > box[2] + 1.0 || p.x < box[3] - 1.0) {
          ++points_outside_box_;
        }
      }
    }
    auto point = [&](const Pose& p, double t) {
      return Transform(p.x - t * std::sin(p.hdg), p.y + t * std::cos(p.hdg));
    };
    for (auto* side : {&sec.left, &sec.right}) {
      const bool left = side == &sec.left;
      // lines[i][j]: (inner, outer) of lane i at station j.
      std::vector<std::vector<std::pair<double, double>>> lines(side->size());
      for (size_t j = 0; j < stations.size(); ++j) {
        borders(stations[j], *side, left, scratch);
        for (size_t i = 0; i < side->size(); ++i) lines[i].push_back(scratch[i]);
      }
      for (size_t i = 0; i < side->size(); ++i) {
        LaneDef& def = (*side)[i];
        if (!def.vehicle_type) {
          count_skipped(def);
          continue;
        }
        Lane lane;
        lane.source_id = absl::StrFormat("%s:%d:%d", road.id, k, def.id);
        for (size_t j = 0; j < stations.size(); ++j) {
          const auto [inner, outer] = lines[i][j];
          const double high = left ? outer : inner;  // The border at larger t.
          const double low = left ? inner : outer;
          lane.centerline.push_back(point(poses[j], 0.5 * (inner + outer)));
          lane.left_boundary.push_back(point(poses[j], high));
          lane.right_boundary.push_back(point(poses[j], low));
        }
        if (!Forward(road, def)) {
          // Travel runs against s: reverse, and what was on the left (larger t) is on the right.
          std::reverse(lane.centerline.begin(), lane.centerline.end());
          std::reverse(lane.left_boundary.begin(), lane.left_boundary.end());
          std::reverse(lane.right_boundary.begin(), lane.right_boundary.end());
          std::swap(lane.left_boundary, lane.right_boundary);
        }
        lane.centerline = RemoveDuplicatePoints(lane.centerline);
        lane.left_boundary = RemoveDuplicatePoints(lane.left_boundary);
        lane.right_boundary = RemoveDuplicatePoints(lane.right_boundary);
        if (lane.centerline.size() < 2 || PolylineLength(lane.centerline) <= 0.0) {
          Warn(absl::StrFormat("road %s: laneSection %d: lane %d has a zero-length centreline; "
                               "dropped",
                               road.id, k, def.id));
          continue;
        }
        LaneAttributes& a = lane.attributes;
        a.lane_type = *def.vehicle_type;
        const RoadTypeRecord* road_type = nullptr;
        for (const RoadTypeRecord& rt : road.types) {
          if (rt.s <= s0 + 1e-6) road_type = &rt;
        }
        if (road_type != nullptr && road_type->type == "motorway" && a.lane_type == LaneType::kVehicle) {
          a.lane_type = LaneType::kHighway;
        }
        a.speed_limit_mps = def.speed_mps;
        if (!a.speed_limit_mps && road_type != nullptr) a.speed_limit_mps = road_type->speed_mps;
        a.is_intersection = in_junction;
        // Outside junctions a road's curve is not a turn manoeuvre.
        a.turn = TurnDirection::kStraight;
        if (in_junction) {
          const double deg = opendrive::HeadingChange(lane.centerline) * 180.0 / std::numbers::pi;
          if (deg > kTurnThresholdDeg) a.turn = TurnDirection::kLeft;
          else if (deg < -kTurnThresholdDeg) a.turn = TurnDirection::kRight;
        }
        a.traffic_control = TrafficControl::kUnknown;  // Signals are not read.
        def.lane_index = static_cast<int32_t>(graph_.lanes.size());
        graph_.lanes.push_back(std::move(lane));
      }
    }
  }
  return absl::OkStatus();
}

const LaneDef* OpenDriveReader::Resolve(const LaneEnd& end) const {
  const RoadDef& road = roads_[end.road];
  if (end.section >= road.sections.size()) return nullptr;
  return road.sections[end.section].Find(end.lane);
}

Point2 OpenDriveReader::ReferencePoint(size_t road, bool at_s_end) const {
  const RoadDef& r = roads_[road];
  const Pose p = r.reference.At(at_s_end ? r.length : 0.0);
  return {p.x, p.y};
}

// Which end of road `to_road` a link from `from` (at its start or end) reaches:
// the link's contactPoint, else the nearer end.
std::optional<bool> OpenDriveReader::ContactEnd(const RoadLink& link, const RoadDef& from,
                                                bool from_end, size_t to_road) {
  if (link.contact_point == "start") return false;
  if (link.contact_point == "end") return true;
  const Point2 here = ReferencePoint(road_by_id_.at(from.id), from_end);
  const Point2 a = ReferencePoint(to_road, false), b = ReferencePoint(to_road, true);
  const bool end = std::hypot(b.x - here.x, b.y - here.y) < std::hypot(a.x - here.x, a.y - here.y);
  Warn(absl::StrFormat("%s: road %s: link to road %s has contactPoint '%s'; the nearer end (%s) "
                       "is used",
                       At(link.node), from.id, link.element_id, link.contact_point,
                       end ? "end" : "start"));
  return end;
}

void OpenDriveReader::Connect(const LaneEnd& a, const LaneEnd& b, const pugi::xml_node& where) {
  const auto key = std::tuple_cat(std::min(a.Key(), b.Key()), std::max(a.Key(), b.Key()));
  if (!links_seen_.insert(key).second) return;
  const LaneDef* la = Resolve(a);
  const LaneDef* lb = Resolve(b);
  if (la == nullptr || lb == nullptr) {
    const LaneEnd& missing = la == nullptr ? a : b;
    ++dangling_links_;
    Warn(absl::StrFormat("%s: link to lane %d of road %s section %d, which does not exist; "
                         "ignored",
                         At(where), missing.lane, roads_[missing.road].id, missing.section));
    return;
  }
  if (la->lane_index < 0 || lb->lane_index < 0) {
    // Links between skipped lanes (sidewalk to sidewalk) are the common case, not news.
    if (la->vehicle_type && lb->vehicle_type) ++dangling_links_;
    else if (la->vehicle_type || lb->vehicle_type) ++links_to_skipped_;
    return;
  }
  // Traffic leaves a forward lane at its s end and enters it at its s start.
  const bool a_exits = a.at_s_end == Forward(roads_[a.road], *la);
  const bool b_exits = b.at_s_end == Forward(roads_[b.road], *lb);
  int32_t from = -1, to = -1;
  if (a_exits && !b_exits) {
    from = la->lane_index, to = lb->lane_index;
  } else if (b_exits && !a_exits) {
    from = lb->lane_index, to = la->lane_index;
  } else {
    ++wrong_way_links_;
    Warn(absl::StrFormat("%s: link joins lane %s and lane %s head to head (or tail to tail): "
                         "their driving directions disagree; ignored",
                         At(where), graph_.lanes[la->lane_index].source_id,
                         graph_.lanes[lb->lane_index].source_id));
    return;
  }
  if (from == to) {
    ++self_links_;  // A one-road loop: the store would flag a lane as its own successor.
    return;
  }
  if (!successor_keys_.emplace(from, to).second) return;
  graph_.relations.push_back({from, to, LaneRelationType::kSuccessor, true, false});
  const Point2 e = graph_.lanes[from].centerline.back();
  const Point2 s = graph_.lanes[to].centerline.front();
  const double gap = std::hypot(e.x - s.x, e.y - s.y);
  if (gap > kLinkGapWarnM) {
    Warn(absl::StrFormat("%s: lane %s ends %.2f m from the start of its successor %s", At(where),
                         graph_.lanes[from].source_id, gap, graph_.lanes[to].source_id));
  }
}

void OpenDriveReader::LinkWithinRoads() {
  for (size_t r = 0; r < roads_.size(); ++r) {
    const RoadDef& road = roads_[r];
    const size_t last = road.sections.size() - 1;
    for (size_t k = 0; k < road.sections.size(); ++k) {
      for (const auto* side : {&road.sections[k].left, &road.sections[k].right}) {
        for (const LaneDef& lane : *side) {
          for (const bool at_end : {false, true}) {
            const std::optional<int>& linked = at_end ? lane.successor : lane.predecessor;
            if (!linked) continue;
            const LaneEnd here{r, k, lane.id, at_end};
            const bool inside = at_end ? k < last : k > 0;
            if (inside) {
              Connect(here, {r, at_end ? k + 1 : k - 1, *linked, !at_end}, lane.node);
              continue;
            }
            // The road's end: the lane link continues through the road link.
            const RoadLink& link = at_end ? road.successor : road.predecessor;
            if (!link.present || link.element_type == "junction") continue;
            if (link.element_type != "road") {
              Warn(absl::StrFormat("%s: road %s: link elementType '%s' is neither road nor "
                                   "junction; ignored",
                                   At(link.node), road.id, link.element_type));
              continue;
            }
            const auto other = road_by_id_.find(link.element_id);
            if (other == road_by_id_.end()) {
              ++dangling_links_;
              Warn(absl::StrFormat("%s: road %s: linked road %s does not exist; ignored",
                                   At(link.node), road.id, link.element_id));
              continue;
            }
            const std::optional<bool> other_end = ContactEnd(link, road, at_end, other->second);
            const RoadDef& to = roads_[other->second];
            Connect(here, {other->second, *other_end ? to.sections.size() - 1 : 0, *linked, *other_end},
                    lane.node);
          }
        }
      }
    }
  }
}

void OpenDriveReader::LinkJunctions(const pugi::xml_node& root) {
  for (pugi::xml_node j = root.child("junction"); j; j = j.next_sibling("junction")) {
    const std::string junction_id(base::TrimWhitespace(j.attribute("id").value()));
    for (pugi::xml_node c = j.child("connection"); c; c = c.next_sibling("connection")) {
      const std::string incoming_id(base::TrimWhitespace(c.attribute("incomingRoad").value()));
      std::string connecting_id(base::TrimWhitespace(c.attribute("connectingRoad").value()));
      if (connecting_id.empty()) connecting_id = base::TrimWhitespace(c.attribute("linkedRoad").value());  // Direct junctions.
      const auto incoming = road_by_id_.find(incoming_id);
      const auto connecting = road_by_id_.find(connecting_id);
      if (incoming == road_by_id_.end() || connecting == road_by_id_.end()) {
        ++dangling_links_;
        Warn(absl::StrFormat("%s: junction %s: connection names road %s, which does not exist; "
                             "ignored",
                             At(c), junction_id,
                             incoming == road_by_id_.end() ? incoming_id : connecting_id));
        continue;
      }
      const std::string_view contact = base::TrimWhitespace(c.attribute("contactPoint").value());
      const RoadDef& in = roads_[incoming->second];
      const RoadDef& via = roads_[connecting->second];
      // Which end of the incoming road meets the junction: the one its link names.
      const bool pred_here = in.predecessor.present && in.predecessor.element_type == "junction" &&
                             in.predecessor.element_id == junction_id;
      const bool succ_here = in.successor.present && in.successor.element_type == "junction" &&
                             in.successor.element_id == junction_id;
      bool via_end = contact == "end";
      if (contact != "start" && contact != "end") {
        Warn(absl::StrFormat("%s: junction %s: connection contactPoint '%s'; 'start' assumed",
                             At(c), junction_id, contact));
      }
      bool in_end = succ_here;
      if (pred_here == succ_here) {
        // Both ends (a loop) or neither (a broken link): the nearer end.
        const Point2 v = ReferencePoint(connecting->second, via_end);
        const Point2 a = ReferencePoint(incoming->second, false);
        const Point2 b = ReferencePoint(incoming->second, true);
        in_end = std::hypot(b.x - v.x, b.y - v.y) < std::hypot(a.x - v.x, a.y - v.y);
        if (!pred_here) {
          Warn(absl::StrFormat("%s: junction %s: incoming road %s does not link to the junction; "
                               "its nearer end is used",
                               At(c), junction_id, in.id));
        }
      }
      for (pugi::xml_node ll = c.child("laneLink"); ll; ll = ll.next_sibling("laneLink")) {
        const auto from = base::ParseInt(ll.attribute("from").value());
        const auto to = base::ParseInt(ll.attribute("to").value());
        if (!from || !to) {
          Warn(absl::StrFormat("%s: junction %s: laneLink from '%s' to '%s' are not lane ids; "
                               "ignored",
                               At(ll), junction_id, ll.attribute("from").value(),
                               ll.attribute("to").value()));
          continue;
        }
        Connect({incoming->second, in_end ? in.sections.size() - 1 : 0, *from, in_end},
                {connecting->second, via_end ? via.sections.size() - 1 : 0, *to, via_end}, ll);
      }
    }
  }
}

void OpenDriveReader::BuildNeighbours() {
  std::vector<LaneRelation> found;
  for (const RoadDef& road : roads_) {
    for (const SectionDef& sec : road.sections) {
      for (const auto* side : {&sec.left, &sec.right}) {
        for (const LaneDef& lane : *side) {
          if (lane.lane_index < 0) continue;
          // Neighbours at larger and smaller t; the centre lane (id 0) is not one.
          const int up = lane.id == -1 ? 1 : lane.id + 1;
          const int down = lane.id == 1 ? -1 : lane.id - 1;
          const bool forward = Forward(road, lane);
          for (const int other_id : {up, down}) {
            const LaneDef* other = sec.Find(other_id);
            if (other == nullptr || other->lane_index < 0) continue;
            // Travelling with s, larger t is on the left; against s, on the right.
            const bool on_left = (other_id == up) == forward;
            found.push_back({lane.lane_index, other->lane_index,
                             on_left ? LaneRelationType::kLeft : LaneRelationType::kRight,
                             Forward(road, *other) == forward, false});
          }
        }
      }
    }
  }
  std::sort(found.begin(), found.end(), [](const LaneRelation& x, const LaneRelation& y) {
    return std::tuple(static_cast<int>(x.type), x.from, x.to) <
           std::tuple(static_cast<int>(y.type), y.from, y.to);
  });
  graph_.relations.insert(graph_.relations.end(), found.begin(), found.end());
}

absl::StatusOr<LaneGraph> OpenDriveReader::Run() {
  if (base::TrimWhitespace(bytes_).empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: the file is empty", file_));
  }
  pugi::xml_document doc;
  // No parse_eol: node offsets stay file offsets, for line numbers.
  constexpr unsigned kParseOptions = pugi::parse_cdata | pugi::parse_escapes;
  const pugi::xml_parse_result result =
      doc.load_buffer(bytes_.data(), bytes_.size(), kParseOptions, pugi::encoding_utf8);
  if (!result) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s:%d: XML parse error: %s", file_,
        LineOfOffset(bytes_, static_cast<size_t>(std::max<ptrdiff_t>(0, result.offset))),
        result.description()));
  }
  const pugi::xml_node root = doc.document_element();
  if (!Is(root, "OpenDRIVE")) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: root element is <%s>, expected <OpenDRIVE> (not an OpenDRIVE file)", file_,
        root.name()));
  }
  if (auto s = ReadHeader(root.child("header")); !s.ok()) return s;
  for (pugi::xml_node r = root.child("road"); r; r = r.next_sibling("road")) {
    if (auto s = ReadRoad(r); !s.ok()) return s;
  }
  if (roads_.empty()) return absl::InvalidArgumentError(absl::StrFormat("%s: no <road>", file_));
  for (RoadDef& road : roads_) {
    if (auto s = BuildLanes(road); !s.ok()) return s;
  }
  if (skipped_lanes_ > 0) {
    std::string detail;
    for (const auto& [type, count] : skipped_types_) {
      detail += absl::StrFormat("%s%s %d", detail.empty() ? "" : ", ", type, count);
    }
    Warn(absl::StrFormat("skipped %d lanes that are not for vehicles (%s)", skipped_lanes_, detail));
  }
  if (graph_.lanes.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: the map has no vehicle lanes (%d lanes skipped)", file_, skipped_lanes_));
  }
  LinkWithinRoads();
  LinkJunctions(root);
  std::sort(graph_.relations.begin(), graph_.relations.end(),
            [](const LaneRelation& x, const LaneRelation& y) {
              return std::pair(x.from, x.to) < std::pair(y.from, y.to);
            });
  BuildNeighbours();
  if (links_to_skipped_ > 0) {
    Warn(absl::StrFormat("%d link(s) between a vehicle lane and a skipped lane dropped",
                         links_to_skipped_));
  }
  if (dangling_links_ + wrong_way_links_ > 0) {
    Warn(absl::StrFormat("%d dangling and %d wrong-way link(s) ignored", dangling_links_,
                         wrong_way_links_));
  }
  if (self_links_ > 0) {
    Warn(absl::StrFormat("%d lane(s) link to themselves (a road looping onto itself); no "
                         "relation kept for them",
                         self_links_));
  }
  if (points_outside_box_ > 0) {
    Warn(absl::StrFormat("%d reference-line sample(s) lie outside the header's north/south/east/"
                         "west box",
                         points_outside_box_));
  }

  MapFrame& frame = graph_.frame;
  frame.kind = "local";
  frame.origin_x = offset_x_;
  frame.origin_y = offset_y_;
  const std::string name = map_name_.empty() ? FileStem(file_) : map_name_;
  frame.description = absl::StrFormat("OpenDRIVE %s '%s', the file's inertial frame", version_, name);
  if (offset_x_ != 0.0 || offset_y_ != 0.0 || offset_hdg_ != 0.0) {
    frame.description += absl::StrFormat(
        " rotated by the header offset hdg %.9g rad; x, y + (%.9g, %.9g) are the projected "
        "coordinates",
        offset_hdg_, offset_x_, offset_y_);
  }
  if (!geo_reference_.empty()) {
    frame.proj_definition = geo_reference_;
    frame.description += absl::StrFormat(" (geoReference %s)", geo_reference_);
    // Kept verbatim either way; a string PROJ rejects is worth a warning.
    PJ_CONTEXT* context = proj_context_create();
    if (context != nullptr) {
      proj_log_level(context, PJ_LOG_NONE);
      PJ* pj = proj_create(context, geo_reference_.c_str());
      if (pj == nullptr) {
        Warn(absl::StrFormat("header: PROJ does not accept the geoReference '%s' (%s); kept as "
                             "written",
                             geo_reference_,
                             proj_context_errno_string(context, proj_context_errno(context))));
      } else {
        proj_destroy(pj);
      }
      proj_context_destroy(context);
    }
  }
  return std::move(graph_);
}

}  // namespace

absl::StatusOr<LaneGraph> ImportOpenDrive(std::string_view bytes, std::string_view file_name,
                                          const ImportOptions& /*options*/) {
  // pugixml reports errors by value; only an allocation failure could throw,
  // and the importer contract forbids that escaping.
  try {
    OpenDriveReader reader(bytes, file_name);
    return reader.Run();
  } catch (const std::exception& e) {
    return absl::InternalError(
        absl::StrFormat("%s: OpenDRIVE import failed: %s", file_name, e.what()));
  }
}

}  // namespace lanercnn::mapdb
