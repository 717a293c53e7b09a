#include "lanercnn/server/lane_index.h"

#include <algorithm>
#include <cmath>

namespace lanercnn::server {
namespace {

double PointSegmentDistance(mapdb::Point2 p, mapdb::Point2 a, mapdb::Point2 b) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((p.x - a.x) * dx + (p.y - a.y) * dy) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return std::hypot(p.x - (a.x + t * dx), p.y - (a.y + t * dy));
}

// Liang-Barsky: does segment a-b touch the box?
bool SegmentIntersectsBox(mapdb::Point2 a, mapdb::Point2 b, const mapdb::Box2& box) {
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

void AddPoints(google::protobuf::RepeatedPtrField<v1::Point2>* out, const mapdb::Polyline& line) {
  for (const mapdb::Point2& p : line) {
    v1::Point2* q = out->Add();
    q->set_x(p.x);
    q->set_y(p.y);
  }
}

}  // namespace

double DistanceToPolyline(mapdb::Point2 p, const mapdb::Polyline& line) {
  if (line.empty()) return INFINITY;
  if (line.size() == 1) return std::hypot(p.x - line[0].x, p.y - line[0].y);
  double best = INFINITY;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    best = std::min(best, PointSegmentDistance(p, line[i], line[i + 1]));
  }
  return best;
}

bool PolylineIntersectsBox(const mapdb::Polyline& line, const mapdb::Box2& box) {
  if (line.size() == 1) {
    return line[0].x >= box.min_x && line[0].x <= box.max_x && line[0].y >= box.min_y &&
           line[0].y <= box.max_y;
  }
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    if (SegmentIntersectsBox(line[i], line[i + 1], box)) return true;
  }
  return false;
}

LaneIndex::LaneIndex(std::string map_id, int64_t version, mapdb::LaneGraph graph)
    : map_id_(std::move(map_id)), version_(version), graph_(std::move(graph)) {
  const size_t n = graph_.lanes.size();
  pred_.resize(n);
  succ_.resize(n);
  left_.resize(n);
  right_.resize(n);
  for (const mapdb::Lane& lane : graph_.lanes) {
    mapdb::Box2 b{INFINITY, INFINITY, -INFINITY, -INFINITY};
    for (const mapdb::Point2& p : lane.centerline) {
      b = {std::min(b.min_x, p.x), std::min(b.min_y, p.y), std::max(b.max_x, p.x),
           std::max(b.max_y, p.y)};
    }
    boxes_.push_back(b);
    lengths_.push_back(mapdb::PolylineLength(lane.centerline));
    total_length_ += lengths_.back();
    bytes_ += static_cast<int64_t>(
        sizeof(mapdb::Lane) + lane.source_id.size() +
        16 * (lane.centerline.size() + lane.left_boundary.size() + lane.right_boundary.size()) +
        sizeof(mapdb::Box2) + 8);
  }
  for (const mapdb::LaneRelation& r : graph_.relations) {
    if (r.from < 0 || r.to < 0 || static_cast<size_t>(r.from) >= n ||
        static_cast<size_t>(r.to) >= n) {
      continue;
    }
    switch (r.type) {
      case mapdb::LaneRelationType::kSuccessor:
        succ_[r.from].push_back({r.to, r.inferred, true});
        pred_[r.to].push_back({r.from, r.inferred, true});
        break;
      case mapdb::LaneRelationType::kLeft:
        left_[r.from].push_back({r.to, r.inferred, r.same_direction});
        break;
      case mapdb::LaneRelationType::kRight:
        right_[r.from].push_back({r.to, r.inferred, r.same_direction});
        break;
    }
    bytes_ += 2 * static_cast<int64_t>(sizeof(Link) + sizeof(mapdb::LaneRelation));
  }
}

std::vector<int32_t> LaneIndex::InBox(const mapdb::Box2& box) const {
  std::vector<int32_t> out;
  for (size_t i = 0; i < graph_.lanes.size(); ++i) {
    if (!boxes_[i].Intersects(box)) continue;
    if (PolylineIntersectsBox(graph_.lanes[i].centerline, box))
      out.push_back(static_cast<int32_t>(i));
  }
  return out;
}

std::vector<std::pair<int32_t, double>> LaneIndex::InCircle(mapdb::Point2 c, double radius) const {
  std::vector<std::pair<int32_t, double>> out;
  const mapdb::Box2 around = mapdb::Box2::Around(c, radius);
  for (size_t i = 0; i < graph_.lanes.size(); ++i) {
    if (!boxes_[i].Intersects(around)) continue;
    const double d = DistanceToPolyline(c, graph_.lanes[i].centerline);
    if (d <= radius) out.emplace_back(static_cast<int32_t>(i), d);
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return a.second != b.second ? a.second < b.second : a.first < b.first;
  });
  return out;
}

v1::Lane LaneIndex::ToProto(int32_t index, bool include_boundaries) const {
  const mapdb::Lane& lane = graph_.lanes[index];
  v1::Lane out;
  out.set_lane_id(index);
  out.set_source_id(lane.source_id);
  AddPoints(out.mutable_centerline(), lane.centerline);
  if (include_boundaries) {
    AddPoints(out.mutable_left_boundary(), lane.left_boundary);
    AddPoints(out.mutable_right_boundary(), lane.right_boundary);
  }
  v1::LaneAttributes* a = out.mutable_attributes();
  a->set_turn_direction(static_cast<v1::TurnDirection>(static_cast<int>(lane.attributes.turn)));
  a->set_is_intersection(lane.attributes.is_intersection);
  a->set_traffic_control(
      static_cast<v1::TrafficControl>(static_cast<int>(lane.attributes.traffic_control)));
  a->set_lane_type(static_cast<v1::LaneType>(static_cast<int>(lane.attributes.lane_type)));
  if (lane.attributes.speed_limit_mps) a->set_speed_limit_mps(*lane.attributes.speed_limit_mps);
  auto links = [](const std::vector<Link>& from,
                  google::protobuf::RepeatedPtrField<v1::LaneLink>* to) {
    for (const Link& l : from) {
      v1::LaneLink* link = to->Add();
      link->set_lane_id(l.lane);
      link->set_inferred(l.inferred);
      link->set_same_direction(l.same_direction);
    }
  };
  links(pred_[index], out.mutable_predecessors());
  links(succ_[index], out.mutable_successors());
  links(left_[index], out.mutable_left_neighbors());
  links(right_[index], out.mutable_right_neighbors());
  out.set_length(lengths_[index]);
  return out;
}

LaneIndexCache::LaneIndexCache(mapdb::MapStore& store, int64_t budget_bytes)
    : store_(store), budget_(budget_bytes) {}

absl::StatusOr<LaneIndexPtr> LaneIndexCache::Get(const std::string& map_id) {
  for (int attempt = 0; attempt < 3; ++attempt) {
    auto before = store_.GetMap(map_id);
    if (!before.ok()) return before.status();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (auto it = lru_.begin(); it != lru_.end(); ++it) {
        if ((*it)->map_id() == map_id && (*it)->version() == before->version) {
          lru_.splice(lru_.begin(), lru_, it);
          return lru_.front();
        }
      }
    }
    auto graph = store_.LoadLaneGraph(map_id);
    if (!graph.ok()) return graph.status();
    auto after = store_.GetMap(map_id);
    if (!after.ok()) return after.status();
    if (after->version != before->version) continue;  // Re-ingested while loading: again.
    auto index = std::make_shared<const LaneIndex>(map_id, before->version, *std::move(graph));
    std::lock_guard<std::mutex> lock(mutex_);
    EraseLocked(map_id);  // Older versions of this map.
    while (!lru_.empty() && bytes_ + index->bytes() > budget_) {
      bytes_ -= lru_.back()->bytes();
      lru_.pop_back();
    }
    if (index->bytes() <= budget_) {
      lru_.push_front(index);
      bytes_ += index->bytes();
    }
    return index;
  }
  return absl::AbortedError("map changed repeatedly while loading its lanes; retry");
}

void LaneIndexCache::Forget(const std::string& map_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  EraseLocked(map_id);
}

void LaneIndexCache::EraseLocked(const std::string& map_id) {
  for (auto it = lru_.begin(); it != lru_.end();) {
    if ((*it)->map_id() == map_id) {
      bytes_ -= (*it)->bytes();
      it = lru_.erase(it);
    } else {
      ++it;
    }
  }
}

}  // namespace lanercnn::server
