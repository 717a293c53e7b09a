// Private geometry helpers shared by the Argoverse 1 and Argoverse 2 importers:
// headings, nearest points on polylines, turn inference, city names in file names.
#ifndef LANERCNN_MAPDB_SRC_ARGOVERSE_GEOMETRY_H_
#define LANERCNN_MAPDB_SRC_ARGOVERSE_GEOMETRY_H_

#include <cstddef>
#include <string>
#include <string_view>

#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::mapdb::argoverse {

// Heading change (degrees) beyond which a lane counts as a left/right turn.
inline constexpr double kTurnThresholdDeg = 30.0;

// Absolute difference of two headings (radians), in [0, pi].
double HeadingDifference(double a, double b);

// A point on a polyline: where, the heading of the segment it lies on, and
// whether it is clamped to the polyline's first or last vertex.
struct PolylinePoint {
  Point2 point;
  double heading = 0.0;
  double distance = 0.0;  // From the query point (NearestPoint only).
  bool at_start = false;
  bool at_end = false;
};

// The point at half the polyline's arc length. `line` has >= 2 points.
PolylinePoint PointAtHalfLength(const Polyline& line);

// The nearest point of segment `i` (points i, i+1) of `line` to `q`.
PolylinePoint NearestPointOnSegment(const Polyline& line, size_t i, Point2 q);

// The nearest point of `line` to `q`. `line` has >= 2 points.
PolylinePoint NearestPoint(const Polyline& line, Point2 q);

// Total signed heading change along the polyline (radians, counter-clockwise
// positive), summed segment to segment so that a U-turn reads as ~pi rather
// than wrapping. Zero-length segments are skipped.
double TotalTurning(const Polyline& line);

// kLeft above +kTurnThresholdDeg of total turning, kRight below -30 deg,
// else kStraight; kUnknown for a line with no extent.
TurnDirection InferTurn(const Polyline& line);

// True when two lanes drive the same way: the heading of `a` at its half
// length and the heading of `b` at its point nearest to that point differ by
// less than 90 degrees.
bool SameDirection(const Polyline& a, const Polyline& b);

// The file's base name (no directories).
std::string_view BaseName(std::string_view path);

}  // namespace lanercnn::mapdb::argoverse

#endif  // LANERCNN_MAPDB_SRC_ARGOVERSE_GEOMETRY_H_
