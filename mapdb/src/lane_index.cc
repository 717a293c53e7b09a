#include "lanercnn/mapdb/lane_index.h"

#include <algorithm>
#include <cmath>

#include <boost/geometry.hpp>
#include <boost/geometry/index/rtree.hpp>

namespace lanercnn::mapdb {
namespace {

namespace bg = boost::geometry;
namespace bgi = boost::geometry::index;
using BoostPoint = bg::model::point<double, 2, bg::cs::cartesian>;
using BoostBox = bg::model::box<BoostPoint>;
using TreeValue = std::pair<BoostBox, int32_t>;

BoostBox ToBoost(const Box2& b) { return {{b.min_x, b.min_y}, {b.max_x, b.max_y}}; }

double PointSegmentDistance(Point2 p, Point2 a, Point2 b) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((p.x - a.x) * dx + (p.y - a.y) * dy) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return std::hypot(p.x - (a.x + t * dx), p.y - (a.y + t * dy));
}

// Liang-Barsky: does segment a-b touch the box?
bool SegmentIntersectsBox(Point2 a, Point2 b, const Box2& box) {
  double t0 = 0.0, t1 = 1.0;
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {a.x - box.min_x, box.max_x - a.x, a.y - box.min_y, box.max_y - a.y};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0.0) {
      if (q[i] < 0) return false;
    } else {
      const double r = q[i] / p[i];
      if (p[i] < 0) {
        t0 = std::max(t0, r);
      } else {
        t1 = std::min(t1, r);
      }
      if (t0 > t1) return false;
    }
  }
  return true;
}

}  // namespace

struct LaneIndex::Tree {
  // Built from a range, so Boost bulk-loads (packs) it.
  bgi::rtree<TreeValue, bgi::rstar<16>> rtree;
};

double DistanceToPolyline(Point2 p, const Polyline& line) {
  if (line.empty()) return INFINITY;
  if (line.size() == 1) return std::hypot(p.x - line[0].x, p.y - line[0].y);
  double best = INFINITY;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    best = std::min(best, PointSegmentDistance(p, line[i], line[i + 1]));
  }
  return best;
}

bool PolylineIntersectsBox(const Polyline& line, const Box2& box) {
  if (line.size() == 1) {
    return line[0].x >= box.min_x && line[0].x <= box.max_x && line[0].y >= box.min_y &&
           line[0].y <= box.max_y;
  }
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    if (SegmentIntersectsBox(line[i], line[i + 1], box)) return true;
  }
  return false;
}

LaneIndex::LaneIndex(std::string map_id, int64_t version, LaneGraph graph)
    : map_id_(std::move(map_id)), version_(version), graph_(std::move(graph)) {
  const size_t n = graph_.lanes.size();
  pred_.resize(n);
  succ_.resize(n);
  left_.resize(n);
  right_.resize(n);
  std::vector<TreeValue> boxes;
  boxes.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const Lane& lane = graph_.lanes[i];
    if (!lane.centerline.empty()) {
      Box2 b{INFINITY, INFINITY, -INFINITY, -INFINITY};
      for (const Point2& p : lane.centerline) {
        b = {std::min(b.min_x, p.x), std::min(b.min_y, p.y), std::max(b.max_x, p.x),
             std::max(b.max_y, p.y)};
      }
      boxes.emplace_back(ToBoost(b), static_cast<int32_t>(i));
    }
    lengths_.push_back(PolylineLength(lane.centerline));
    total_length_ += lengths_.back();
    bytes_ += static_cast<int64_t>(
        sizeof(Lane) + lane.source_id.size() +
        16 * (lane.centerline.size() + lane.left_boundary.size() + lane.right_boundary.size()) +
        sizeof(TreeValue) + 8);
  }
  tree_ = std::make_unique<Tree>(Tree{bgi::rtree<TreeValue, bgi::rstar<16>>(boxes.begin(), boxes.end())});
  for (const LaneRelation& r : graph_.relations) {
    if (r.from < 0 || r.to < 0 || static_cast<size_t>(r.from) >= n ||
        static_cast<size_t>(r.to) >= n) {
      continue;
    }
    switch (r.type) {
      case LaneRelationType::kSuccessor:
        succ_[r.from].push_back({r.to, r.inferred, true});
        pred_[r.to].push_back({r.from, r.inferred, true});
        break;
      case LaneRelationType::kLeft:
        left_[r.from].push_back({r.to, r.inferred, r.same_direction});
        break;
      case LaneRelationType::kRight:
        right_[r.from].push_back({r.to, r.inferred, r.same_direction});
        break;
    }
    bytes_ += 2 * static_cast<int64_t>(sizeof(LaneLink) + sizeof(LaneRelation));
  }
}

LaneIndex::~LaneIndex() = default;

std::vector<int32_t> LaneIndex::InBox(const Box2& box) const {
  std::vector<int32_t> out;
  for (auto it = tree_->rtree.qbegin(bgi::intersects(ToBoost(box))); it != tree_->rtree.qend();
       ++it) {
    if (PolylineIntersectsBox(graph_.lanes[it->second].centerline, box)) out.push_back(it->second);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::pair<int32_t, double>> LaneIndex::InCircle(Point2 center, double radius) const {
  std::vector<std::pair<int32_t, double>> out;
  const BoostBox around = ToBoost(Box2::Around(center, radius));
  for (auto it = tree_->rtree.qbegin(bgi::intersects(around)); it != tree_->rtree.qend(); ++it) {
    const double d = DistanceToPolyline(center, graph_.lanes[it->second].centerline);
    if (d <= radius) out.emplace_back(it->second, d);
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return a.second != b.second ? a.second < b.second : a.first < b.first;
  });
  return out;
}

}  // namespace lanercnn::mapdb
