#include "lanercnn/model/laneroi.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <queue>

#include "absl/strings/str_format.h"

namespace lanercnn::model {

namespace {

using mapdb::Point2;

// Direction of motion at each past position, from the displacement since the
// previous position far enough away to mean something; nullopt when unknown.
std::vector<std::optional<double>> MotionHeadings(const ActorHistory& actor) {
  std::vector<std::optional<double>> out(actor.positions.size());
  for (size_t i = 1; i < actor.positions.size(); ++i) {
    const Point2& a = actor.positions[i - 1];
    const Point2& b = actor.positions[i];
    if (std::hypot(b.x - a.x, b.y - a.y) > 0.05) out[i] = std::atan2(b.y - a.y, b.x - a.x);
  }
  if (out.size() > 1 && !out[0]) out[0] = out[1];
  if (actor.present_heading && !out.empty() && actor.speed_mps >= 0) {
    out.back() = *actor.present_heading;
  }
  return out;
}

}  // namespace

mapdb::Box2 SuggestedRegion(const ActorHistory& actor, const LaneRoiOptions& options,
                            double margin_m) {
  mapdb::Box2 box;
  if (actor.positions.empty()) return box;
  const double reach = actor.speed_mps * options.horizon_s + options.buffer_m + margin_m;
  box = mapdb::Box2::Around(actor.positions.back(), reach);
  for (const Point2& p : actor.positions) {
    box.min_x = std::min(box.min_x, p.x - margin_m - options.buffer_m);
    box.min_y = std::min(box.min_y, p.y - margin_m - options.buffer_m);
    box.max_x = std::max(box.max_x, p.x + margin_m + options.buffer_m);
    box.max_y = std::max(box.max_y, p.y + margin_m + options.buffer_m);
  }
  return box;
}

LaneRoiBuilder::LaneRoiBuilder(const mapdb::RegionGraph& region) : region_(region) {
  const size_t n = region.segments().size();
  after_.resize(n);
  before_.resize(n);
  left_.resize(n);
  right_.resize(n);
  const mapdb::NodeEdges& suc = region.suc(0);
  for (size_t e = 0; e < suc.size(); ++e) {
    after_[suc.u[e]].push_back(suc.v[e]);
    before_[suc.v[e]].push_back(suc.u[e]);
  }
  for (size_t e = 0; e < region.left().size(); ++e) left_[region.left().u[e]].push_back(region.left().v[e]);
  for (size_t e = 0; e < region.right().size(); ++e) right_[region.right().u[e]].push_back(region.right().v[e]);
}

absl::StatusOr<LaneRoi> LaneRoiBuilder::Build(const ActorHistory& actor,
                                              const LaneRoiOptions& options) const {
  if (actor.positions.empty()) {
    return absl::InvalidArgumentError("LaneRoI needs at least one past position");
  }
  const auto n = static_cast<int32_t>(region_.segments().size());
  const std::vector<std::optional<double>> headings = MotionHeadings(actor);
  const bool moving = actor.speed_mps >= options.min_speed_for_heading_mps;

  // 1. Seeds: heading-aware nearest node per past position.
  std::vector<int32_t> seeds;
  for (size_t i = 0; i < actor.positions.size(); ++i) {
    const Point2& p = actor.positions[i];
    std::vector<int32_t> hit;
    if (headings[i] && moving) {
      hit = region_.Nearest(p, 1, *headings[i], std::numbers::pi / 4);
      if (hit.empty() || region_.DistanceTo(hit[0], p) > options.max_association_distance_m) {
        hit = region_.Nearest(p, 1, *headings[i], std::numbers::pi / 2);
      }
    }
    if (hit.empty() || region_.DistanceTo(hit[0], p) > options.max_association_distance_m) {
      hit = region_.Nearest(p, 1);
    }
    if (!hit.empty() && region_.DistanceTo(hit[0], p) <= options.max_association_distance_m) {
      seeds.push_back(hit[0]);
    }
  }
  if (seeds.empty()) {
    return absl::NotFoundError(absl::StrFormat(
        "off map: no lane segment within %.1f m of any of the %d past positions",
        options.max_association_distance_m, actor.positions.size()));
  }
  std::sort(seeds.begin(), seeds.end());
  seeds.erase(std::unique(seeds.begin(), seeds.end()), seeds.end());

  // 2. Successors and predecessors within D of the seeds (shortest path length).
  const double range = std::max(0.0, actor.speed_mps) * options.horizon_s + options.buffer_m;
  std::vector<char> in_roi(n, 0);
  auto expand = [&](const std::vector<std::vector<int32_t>>& next) {
    std::vector<double> dist(n, INFINITY);
    using Item = std::pair<double, int32_t>;
    std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
    for (int32_t s : seeds) {
      dist[s] = 0.0;
      queue.emplace(0.0, s);
    }
    while (!queue.empty()) {
      const auto [d, u] = queue.top();
      queue.pop();
      if (d > dist[u]) continue;
      in_roi[u] = 1;
      for (int32_t v : next[u]) {
        const double nd = d + region_.segments()[v].length;
        if (nd <= range && nd < dist[v]) {
          dist[v] = nd;
          queue.emplace(nd, v);
        }
      }
    }
  };
  expand(after_);
  expand(before_);
  // 3. Left and right neighbours of everything collected.
  std::vector<int32_t> collected;
  for (int32_t i = 0; i < n; ++i) {
    if (in_roi[i]) collected.push_back(i);
  }
  for (int32_t u : collected) {
    for (int32_t v : left_[u]) in_roi[v] = 1;
    for (int32_t v : right_[u]) in_roi[v] = 1;
  }

  LaneRoi roi;
  roi.range_m = range;
  std::vector<int32_t> local(n, -1);
  for (int32_t i = 0; i < n; ++i) {
    if (!in_roi[i]) continue;
    local[i] = static_cast<int32_t>(roi.nodes.size());
    roi.nodes.push_back(i);
  }
  if (roi.size() > options.max_nodes) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "LaneRoI has %d nodes, over the limit of %d", roi.size(), options.max_nodes));
  }
  for (int32_t s : seeds) roi.seeds.push_back(local[s]);
  std::vector<std::vector<int32_t>> after(roi.nodes.size());
  for (size_t k = 0; k < roi.nodes.size(); ++k) {
    const int32_t u = roi.nodes[k];
    for (int32_t v : after_[u]) {
      if (local[v] >= 0) after[k].push_back(local[v]);
    }
    for (int32_t v : left_[u]) {
      if (local[v] >= 0) {
        roi.left.u.push_back(static_cast<int32_t>(k));
        roi.left.v.push_back(local[v]);
      }
    }
    for (int32_t v : right_[u]) {
      if (local[v] >= 0) {
        roi.right.u.push_back(static_cast<int32_t>(k));
        roi.right.v.push_back(local[v]);
      }
    }
  }
  mapdb::BuildDilatedRelations(std::move(after), roi.suc, roi.pre);
  return roi;
}

}  // namespace lanercnn::model
