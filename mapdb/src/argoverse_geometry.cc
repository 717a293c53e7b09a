// Private geometry helpers shared by the Argoverse importers.
#include "argoverse_geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace lanercnn::mapdb::argoverse {

namespace {

double SegmentHeading(const Point2& a, const Point2& b) { return std::atan2(b.y - a.y, b.x - a.x); }

// Signed a - b wrapped into (-pi, pi].
double WrappedDelta(double a, double b) {
  double d = std::remainder(a - b, 2.0 * std::numbers::pi);
  if (d <= -std::numbers::pi) d += 2.0 * std::numbers::pi;
  return d;
}

}  // namespace

double HeadingDifference(double a, double b) { return std::abs(WrappedDelta(a, b)); }

PolylinePoint PointAtHalfLength(const Polyline& line) {
  const double half = 0.5 * PolylineLength(line);
  double walked = 0.0;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const double len = std::hypot(line[i + 1].x - line[i].x, line[i + 1].y - line[i].y);
    if (len <= 0.0) continue;
    if (walked + len >= half || i + 2 == line.size()) {
      const double t = std::clamp((half - walked) / len, 0.0, 1.0);
      PolylinePoint p;
      p.point = {line[i].x + t * (line[i + 1].x - line[i].x),
                 line[i].y + t * (line[i + 1].y - line[i].y)};
      p.heading = SegmentHeading(line[i], line[i + 1]);
      return p;
    }
    walked += len;
  }
  PolylinePoint p;
  p.point = line.front();
  return p;
}

PolylinePoint NearestPointOnSegment(const Polyline& line, size_t i, Point2 q) {
  const Point2& a = line[i];
  const Point2& b = line[i + 1];
  const double dx = b.x - a.x;
  const double dy = b.y - a.y;
  const double len2 = dx * dx + dy * dy;
  double t = len2 > 0.0 ? ((q.x - a.x) * dx + (q.y - a.y) * dy) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  PolylinePoint p;
  p.point = {a.x + t * dx, a.y + t * dy};
  p.heading = std::atan2(dy, dx);
  p.distance = std::hypot(q.x - p.point.x, q.y - p.point.y);
  p.at_start = i == 0 && t <= 0.0;
  p.at_end = i + 2 == line.size() && t >= 1.0;
  return p;
}

PolylinePoint NearestPoint(const Polyline& line, Point2 q) {
  PolylinePoint best;
  best.distance = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    // Zero-length segments carry no heading; a neighbouring segment covers the point.
    if (line[i] == line[i + 1] && line.size() > 2) continue;
    const PolylinePoint p = NearestPointOnSegment(line, i, q);
    if (p.distance < best.distance) best = p;
  }
  return best;
}

double TotalTurning(const Polyline& line) {
  double total = 0.0;
  bool have_previous = false;
  double previous = 0.0;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    if (line[i] == line[i + 1]) continue;
    const double h = SegmentHeading(line[i], line[i + 1]);
    if (have_previous) total += WrappedDelta(h, previous);
    previous = h;
    have_previous = true;
  }
  return total;
}

TurnDirection InferTurn(const Polyline& line) {
  if (line.size() < 2 || PolylineLength(line) <= 0.0) return TurnDirection::kUnknown;
  const double turn_deg = TotalTurning(line) * 180.0 / std::numbers::pi;
  if (turn_deg > kTurnThresholdDeg) return TurnDirection::kLeft;
  if (turn_deg < -kTurnThresholdDeg) return TurnDirection::kRight;
  return TurnDirection::kStraight;
}

bool SameDirection(const Polyline& a, const Polyline& b) {
  const PolylinePoint mid = PointAtHalfLength(a);
  const PolylinePoint near = NearestPoint(b, mid.point);
  return HeadingDifference(mid.heading, near.heading) < 0.5 * std::numbers::pi;
}

std::string_view BaseName(std::string_view path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string_view::npos ? path : path.substr(slash + 1);
}

}  // namespace lanercnn::mapdb::argoverse
