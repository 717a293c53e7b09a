#include "lane_index.h"

#include <algorithm>
#include <cmath>

namespace lanercnn::server {
namespace {

void AddPoints(google::protobuf::RepeatedPtrField<v1::Point2>* out, const mapdb::Polyline& line) {
  for (const mapdb::Point2& p : line) {
    v1::Point2* q = out->Add();
    q->set_x(p.x);
    q->set_y(p.y);
  }
}

void AddLinks(const std::vector<mapdb::LaneLink>& from,
              google::protobuf::RepeatedPtrField<v1::LaneLink>* to) {
  for (const mapdb::LaneLink& l : from) {
    v1::LaneLink* link = to->Add();
    link->set_lane_id(l.lane);
    link->set_inferred(l.inferred);
    link->set_same_direction(l.same_direction);
  }
}

}  // namespace

v1::Lane LaneToProto(const mapdb::LaneIndex& lanes, int32_t index, bool include_boundaries) {
  const mapdb::Lane& lane = lanes.graph().lanes[index];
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
  AddLinks(lanes.predecessors(index), out.mutable_predecessors());
  AddLinks(lanes.successors(index), out.mutable_successors());
  AddLinks(lanes.left_neighbors(index), out.mutable_left_neighbors());
  AddLinks(lanes.right_neighbors(index), out.mutable_right_neighbors());
  out.set_length(lanes.length(index));
  return out;
}

LaneIndexCache::LaneIndexCache(mapdb::MapStore& store, int64_t budget_bytes)
    : store_(store), budget_(budget_bytes) {}

absl::StatusOr<LaneIndexPtr> LaneIndexCache::Get(const std::string& map_id,
                                                 std::optional<int64_t> version) {
  // Resolved once, then named: the lanes read are of exactly this version, in
  // one read transaction, whatever is ingested or pruned meanwhile.
  int64_t resolved = version.value_or(0);
  if (!version) {
    auto latest = store_.GetMap(map_id);
    if (!latest.ok()) return latest.status();
    resolved = latest->version;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = lru_.begin(); it != lru_.end(); ++it) {
      if ((*it)->map_id() == map_id && (*it)->version() == resolved) {
        lru_.splice(lru_.begin(), lru_, it);
        return lru_.front();
      }
    }
  }
  auto graph = store_.LoadLaneGraph(map_id, resolved);
  if (!graph.ok()) return graph.status();
  auto index = std::make_shared<const mapdb::LaneIndex>(map_id, resolved, *std::move(graph));
  std::lock_guard<std::mutex> lock(mutex_);
  for (const LaneIndexPtr& cached : lru_) {
    if (cached->map_id() == map_id && cached->version() == resolved) return cached;  // A racing load.
  }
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

void LaneIndexCache::Forget(const std::string& map_id, std::optional<int64_t> version) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto it = lru_.begin(); it != lru_.end();) {
    if ((*it)->map_id() == map_id && (!version || (*it)->version() == *version)) {
      bytes_ -= (*it)->bytes();
      it = lru_.erase(it);
    } else {
      ++it;
    }
  }
}

}  // namespace lanercnn::server
