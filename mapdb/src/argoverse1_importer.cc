// Argoverse 1 centerline CSV importer: {PIT,MIA}_lane_centerlines.csv
// (lane_id,point_idx,x,y) -> LaneGraph, with the topology inferred.
//
// The CSV (converted from a pickle of the AV1 vector map) holds centerlines
// only: no successors, neighbours, intersection or turn flags. Everything but
// the geometry is therefore inferred, and every relation is marked inferred:
//  - successor: lane A's last point within av1_successor_join_m of lane B's
//    first point (AV1 lanes are cut so that connected lanes share end points),
//    unless the heading reverses across the joint;
//  - left/right: at A's half length, the nearest point of a same-direction lane
//    that overlaps A longitudinally, on A's left/right within
//    av1_neighbor_max_distance_m laterally; the nearest one per side; never
//    between two intersection lanes;
//  - is_intersection: the lane is one branch of a split or a merge (its
//    predecessor has >= 2 successors or its successor has >= 2 predecessors);
//  - turn: the centerline's total heading change beyond +-30 degrees.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <numbers>
#include <string>
#include <string_view>
#include <tuple>
#include <unordered_map>
#include <utility>
#include <vector>

// Boost 1.74's geometry pulls in a header it has itself deprecated; the note is noise.
#ifndef BOOST_ALLOW_DEPRECATED_HEADERS
#define BOOST_ALLOW_DEPRECATED_HEADERS
#endif
#include <boost/geometry.hpp>
#include <boost/geometry/index/rtree.hpp>

#include "absl/strings/str_format.h"
#include "argoverse_geometry.h"
#include "lanercnn/mapdb/importer.h"

namespace lanercnn::mapdb {

namespace {

namespace bg = boost::geometry;
namespace bgi = boost::geometry::index;

constexpr std::string_view kHeader = "lane_id,point_idx,x,y";

// Neighbour candidates closer than this laterally are overlapping or merging
// lanes (a fork's two branches near the split), not side-by-side lanes.
constexpr double kMinNeighborLateralM = 1.0;

// An end-to-start join that reverses the heading is not a drivable successor:
// in PIT 7 % of the 5 cm joins are a lane meeting the start of the lane that
// drives back the other way (nearly all 150-180 deg); every other join turns by
// under 60 deg (U-turns are lanes of their own, not joints).
constexpr double kMaxSuccessorJoinTurnDeg = 90.0;

struct CsvLane {
  std::string id;
  Polyline points;
  int first_line = 0;
};

std::string Quoted(std::string_view field) {
  constexpr size_t kMax = 40;
  if (field.size() > kMax) return absl::StrFormat("'%s...'", field.substr(0, kMax));
  return absl::StrFormat("'%s'", field);
}

absl::Status RowError(std::string_view file_name, int line, std::string_view what) {
  return absl::InvalidArgumentError(absl::StrFormat("%s: line %d: %s", file_name, line, what));
}

absl::Status ParseDouble(std::string_view field, std::string_view name, std::string_view file_name,
                         int line, double& out) {
  const char* end = field.data() + field.size();
  const auto [ptr, ec] = std::from_chars(field.data(), end, out);
  if (field.empty() || ec != std::errc() || ptr != end) {
    return RowError(file_name, line,
                    absl::StrFormat("field %s: %s is not a number", name, Quoted(field)));
  }
  if (!std::isfinite(out)) {
    return RowError(file_name, line,
                    absl::StrFormat("field %s: %s is not a finite number", name, Quoted(field)));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<CsvLane>> ParseCsv(std::string_view bytes, std::string_view file_name) {
  if (bytes.starts_with("\xEF\xBB\xBF")) bytes.remove_prefix(3);
  if (bytes.find_first_not_of(" \t\r\n") == std::string_view::npos) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: the file is empty", file_name));
  }
  std::vector<CsvLane> lanes;
  std::unordered_map<std::string, size_t> index;
  size_t pos = 0;
  int line = 0;
  while (pos < bytes.size()) {
    size_t eol = bytes.find('\n', pos);
    if (eol == std::string_view::npos) eol = bytes.size();
    std::string_view row = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    ++line;
    if (row.ends_with('\r')) row.remove_suffix(1);
    if (line == 1) {
      if (row != kHeader) {
        return RowError(file_name, 1,
                        absl::StrFormat("expected the header '%s', got %s (not an Argoverse 1 "
                                        "centerline CSV)",
                                        kHeader, Quoted(row)));
      }
      continue;
    }
    if (row.empty()) continue;  // Blank lines (a trailing one above all) carry nothing.

    std::string_view fields[4];
    int count = 0;
    size_t start = 0;
    while (true) {
      const size_t comma = row.find(',', start);
      const std::string_view f =
          row.substr(start, comma == std::string_view::npos ? row.npos : comma - start);
      if (count < 4) fields[count] = f;
      ++count;
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (count != 4) {
      return RowError(file_name, line,
                      absl::StrFormat("expected 4 fields (%s), got %d", kHeader, count));
    }
    const std::string_view lane_id = fields[0];
    if (lane_id.empty()) return RowError(file_name, line, "field lane_id is empty");

    int64_t point_idx = 0;
    {
      const char* end = fields[1].data() + fields[1].size();
      const auto [ptr, ec] = std::from_chars(fields[1].data(), end, point_idx);
      if (fields[1].empty() || ec != std::errc() || ptr != end) {
        return RowError(file_name, line,
                        absl::StrFormat("field point_idx: %s is not an integer",
                                        Quoted(fields[1])));
      }
    }
    Point2 p;
    if (auto s = ParseDouble(fields[2], "x", file_name, line, p.x); !s.ok()) return s;
    if (auto s = ParseDouble(fields[3], "y", file_name, line, p.y); !s.ok()) return s;

    auto [it, inserted] = index.try_emplace(std::string(lane_id), lanes.size());
    if (inserted) lanes.push_back({std::string(lane_id), {}, line});
    CsvLane& lane = lanes[it->second];
    const auto expected = static_cast<int64_t>(lane.points.size());
    if (point_idx != expected) {
      return RowError(file_name, line,
                      absl::StrFormat("field point_idx: lane %s expects point %d, got %d (points "
                                      "of a lane must be numbered 0, 1, 2, ...)",
                                      lane_id, expected, point_idx));
    }
    lane.points.push_back(p);
  }
  if (lanes.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: the file has a header but no rows", file_name));
  }
  return lanes;
}

// "…/PIT_lane_centerlines.csv" -> "PIT".
std::string CityFromFileName(std::string_view file_name) {
  const std::string_view base = argoverse::BaseName(file_name);
  const size_t marker = base.find("_lane_centerlines");
  if (marker == std::string_view::npos || marker == 0) return "";
  const std::string_view before = base.substr(0, marker);
  const size_t underscore = before.find_last_of('_');
  return std::string(underscore == std::string_view::npos ? before : before.substr(underscore + 1));
}

// Uniform grid over lane start points: a successor join is a fixed-radius
// query, so a hash of cells one radius wide answers it in O(1).
class StartPointGrid {
 public:
  StartPointGrid(const std::vector<Lane>& lanes, double cell) : cell_(cell) {
    for (int32_t i = 0; i < static_cast<int32_t>(lanes.size()); ++i) {
      cells_[Key(Cell(lanes[i].centerline.front().x), Cell(lanes[i].centerline.front().y))]
          .push_back(i);
    }
  }

  template <typename Fn>
  void ForEachNear(Point2 p, Fn&& fn) const {
    const int64_t cx = Cell(p.x);
    const int64_t cy = Cell(p.y);
    for (int64_t dx = -1; dx <= 1; ++dx) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        const auto it = cells_.find(Key(cx + dx, cy + dy));
        if (it == cells_.end()) continue;
        for (int32_t i : it->second) fn(i);
      }
    }
  }

 private:
  int64_t Cell(double v) const {
    // Clamped so that absurd (but finite) coordinates cannot overflow the cast.
    return static_cast<int64_t>(std::floor(std::clamp(v / cell_, -1e15, 1e15)));
  }
  static uint64_t Key(int64_t x, int64_t y) {
    // Cells of real maps fit in 32 bits; a collision beyond that only costs a
    // distance test, never a wrong answer.
    return (static_cast<uint64_t>(x) << 32) ^ static_cast<uint64_t>(static_cast<uint32_t>(y));
  }

  double cell_;
  std::unordered_map<uint64_t, std::vector<int32_t>> cells_;
};

struct InferenceCounts {
  int successors = 0;
  int neighbours = 0;
  int lanes_without_successor = 0;
  int intersections = 0;
  int reversing_joins = 0;
};

// Heading of the first / last segment of non-zero length.
double StartHeading(const Polyline& line) {
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    if (line[i] != line[i + 1]) return std::atan2(line[i + 1].y - line[i].y, line[i + 1].x - line[i].x);
  }
  return 0.0;
}
double EndHeading(const Polyline& line) {
  for (size_t i = line.size() - 1; i > 0; --i) {
    if (line[i] != line[i - 1]) return std::atan2(line[i].y - line[i - 1].y, line[i].x - line[i - 1].x);
  }
  return 0.0;
}

InferenceCounts InferTopology(LaneGraph& graph, const ImportOptions& options) {
  const auto n = static_cast<int32_t>(graph.lanes.size());
  InferenceCounts counts;
  std::vector<int> successor_count(n, 0);
  std::vector<int> predecessor_count(n, 0);
  std::vector<std::vector<int32_t>> successors(n);

  // Successors: end point to start point.
  const double join = options.av1_successor_join_m;
  const double max_join_turn = kMaxSuccessorJoinTurnDeg * std::numbers::pi / 180.0;
  const StartPointGrid grid(graph.lanes, std::max(join, 1e-3));
  for (int32_t a = 0; a < n; ++a) {
    const Point2 end = graph.lanes[a].centerline.back();
    std::vector<int32_t>& found = successors[a];
    const double end_heading = EndHeading(graph.lanes[a].centerline);
    grid.ForEachNear(end, [&](int32_t b) {
      if (b == a) return;
      const Point2 start = graph.lanes[b].centerline.front();
      if (std::hypot(start.x - end.x, start.y - end.y) > join) return;
      if (argoverse::HeadingDifference(end_heading, StartHeading(graph.lanes[b].centerline)) >
          max_join_turn) {
        ++counts.reversing_joins;
        return;
      }
      found.push_back(b);
    });
    std::sort(found.begin(), found.end());
    for (int32_t b : found) {
      graph.relations.push_back({a, b, LaneRelationType::kSuccessor, true, /*inferred=*/true});
      ++successor_count[a];
      ++predecessor_count[b];
    }
    if (found.empty()) ++counts.lanes_without_successor;
  }
  counts.successors = static_cast<int>(graph.relations.size());

  // Attributes. AV1 cuts lanes at intersections, where one lane fans out into
  // several (or several merge into one); away from them lanes join one to one.
  for (int32_t a = 0; a < n; ++a) {
    LaneAttributes& attr = graph.lanes[a].attributes;
    attr.turn = argoverse::InferTurn(graph.lanes[a].centerline);
    for (int32_t b : successors[a]) {
      // a is one of b's several predecessors: a merge; b is one of a's several successors: a split.
      if (predecessor_count[b] >= 2) attr.is_intersection = true;
      if (successor_count[a] >= 2) graph.lanes[b].attributes.is_intersection = true;
    }
  }
  for (const Lane& lane : graph.lanes) counts.intersections += lane.attributes.is_intersection;

  // Neighbours: an R-tree over every centerline segment.
  using BPoint = bg::model::point<double, 2, bg::cs::cartesian>;
  using Box = bg::model::box<BPoint>;
  using Value = std::pair<Box, std::pair<int32_t, uint32_t>>;  // (lane, segment)
  std::vector<Value> values;
  for (int32_t b = 0; b < n; ++b) {
    const Polyline& line = graph.lanes[b].centerline;
    for (uint32_t k = 0; k + 1 < line.size(); ++k) {
      if (line[k] == line[k + 1]) continue;
      values.push_back({Box(BPoint(std::min(line[k].x, line[k + 1].x),
                                   std::min(line[k].y, line[k + 1].y)),
                            BPoint(std::max(line[k].x, line[k + 1].x),
                                   std::max(line[k].y, line[k + 1].y))),
                        {b, k}});
    }
  }
  const bgi::rtree<Value, bgi::rstar<16>> tree(values.begin(), values.end());
  std::vector<bool> in_intersection(n);
  for (int32_t a = 0; a < n; ++a) in_intersection[a] = graph.lanes[a].attributes.is_intersection;
  const double max_distance = options.av1_neighbor_max_distance_m;
  const double max_angle = options.av1_neighbor_max_angle_deg * std::numbers::pi / 180.0;

  std::vector<Value> hits;
  std::vector<std::pair<int32_t, argoverse::PolylinePoint>> nearest;  // per candidate lane
  for (int32_t a = 0; a < n; ++a) {
    const argoverse::PolylinePoint mid = argoverse::PointAtHalfLength(graph.lanes[a].centerline);
    const Point2 m = mid.point;
    hits.clear();
    tree.query(bgi::intersects(Box(BPoint(m.x - max_distance, m.y - max_distance),
                                   BPoint(m.x + max_distance, m.y + max_distance))),
               std::back_inserter(hits));
    nearest.clear();
    for (const Value& hit : hits) {
      const auto [b, k] = hit.second;
      if (b == a) continue;
      // Lanes crossing an intersection overlap and fan out side by side without
      // being lanes one can change into. Scored against the AV2 archives' true
      // neighbours (docs/importers.md), skipping these pairs raises precision
      // from 77 % to 91 % and lowers recall from 96 % to 89 %.
      if (in_intersection[a] && in_intersection[b]) continue;
      const argoverse::PolylinePoint p =
          argoverse::NearestPointOnSegment(graph.lanes[b].centerline, k, m);
      auto it = std::find_if(nearest.begin(), nearest.end(),
                             [b = b](const auto& e) { return e.first == b; });
      if (it == nearest.end()) nearest.push_back({b, p});
      else if (p.distance < it->second.distance) it->second = p;
    }
    const double cos_h = std::cos(mid.heading);
    const double sin_h = std::sin(mid.heading);
    int32_t best[2] = {-1, -1};  // left, right
    double best_distance[2] = {0.0, 0.0};
    for (const auto& [b, p] : nearest) {
      // Clamped to B's first or last point: B does not reach A's midpoint.
      if (p.at_start || p.at_end) continue;
      if (argoverse::HeadingDifference(mid.heading, p.heading) >= max_angle) continue;
      const double lateral = cos_h * (p.point.y - m.y) - sin_h * (p.point.x - m.x);
      if (std::abs(lateral) > max_distance || std::abs(lateral) < kMinNeighborLateralM) continue;
      const int side = lateral > 0.0 ? 0 : 1;
      if (best[side] < 0 || p.distance < best_distance[side] ||
          (p.distance == best_distance[side] && b < best[side])) {
        best[side] = b;
        best_distance[side] = p.distance;
      }
    }
    if (best[0] >= 0) {
      graph.relations.push_back({a, best[0], LaneRelationType::kLeft, true, true});
      ++counts.neighbours;
    }
    if (best[1] >= 0) {
      graph.relations.push_back({a, best[1], LaneRelationType::kRight, true, true});
      ++counts.neighbours;
    }
  }


  std::sort(graph.relations.begin(), graph.relations.end(),
            [](const LaneRelation& x, const LaneRelation& y) {
              return std::tie(x.from, x.type, x.to) < std::tie(y.from, y.type, y.to);
            });
  return counts;
}

absl::Status CheckOptions(const ImportOptions& o, std::string_view file_name) {
  auto bad = [&](std::string_view name, double v) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: import option %s = %g is out of range", file_name, name, v));
  };
  if (!std::isfinite(o.av1_successor_join_m) || o.av1_successor_join_m < 0.0)
    return bad("av1_successor_join_m", o.av1_successor_join_m);
  if (!std::isfinite(o.av1_neighbor_max_distance_m) || o.av1_neighbor_max_distance_m < 0.0)
    return bad("av1_neighbor_max_distance_m", o.av1_neighbor_max_distance_m);
  if (!std::isfinite(o.av1_neighbor_max_angle_deg) || o.av1_neighbor_max_angle_deg < 0.0 ||
      o.av1_neighbor_max_angle_deg > 180.0)
    return bad("av1_neighbor_max_angle_deg", o.av1_neighbor_max_angle_deg);
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<LaneGraph> ImportArgoverse1Csv(std::string_view bytes, std::string_view file_name,
                                              const ImportOptions& options) {
  if (auto s = CheckOptions(options, file_name); !s.ok()) return s;
  auto parsed = ParseCsv(bytes, file_name);
  if (!parsed.ok()) return parsed.status();

  LaneGraph graph;
  graph.frame.kind = "local";
  const std::string city = CityFromFileName(file_name);
  graph.frame.description =
      city.empty() ? "Argoverse 1 city frame" : absl::StrFormat("Argoverse 1 city frame %s", city);
  const std::string_view base = argoverse::BaseName(file_name);

  std::vector<std::string> degenerate;
  graph.lanes.reserve(parsed->size());
  for (CsvLane& raw : *parsed) {
    // AV1 has no references between lanes in this file, so a lane too short to
    // carry a direction can be dropped without leaving anything dangling.
    if (raw.points.size() < 2 || PolylineLength(raw.points) <= 0.0) {
      degenerate.push_back(absl::StrFormat("%s (line %d)", raw.id, raw.first_line));
      continue;
    }
    Lane lane;
    lane.source_id = std::move(raw.id);
    lane.centerline = std::move(raw.points);
    graph.lanes.push_back(std::move(lane));
  }
  if (graph.lanes.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: no lane has two distinct points", file_name));
  }
  if (!degenerate.empty()) {
    std::string list;
    for (size_t i = 0; i < degenerate.size() && i < 10; ++i) {
      list += (i ? ", " : "") + degenerate[i];
    }
    graph.warnings.push_back(absl::StrFormat(
        "%s: dropped %d lanes with fewer than two distinct points: %s%s", base,
        degenerate.size(), list, degenerate.size() > 10 ? ", ..." : ""));
  }

  const InferenceCounts counts = InferTopology(graph, options);
  graph.warnings.push_back(absl::StrFormat(
      "%s: inferred %d successor and %d neighbour relations; %d lanes have no successor", base,
      counts.successors, counts.neighbours, counts.lanes_without_successor));
  graph.warnings.push_back(absl::StrFormat(
      "%s: inferred %d intersection lanes (a branch of a split or merge) and turn directions "
      "from geometry; %d end-to-start joins that reverse the heading (> %g deg) were not made "
      "successors",
      base, counts.intersections, counts.reversing_joins, kMaxSuccessorJoinTurnDeg));
  return graph;
}

}  // namespace lanercnn::mapdb
