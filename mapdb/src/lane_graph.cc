#include "lanercnn/mapdb/lane_graph.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"

namespace lanercnn::mapdb {

std::string_view TurnDirectionName(TurnDirection t) {
  switch (t) {
    case TurnDirection::kStraight: return "straight";
    case TurnDirection::kLeft: return "left";
    case TurnDirection::kRight: return "right";
    case TurnDirection::kUnknown: break;
  }
  return "unknown";
}

std::string_view TrafficControlName(TrafficControl c) {
  switch (c) {
    case TrafficControl::kNone: return "none";
    case TrafficControl::kStopSign: return "stop_sign";
    case TrafficControl::kYield: return "yield";
    case TrafficControl::kTrafficLight: return "traffic_light";
    case TrafficControl::kAllWayStop: return "all_way_stop";
    case TrafficControl::kUnknown: break;
  }
  return "unknown";
}

std::string_view LaneTypeName(LaneType t) {
  switch (t) {
    case LaneType::kVehicle: return "vehicle";
    case LaneType::kBus: return "bus";
    case LaneType::kBike: return "bike";
    case LaneType::kHighway: return "highway";
    case LaneType::kUnknown: break;
  }
  return "unknown";
}

std::string_view LaneRelationTypeName(LaneRelationType t) {
  switch (t) {
    case LaneRelationType::kSuccessor: return "successor";
    case LaneRelationType::kLeft: return "left";
    case LaneRelationType::kRight: return "right";
  }
  return "unknown";
}

int64_t LaneGraph::inferred_relation_count() const {
  return std::count_if(relations.begin(), relations.end(),
                       [](const LaneRelation& r) { return r.inferred; });
}

double PolylineLength(const Polyline& line) {
  double length = 0.0;
  for (size_t i = 1; i < line.size(); ++i) {
    length += std::hypot(line[i].x - line[i - 1].x, line[i].y - line[i - 1].y);
  }
  return length;
}

namespace {

absl::Status CheckFinite(const Polyline& line, std::string_view source, const Lane& lane,
                         std::string_view what) {
  for (size_t i = 0; i < line.size(); ++i) {
    if (!std::isfinite(line[i].x) || !std::isfinite(line[i].y)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: lane %s: %s point %d is not finite (%g, %g)", source, lane.source_id, what, i,
          line[i].x, line[i].y));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateLaneGraph(const LaneGraph& graph, std::string_view source) {
  if (graph.lanes.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: the map has no lanes", source));
  }
  for (const Lane& lane : graph.lanes) {
    if (auto s = CheckFinite(lane.centerline, source, lane, "centerline"); !s.ok()) return s;
    if (auto s = CheckFinite(lane.left_boundary, source, lane, "left boundary"); !s.ok()) return s;
    if (auto s = CheckFinite(lane.right_boundary, source, lane, "right boundary"); !s.ok()) return s;
    const double length = PolylineLength(lane.centerline);
    if (lane.centerline.size() < 2 || length <= 0.0) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: lane %s: centerline has zero length (%d points)", source, lane.source_id,
          lane.centerline.size()));
    }
    if (length > kMaxLaneLengthM) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: lane %s: centerline is %.6g m long, more than the %.6g m a lane may be (a "
          "coordinate is likely wrong)",
          source, lane.source_id, length, kMaxLaneLengthM));
    }
  }
  const auto n = static_cast<int32_t>(graph.lanes.size());
  for (const LaneRelation& r : graph.relations) {
    if (r.from < 0 || r.from >= n || r.to < 0 || r.to >= n) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: %s relation %d -> %d refers to a lane index outside [0, %d)", source,
          LaneRelationTypeName(r.type), r.from, r.to, n));
    }
  }
  return absl::OkStatus();
}

Polyline RemoveDuplicatePoints(const Polyline& line, double epsilon) {
  Polyline out;
  out.reserve(line.size());
  for (const Point2& p : line) {
    if (out.empty() || std::hypot(p.x - out.back().x, p.y - out.back().y) > epsilon) {
      out.push_back(p);
    }
  }
  return out;
}

namespace {

// The point at arc-length fraction `t` in [0, 1] of `line`, given its
// cumulative arc lengths.
Point2 PointAtFraction(const Polyline& line, const std::vector<double>& cumulative, double t) {
  const double total = cumulative.back();
  const double target = t * total;
  auto it = std::lower_bound(cumulative.begin(), cumulative.end(), target);
  if (it == cumulative.begin()) return line.front();
  if (it == cumulative.end()) return line.back();
  const size_t i = static_cast<size_t>(it - cumulative.begin());
  const double span = cumulative[i] - cumulative[i - 1];
  const double a = span > 0 ? (target - cumulative[i - 1]) / span : 0.0;
  return {line[i - 1].x + a * (line[i].x - line[i - 1].x),
          line[i - 1].y + a * (line[i].y - line[i - 1].y)};
}

std::vector<double> CumulativeLengths(const Polyline& line) {
  std::vector<double> c(line.size(), 0.0);
  for (size_t i = 1; i < line.size(); ++i) {
    c[i] = c[i - 1] + std::hypot(line[i].x - line[i - 1].x, line[i].y - line[i - 1].y);
  }
  return c;
}

}  // namespace

Polyline CenterlineFromBounds(const Polyline& left, const Polyline& right, int num_points) {
  if (left.size() < 2 || right.size() < 2) return {};
  if (num_points <= 0) {
    num_points = static_cast<int>(std::max(left.size(), right.size()));
    num_points = std::max(num_points, 2);
  }
  const auto cl = CumulativeLengths(left);
  const auto cr = CumulativeLengths(right);
  Polyline center;
  center.reserve(num_points);
  for (int i = 0; i < num_points; ++i) {
    const double t = static_cast<double>(i) / (num_points - 1);
    const Point2 a = cl.back() > 0 ? PointAtFraction(left, cl, t) : left.front();
    const Point2 b = cr.back() > 0 ? PointAtFraction(right, cr, t) : right.front();
    center.push_back({0.5 * (a.x + b.x), 0.5 * (a.y + b.y)});
  }
  return center;
}

}  // namespace lanercnn::mapdb
