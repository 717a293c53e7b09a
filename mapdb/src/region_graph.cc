#include "lanercnn/mapdb/region_graph.h"

#include <algorithm>
#include <cmath>

#include <boost/geometry.hpp>
#include <boost/geometry/index/rtree.hpp>

#include "lanercnn/mapdb/segmentation.h"

namespace lanercnn::mapdb {

namespace bg = boost::geometry;
namespace bgi = boost::geometry::index;
using BoostPoint = bg::model::point<double, 2, bg::cs::cartesian>;
using BoostSegment = bg::model::segment<BoostPoint>;
using BoostBox = bg::model::box<BoostPoint>;
using IndexValue = std::pair<BoostSegment, int32_t>;

struct RegionGraph::Index {
  // Constructed from a range, so Boost uses its packing (bulk-load) algorithm.
  bgi::rtree<IndexValue, bgi::rstar<16>> tree;
};

namespace {

// Adjacency lists of "v is after u" for hop 1, then squared repeatedly.
std::vector<std::vector<int32_t>> Square(const std::vector<std::vector<int32_t>>& a) {
  std::vector<std::vector<int32_t>> out(a.size());
  std::vector<int32_t> mark(a.size(), -1);
  for (size_t u = 0; u < a.size(); ++u) {
    for (int32_t w : a[u]) {
      for (int32_t v : a[w]) {
        if (mark[v] != static_cast<int32_t>(u)) {
          mark[v] = static_cast<int32_t>(u);
          out[u].push_back(v);
        }
      }
    }
    std::sort(out[u].begin(), out[u].end());
  }
  return out;
}

void Flatten(const std::vector<std::vector<int32_t>>& after, NodeEdges& suc, NodeEdges& pre) {
  // pre is suc transposed, ordered by receiver then sender: a counting sort
  // by receiver keeps it O(edges).
  std::vector<int32_t> incoming(after.size() + 1, 0);
  size_t edges = 0;
  for (const auto& list : after) {
    edges += list.size();
    for (int32_t v : list) ++incoming[v + 1];
  }
  for (size_t i = 1; i < incoming.size(); ++i) incoming[i] += incoming[i - 1];
  suc.u.reserve(edges);
  suc.v.reserve(edges);
  pre.u.assign(edges, 0);
  pre.v.assign(edges, 0);
  std::vector<int32_t> fill(incoming.begin(), incoming.end() - 1);
  for (size_t u = 0; u < after.size(); ++u) {
    for (int32_t v : after[u]) {
      suc.u.push_back(static_cast<int32_t>(u));
      suc.v.push_back(v);
      const int32_t slot = fill[v]++;
      pre.u[slot] = v;
      pre.v[slot] = static_cast<int32_t>(u);
    }
  }
}

}  // namespace

void BuildDilatedRelations(std::vector<std::vector<int32_t>> after,
                           std::array<NodeEdges, kNumScales>& suc,
                           std::array<NodeEdges, kNumScales>& pre) {
  for (auto& list : after) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  for (int scale = 0; scale < kNumScales; ++scale) {
    suc[scale] = NodeEdges{};
    pre[scale] = NodeEdges{};
    if (scale > 0) after = Square(after);
    Flatten(after, suc[scale], pre[scale]);
  }
}

RegionGraph::RegionGraph(RegionData data)
    : map_id_(std::move(data.map_id)),
      map_version_(data.map_version),
      segments_(std::move(data.segments)),
      lanes_(std::move(data.lanes)),
      index_(std::make_unique<Index>()) {
  const auto n = static_cast<int32_t>(segments_.size());
  by_map_index_.reserve(n);
  for (int32_t i = 0; i < n; ++i) by_map_index_.emplace_back(segments_[i].map_index, i);
  std::sort(by_map_index_.begin(), by_map_index_.end());

  // Lane membership, in lane order.
  for (int32_t i = 0; i < n; ++i) lanes_[segments_[i].lane].segments.push_back(i);
  for (RegionLane& lane : lanes_) {
    std::sort(lane.segments.begin(), lane.segments.end(), [&](int32_t a, int32_t b) {
      return segments_[a].index_in_lane < segments_[b].index_in_lane;
    });
  }
  // Lane relations restricted to the region.
  std::vector<std::pair<int32_t, int32_t>> lane_by_map;
  for (size_t i = 0; i < lanes_.size(); ++i) {
    lane_by_map.emplace_back(lanes_[i].map_index, static_cast<int32_t>(i));
  }
  std::sort(lane_by_map.begin(), lane_by_map.end());
  auto find_lane = [&](int32_t map_index) -> int32_t {
    auto it = std::lower_bound(lane_by_map.begin(), lane_by_map.end(),
                               std::make_pair(map_index, INT32_MIN));
    return it != lane_by_map.end() && it->first == map_index ? it->second : -1;
  };
  for (const LaneRelation& r : data.lane_relations) {
    const int32_t from = find_lane(r.from);
    const int32_t to = find_lane(r.to);
    if (from < 0 || to < 0) continue;
    switch (r.type) {
      case LaneRelationType::kSuccessor:
        lanes_[from].successors.push_back(to);
        lanes_[to].predecessors.push_back(from);
        break;
      case LaneRelationType::kLeft:
        if (r.same_direction) lanes_[from].left.push_back(to);
        break;
      case LaneRelationType::kRight:
        if (r.same_direction) lanes_[from].right.push_back(to);
        break;
    }
  }

  // Hop-1 successors: inside a lane, then across lane ends.
  std::vector<std::vector<int32_t>> after(n);
  for (const RegionLane& lane : lanes_) {
    for (size_t k = 1; k < lane.segments.size(); ++k) {
      const int32_t a = lane.segments[k - 1];
      const int32_t b = lane.segments[k];
      if (segments_[b].index_in_lane == segments_[a].index_in_lane + 1) after[a].push_back(b);
    }
  }
  for (const RegionLane& lane : lanes_) {
    if (lane.segments.empty()) continue;
    const int32_t last = lane.segments.back();
    if (segments_[last].index_in_lane != lane.map_segment_count - 1) continue;
    for (int32_t s : lane.successors) {
      const RegionLane& next = lanes_[s];
      if (next.segments.empty()) continue;
      const int32_t first = next.segments.front();
      if (segments_[first].index_in_lane == 0) after[last].push_back(first);
    }
  }
  for (auto& list : after) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  BuildDilatedRelations(std::move(after), suc_, pre_);
  for (int32_t i = 0; i < n; ++i) {
    if (data.segment_left[i] >= 0) {
      const int32_t j = FindByMapIndex(data.segment_left[i]);
      if (j >= 0) { left_.u.push_back(i); left_.v.push_back(j); }
    }
    if (data.segment_right[i] >= 0) {
      const int32_t j = FindByMapIndex(data.segment_right[i]);
      if (j >= 0) { right_.u.push_back(i); right_.v.push_back(j); }
    }
  }

  std::vector<IndexValue> values;
  values.reserve(n);
  for (int32_t i = 0; i < n; ++i) {
    const RegionSegment& s = segments_[i];
    values.emplace_back(BoostSegment(BoostPoint(s.start.x, s.start.y), BoostPoint(s.end.x, s.end.y)),
                        i);
  }
  index_->tree = bgi::rtree<IndexValue, bgi::rstar<16>>(values.begin(), values.end());
}

RegionGraph::~RegionGraph() = default;
RegionGraph::RegionGraph(RegionGraph&&) noexcept = default;
RegionGraph& RegionGraph::operator=(RegionGraph&&) noexcept = default;

int32_t RegionGraph::FindByMapIndex(int32_t map_index) const {
  auto it = std::lower_bound(by_map_index_.begin(), by_map_index_.end(),
                             std::make_pair(map_index, INT32_MIN));
  return it != by_map_index_.end() && it->first == map_index ? it->second : -1;
}

std::vector<int32_t> RegionGraph::Nearest(Point2 p, int k, std::optional<double> heading,
                                          double max_heading_diff) const {
  std::vector<int32_t> out;
  if (k <= 0 || segments_.empty()) return out;
  const BoostPoint q(p.x, p.y);
  auto collect = [&](auto predicate) {
    for (auto it = index_->tree.qbegin(predicate); it != index_->tree.qend(); ++it) {
      out.push_back(it->second);
    }
  };
  if (heading.has_value()) {
    const double h = *heading;
    collect(bgi::nearest(q, static_cast<unsigned>(k)) &&
            bgi::satisfies([&](const IndexValue& v) {
              return AngleDifference(segments_[v.second].heading, h) <= max_heading_diff;
            }));
  } else {
    collect(bgi::nearest(q, static_cast<unsigned>(k)));
  }
  // Boost returns the k nearest but not necessarily sorted.
  std::sort(out.begin(), out.end(), [&](int32_t a, int32_t b) {
    const double da = DistanceTo(a, p);
    const double db = DistanceTo(b, p);
    return da != db ? da < db : a < b;
  });
  return out;
}

std::vector<int32_t> RegionGraph::InBox(const Box2& box) const {
  std::vector<int32_t> out;
  const BoostBox b(BoostPoint(box.min_x, box.min_y), BoostPoint(box.max_x, box.max_y));
  for (auto it = index_->tree.qbegin(bgi::intersects(b)); it != index_->tree.qend(); ++it) {
    out.push_back(it->second);
  }
  std::sort(out.begin(), out.end());
  return out;
}

double RegionGraph::DistanceTo(int32_t i, Point2 p) const {
  const RegionSegment& s = segments_[i];
  const double dx = s.end.x - s.start.x;
  const double dy = s.end.y - s.start.y;
  const double len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((p.x - s.start.x) * dx + (p.y - s.start.y) * dy) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return std::hypot(p.x - (s.start.x + t * dx), p.y - (s.start.y + t * dy));
}

}  // namespace lanercnn::mapdb
