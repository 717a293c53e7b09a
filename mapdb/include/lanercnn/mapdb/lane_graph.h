// The canonical lane graph: what every importer produces and the store keeps.
//
// A LaneGraph is a set of lanes (a centreline polyline in the map's local
// metric frame, optional boundaries and attributes) and the lane-level
// relations between them. Relations refer to lanes by their index in
// `LaneGraph::lanes`. Predecessors are not stored: a predecessor relation is
// the reverse of a successor relation, so the two can never disagree.
// Left/right neighbour relations carry whether the neighbour drives the same
// way (only same-direction neighbours become LaneGCN left/right node edges).
//
// Promises: after ValidateLaneGraph() returns OK every coordinate is finite,
// every centreline has at least two distinct points and is at most
// kMaxLaneLengthM long, and every relation index is in range.
#ifndef LANERCNN_MAPDB_LANE_GRAPH_H_
#define LANERCNN_MAPDB_LANE_GRAPH_H_

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"

namespace lanercnn::mapdb {

struct Point2 {
  double x = 0.0;
  double y = 0.0;
  friend bool operator==(const Point2&, const Point2&) = default;
};
using Polyline = std::vector<Point2>;

enum class TurnDirection : int { kUnknown = 0, kStraight = 1, kLeft = 2, kRight = 3 };
enum class TrafficControl : int {
  kUnknown = 0, kNone = 1, kStopSign = 2, kYield = 3, kTrafficLight = 4, kAllWayStop = 5
};
enum class LaneType : int { kUnknown = 0, kVehicle = 1, kBus = 2, kBike = 3, kHighway = 4 };

std::string_view TurnDirectionName(TurnDirection t);
std::string_view TrafficControlName(TrafficControl c);
std::string_view LaneTypeName(LaneType t);

struct LaneAttributes {
  TurnDirection turn = TurnDirection::kUnknown;
  bool is_intersection = false;
  TrafficControl traffic_control = TrafficControl::kUnknown;
  LaneType lane_type = LaneType::kUnknown;
  std::optional<double> speed_limit_mps;
};

struct Lane {
  std::string source_id;  // The lane's id in the source file (lanelet id, AV lane id).
  Polyline centerline;    // Driving direction: first point to last.
  Polyline left_boundary;   // Optional; empty when the source has none.
  Polyline right_boundary;  // Optional.
  LaneAttributes attributes;
};

enum class LaneRelationType : int { kSuccessor = 0, kLeft = 1, kRight = 2 };
std::string_view LaneRelationTypeName(LaneRelationType t);

struct LaneRelation {
  int32_t from = 0;  // Index into LaneGraph::lanes.
  int32_t to = 0;    // `to` is from's successor / left / right neighbour.
  LaneRelationType type = LaneRelationType::kSuccessor;
  bool same_direction = true;  // For kLeft/kRight: neighbour drives the same way.
  bool inferred = false;       // True when the importer inferred it from geometry.
  friend bool operator==(const LaneRelation&, const LaneRelation&) = default;
};

// How the map's local metric frame relates to the world.
struct MapFrame {
  // "utm": x, y = UTM(lat, lon) in `utm_zone` minus (origin_x, origin_y).
  // "mgrs": as "utm", (origin_x, origin_y) being the south-west corner of
  // the MGRS 100 km square `mgrs_grid` (Autoware's MGRS projector).
  // "local_cartesian": east, north of GeographicLib's LocalCartesian at
  // (origin_lat, origin_lon, origin_alt); origin_x = origin_y = 0.
  // "transverse_mercator": GeographicLib's TransverseMercatorExact with UTM's
  // scale on the meridian origin_lon, minus (origin_x, origin_y) = TM(origin).
  // "local": the source was already metric. Its geo-reference, when it has
  // one (OpenDRIVE's <geoReference>), is proj_definition, and x, y plus
  // (origin_x, origin_y) are coordinates in that projection.
  std::string kind = "local";
  int utm_zone = 0;
  bool utm_north = true;
  double origin_x = 0.0;  // UTM easting/northing subtracted from projected points.
  double origin_y = 0.0;
  std::optional<double> origin_lat;  // The geodetic point whose projection is the origin.
  std::optional<double> origin_lon;
  std::optional<double> origin_alt;  // "local_cartesian": the tangent plane's height, metres.
  std::string mgrs_grid;             // "mgrs": the 100 km square, e.g. "54SUE".
  std::string vertical_datum;        // As given (Autoware's vertical_datum), else empty.
  std::string proj_definition;  // PROJ string of the projection ("utm"; "local" when known).
  std::string description;      // Human-readable, e.g. "INTERACTION LL2XYProjector(0,0)".
};

struct LaneGraph {
  std::vector<Lane> lanes;
  std::vector<LaneRelation> relations;
  MapFrame frame;
  // Problems the importer tolerated (dangling references outside a map crop,
  // dropped degenerate lanes, ...). Each names the element it is about.
  std::vector<std::string> warnings;
  int64_t inferred_relation_count() const;
};

// Length of a polyline in metres.
double PolylineLength(const Polyline& line);

// The longest centreline a map may have. Real lanes are metres to a few
// kilometres; a fuzzed Argoverse 1 file with one coordinate of 1e8 m made the
// 1 m segmentation build 10^8 segments (a hang), so such maps are refused.
inline constexpr double kMaxLaneLengthM = 50'000.0;

// Checks the promises in the header comment. `source` names the file in errors.
absl::Status ValidateLaneGraph(const LaneGraph& graph, std::string_view source);

// Removes consecutive duplicate points (closer than `epsilon`).
Polyline RemoveDuplicatePoints(const Polyline& line, double epsilon = 1e-6);

// Centreline of a lane from its two boundaries: both are resampled at the same
// arc-length fractions and averaged. Both boundaries must run in the driving
// direction and have at least two points.
Polyline CenterlineFromBounds(const Polyline& left, const Polyline& right, int num_points = 0);

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_LANE_GRAPH_H_
