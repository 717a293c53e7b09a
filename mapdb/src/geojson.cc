#include "lanercnn/mapdb/geojson.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "geo_projector.h"
#include "lanelet2_utm.h"

namespace lanercnn::mapdb {

absl::StatusOr<std::string> LaneGraphToGeoJson(const MapInfo& info, const LaneGraph& graph,
                                               const GeoJsonOptions& options) {
  const bool geo_kind = geo::IsGeoFrameKind(graph.frame.kind);
  const bool geodetic = !options.local_coordinates && (graph.frame.kind == "utm" || geo_kind);
  std::optional<lanelet2::UtmProjector> projector;
  // MGRS, LocalCartesian and TransverseMercator maps go back through the
  // GeographicLib projector that made them, so the lanes land where they were.
  std::optional<geo::GeoProjector> geo_projector;
  if (geodetic && geo_kind) {
    auto p = geo::GeoProjector::Create(graph.frame);
    if (!p.ok()) return p.status();
    geo_projector.emplace(std::move(*p));
  } else if (geodetic) {
    auto p = lanelet2::UtmProjector::Create(graph.frame.utm_zone, graph.frame.utm_north);
    if (!p.ok()) return p.status();
    projector.emplace(std::move(*p));
  }
  auto coordinates = [&](const Polyline& line) -> absl::StatusOr<nlohmann::json> {
    nlohmann::json coords = nlohmann::json::array();
    for (const Point2& pt : line) {
      if (geo_projector) {
        auto ll = geo_projector->Inverse(pt);
        if (!ll.ok()) return ll.status();
        coords.push_back({ll->lon, ll->lat});
      } else if (projector) {
        auto ll = projector->Inverse(pt.x + graph.frame.origin_x, pt.y + graph.frame.origin_y);
        if (!ll.ok()) return ll.status();
        coords.push_back({ll->lon, ll->lat});
      } else {
        coords.push_back({pt.x, pt.y});
      }
    }
    return coords;
  };

  std::vector<std::vector<std::string>> succ(graph.lanes.size()), pred(graph.lanes.size()),
      left(graph.lanes.size()), right(graph.lanes.size());
  for (const LaneRelation& r : graph.relations) {
    const std::string& to = graph.lanes[r.to].source_id;
    switch (r.type) {
      case LaneRelationType::kSuccessor:
        succ[r.from].push_back(to);
        pred[r.to].push_back(graph.lanes[r.from].source_id);
        break;
      case LaneRelationType::kLeft: left[r.from].push_back(to); break;
      case LaneRelationType::kRight: right[r.from].push_back(to); break;
    }
  }
  nlohmann::json features = nlohmann::json::array();
  for (size_t i = 0; i < graph.lanes.size(); ++i) {
    const Lane& lane = graph.lanes[i];
    auto coords = coordinates(lane.centerline);
    if (!coords.ok()) return coords.status();
    nlohmann::json props = {
        {"kind", "centerline"},
        {"lane_index", i},
        {"source_id", lane.source_id},
        {"turn", TurnDirectionName(lane.attributes.turn)},
        {"is_intersection", lane.attributes.is_intersection},
        {"traffic_control", TrafficControlName(lane.attributes.traffic_control)},
        {"lane_type", LaneTypeName(lane.attributes.lane_type)},
        {"length_m", PolylineLength(lane.centerline)},
        {"successors", succ[i]},
        {"predecessors", pred[i]},
        {"left_neighbors", left[i]},
        {"right_neighbors", right[i]}};
    if (lane.attributes.speed_limit_mps) props["speed_limit_mps"] = *lane.attributes.speed_limit_mps;
    features.push_back({{"type", "Feature"},
                        {"geometry", {{"type", "LineString"}, {"coordinates", *coords}}},
                        {"properties", props}});
    if (options.include_boundaries) {
      for (const auto& [name, line] : {std::pair{"left_boundary", &lane.left_boundary},
                                       std::pair{"right_boundary", &lane.right_boundary}}) {
        if (line->size() < 2) continue;
        auto b = coordinates(*line);
        if (!b.ok()) return b.status();
        features.push_back({{"type", "Feature"},
                            {"geometry", {{"type", "LineString"}, {"coordinates", *b}}},
                            {"properties", {{"kind", name}, {"source_id", lane.source_id}}}});
      }
    }
  }
  nlohmann::json doc = {
      {"type", "FeatureCollection"},
      {"lanercnn",
       {{"map_id", info.map_id},
        {"version", info.version},
        {"coordinates", geodetic ? "WGS84 lon/lat" : "local metric frame (metres)"},
        {"frame", graph.frame.description}}},
      {"features", features}};
  return doc.dump();
}

}  // namespace lanercnn::mapdb
