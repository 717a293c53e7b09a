#include "lanercnn/model/scene_input.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <unordered_map>

#include "absl/strings/str_format.h"
#include "lanercnn/model/geometry.h"

namespace lanercnn::model {
namespace {

PoolVector RegionVector(const mapdb::RegionGraph& region, int32_t node) {
  const mapdb::RegionSegment& s = region.segments()[node];
  return {s.center.x, s.center.y, s.heading, s.length};
}

LaneRoiOptions RoiOptions(const ModelConfig& config) {
  LaneRoiOptions o;
  o.horizon_s = config.horizon_s();
  o.buffer_m = config.roi_buffer_m;
  return o;
}

// Pre hops 1..2^(S-1), suc hops, left, right — the model's relation order.
void AppendRelations(const std::array<mapdb::NodeEdges, mapdb::kNumScales>& pre,
                     const std::array<mapdb::NodeEdges, mapdb::kNumScales>& suc,
                     const mapdb::NodeEdges& left, const mapdb::NodeEdges& right, int num_scales,
                     int32_t offset, GraphRelations& graph) {
  std::vector<const mapdb::NodeEdges*> sets;
  for (int k = 0; k < num_scales; ++k) sets.push_back(&pre[k]);
  for (int k = 0; k < num_scales; ++k) sets.push_back(&suc[k]);
  sets.push_back(&left);
  sets.push_back(&right);
  if (graph.relations.size() != sets.size()) graph.relations.resize(sets.size());
  for (size_t r = 0; r < sets.size(); ++r) {
    for (size_t e = 0; e < sets[r]->size(); ++e) {
      graph.relations[r].u.push_back(sets[r]->u[e] + offset);
      graph.relations[r].v.push_back(sets[r]->v[e] + offset);
    }
  }
}

}  // namespace

double EstimatePresentSpeed(const input::Window& window, const input::WindowTrack& track) {
  const int present = window.past_steps - 1;
  const input::GridState& now = track.steps[present];
  if (now.vx && now.vy && std::isfinite(*now.vx) && std::isfinite(*now.vy)) {
    return std::hypot(*now.vx, *now.vy);
  }
  // Least squares over the valid steps of the last 0.5 s (at most 5 steps).
  double st = 0, sx = 0, sy = 0, stt = 0, stx = 0, sty = 0;
  int n = 0;
  for (int i = present; i >= 0 && i > present - 5; --i) {
    const input::GridState& s = track.steps[i];
    if (!s.valid) continue;
    const double t = (i - present) * window.dt;
    st += t;
    sx += s.x;
    sy += s.y;
    stt += t * t;
    stx += t * s.x;
    sty += t * s.y;
    ++n;
  }
  if (n < 2) return 0.0;
  const double denom = n * stt - st * st;
  if (denom <= 0) return 0.0;
  const double vx = (n * stx - st * sx) / denom;
  const double vy = (n * sty - st * sy) / denom;
  return std::hypot(vx, vy);
}

ActorHistory HistoryOf(const input::Window& window, const input::WindowTrack& track) {
  ActorHistory h;
  for (int i = 0; i < window.past_steps; ++i) {
    const input::GridState& s = track.steps[i];
    if (s.valid) h.positions.push_back({s.x, s.y});
  }
  const input::GridState& now = track.steps[window.past_steps - 1];
  if (now.heading && std::isfinite(*now.heading)) h.present_heading = *now.heading;
  h.speed_mps = EstimatePresentSpeed(window, track);
  return h;
}

mapdb::Box2 SceneRegion(const input::Window& window, std::span<const int32_t> tracks,
                        const ModelConfig& config) {
  mapdb::Box2 box{INFINITY, INFINITY, -INFINITY, -INFINITY};
  for (int32_t t : tracks) {
    const ActorHistory h = HistoryOf(window, window.tracks[t]);
    if (h.positions.empty()) continue;
    const mapdb::Box2 b = SuggestedRegion(h, RoiOptions(config));
    box = {std::min(box.min_x, b.min_x), std::min(box.min_y, b.min_y),
           std::max(box.max_x, b.max_x), std::max(box.max_y, b.max_y)};
  }
  if (box.min_x > box.max_x) box = {0, 0, 0, 0};
  return box;
}

void RelativePose(const PoolVector& target, const PoolVector& source, float* out) {
  const double c = std::cos(target.heading), s = std::sin(target.heading);
  const double dx = source.x - target.x, dy = source.y - target.y;
  const double dh = source.heading - target.heading;
  out[0] = static_cast<float>(c * dx + s * dy);
  out[1] = static_cast<float>(-s * dx + c * dy);
  out[2] = static_cast<float>(std::cos(dh));
  out[3] = static_cast<float>(std::sin(dh));
  out[4] = static_cast<float>(target.length);
}

PoolPairs BuildPoolPairs(std::span<const PoolVector> targets, std::span<const PoolVector> sources,
                         double radius) {
  PoolPairs pairs;
  pairs.num_targets = static_cast<int32_t>(targets.size());
  // A uniform grid of cell = radius: a neighbour lies in the 3 x 3 cells around.
  const double cell = radius + 1e-4;
  // Clamped before the cast: a coordinate far outside any map would not fit.
  auto cell_of = [cell](double v) {
    return static_cast<int64_t>(std::floor(std::clamp(v / cell, -1e15, 1e15)));
  };
  auto key = [](int64_t ix, int64_t iy) { return (ix << 32) ^ (iy & 0xffffffffLL); };
  std::unordered_map<int64_t, std::vector<int32_t>> grid;
  for (size_t s = 0; s < sources.size(); ++s) {
    grid[key(cell_of(sources[s].x), cell_of(sources[s].y))].push_back(static_cast<int32_t>(s));
  }
  // Inclusive, with 0.1 mm of slack: nodes 1 m apart along a lane sit exactly
  // 2 m from their second neighbour, and rounding must not decide that tie
  // differently in two frames (rigid-motion invariance).
  const double reach = radius + 1e-4;
  const double r2 = reach * reach;
  std::vector<int32_t> hits;
  std::vector<float> poses;
  for (size_t t = 0; t < targets.size(); ++t) {
    hits.clear();
    const int64_t cx = cell_of(targets[t].x), cy = cell_of(targets[t].y);
    for (int64_t ix = cx - 1; ix <= cx + 1; ++ix) {
      for (int64_t iy = cy - 1; iy <= cy + 1; ++iy) {
        const auto it = grid.find(key(ix, iy));
        if (it == grid.end()) continue;
        for (int32_t s : it->second) {
          const double dx = sources[s].x - targets[t].x, dy = sources[s].y - targets[t].y;
          if (dx * dx + dy * dy <= r2) hits.push_back(s);
        }
      }
    }
    std::sort(hits.begin(), hits.end());
    for (int32_t s : hits) {
      pairs.target.push_back(static_cast<int32_t>(t));
      pairs.source.push_back(s);
      float pose[kPoseDim];
      RelativePose(targets[t], sources[s], pose);
      poses.insert(poses.end(), pose, pose + kPoseDim);
    }
  }
  pairs.pose = Eigen::Map<RowMatrix>(poses.data(), static_cast<Eigen::Index>(pairs.size()), kPoseDim);
  return pairs;
}

void AppendPairs(const PoolPairs& part, int32_t target_offset, int32_t source_offset,
                 PoolPairs& into) {
  const Eigen::Index old = static_cast<Eigen::Index>(into.size());
  for (size_t p = 0; p < part.size(); ++p) {
    into.target.push_back(part.target[p] + target_offset);
    into.source.push_back(part.source[p] + source_offset);
  }
  into.pose.conservativeResize(old + static_cast<Eigen::Index>(part.size()), kPoseDim);
  if (part.size() > 0) into.pose.bottomRows(static_cast<Eigen::Index>(part.size())) = part.pose;
}

absl::StatusOr<SceneInput> EncodeScene(const mapdb::RegionGraph& region,
                                       const input::Window& window,
                                       std::span<const int32_t> tracks, const ModelConfig& config,
                                       EncodeTimings* timings) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  double roi_seconds = 0.0;
  // A shorter past is a history whose oldest steps were not observed.
  if (window.past_steps < config.past_steps) {
    if (window.past_steps < 1) {
      return absl::InvalidArgumentError(
          absl::StrFormat("window %s has no present step (past_steps %d)", window.id, window.past_steps));
    }
    return EncodeScene(region, input::WithPastSteps(window, config.past_steps), tracks, config,
                       timings);
  }
  SceneInput in;
  in.config = config;
  const int dim = config.node_feature_dim();
  const int pv = config.past_vectors();
  auto roi_start = Clock::now();
  const LaneRoiBuilder builder(region);
  roi_seconds += std::chrono::duration<double>(Clock::now() - roi_start).count();
  const LaneRoiOptions roi_options = RoiOptions(config);
  FeatureOptions feature_options;
  feature_options.past_steps = config.past_steps;
  feature_options.actor_clamp_m = config.actor_clamp_m;

  std::vector<Eigen::MatrixXf> features;
  int32_t total = 0;
  for (int32_t t : tracks) {
    if (t < 0 || t >= static_cast<int32_t>(window.tracks.size())) {
      return absl::InvalidArgumentError(absl::StrFormat("track index %d out of range", t));
    }
    const input::WindowTrack& track = window.tracks[t];
    auto frame = ActorFrameOf(window, track);
    if (!frame.ok()) {
      in.skipped.push_back({t, frame.status()});
      continue;
    }
    const ActorHistory history = HistoryOf(window, track);
    roi_start = Clock::now();
    auto roi = builder.Build(history, roi_options);
    roi_seconds += std::chrono::duration<double>(Clock::now() - roi_start).count();
    if (!roi.ok()) {
      in.skipped.push_back({t, roi.status()});
      continue;
    }
    if (!frame->heading_observed) {
      // No heading from the actor itself: take its lane's (the seed node
      // nearest to the present), so the frame turns with the scene.
      const input::GridState& now = track.steps[window.past_steps - 1];
      int32_t best = -1;
      double best_d = INFINITY;
      for (int32_t s : roi->seeds) {
        const double d = region.DistanceTo(roi->nodes[s], {now.x, now.y});
        if (d < best_d) best_d = d, best = roi->nodes[s];
      }
      if (best >= 0) frame->heading = region.segments()[best].heading;
    }
    auto f = NodeFeatures(region, *roi, window, track, feature_options, &*frame);
    if (!f.ok()) {
      in.skipped.push_back({t, f.status()});
      continue;
    }
    EncodedActor a;
    a.track_index = t;
    a.frame = *frame;
    a.speed_mps = history.speed_mps;
    a.first_node = total;
    a.num_nodes = roi->size();
    a.roi = *std::move(roi);
    total += a.num_nodes;
    features.push_back(*std::move(f));
    in.actors.push_back(std::move(a));
  }

  in.node_features.resize(total, dim);
  in.roi_graph.num_nodes = total;
  in.shortcut_pairs.num_targets = static_cast<int32_t>(in.actors.size()) * pv;
  in.shortcut_pairs.pose.resize(0, kPoseDim);
  in.shortcut_valid.assign(static_cast<size_t>(in.shortcut_pairs.num_targets), 0);
  for (size_t i = 0; i < in.actors.size(); ++i) {
    const EncodedActor& a = in.actors[i];
    in.node_features.middleRows(a.first_node, a.num_nodes) = features[i];
    const double c = std::cos(a.frame.heading), s = std::sin(a.frame.heading);
    auto to_actor = [&](double x, double y) {
      const double dx = x - a.frame.x, dy = y - a.frame.y;
      return Vec2(c * dx + s * dy, -s * dx + c * dy);
    };
    std::vector<PoolVector> nodes;
    for (int32_t r : a.roi.nodes) {
      const mapdb::RegionSegment& seg = region.segments()[r];
      const Vec2 p = to_actor(seg.center.x, seg.center.y);
      nodes.push_back({p.x(), p.y(), WrapAngle(seg.heading - a.frame.heading), seg.length});
      in.node_region_index.push_back(r);
    }
    in.node_geometry.insert(in.node_geometry.end(), nodes.begin(), nodes.end());
    AppendRelations(a.roi.pre, a.roi.suc, a.roi.left, a.roi.right, config.num_scales, a.first_node,
                    in.roi_graph);

    // The past displacements of the model's window, oldest first.
    const input::WindowTrack& track = window.tracks[a.track_index];
    const int first = window.past_steps - config.past_steps;
    std::vector<PoolVector> past(pv);
    for (int d = 0; d < pv; ++d) {
      const input::GridState& p0 = track.steps[first + d];
      const input::GridState& p1 = track.steps[first + d + 1];
      if (!p0.valid || !p1.valid) {
        past[d] = {1e9, 1e9, 0.0, 0.0};  // Far from everything: no pairs.
        continue;
      }
      const Vec2 u = to_actor(p0.x, p0.y), v = to_actor(p1.x, p1.y);
      const Vec2 mid = 0.5 * (u + v), move = v - u;
      const double len = move.norm();
      past[d] = {mid.x(), mid.y(), len > 1e-6 ? HeadingOf(move) : 0.0, len};
      in.shortcut_valid[i * pv + d] = 1;
    }
    AppendPairs(BuildPoolPairs(past, nodes, config.shortcut_radius_m), static_cast<int32_t>(i) * pv,
                a.first_node, in.shortcut_pairs);
  }
  if (in.roi_graph.relations.empty()) in.roi_graph.relations.resize(config.num_relations());

  // The interactor's global graph: the union of the RoIs' region nodes.
  in.global_nodes = in.node_region_index;
  std::sort(in.global_nodes.begin(), in.global_nodes.end());
  in.global_nodes.erase(std::unique(in.global_nodes.begin(), in.global_nodes.end()),
                        in.global_nodes.end());
  const auto g = static_cast<int32_t>(in.global_nodes.size());
  std::vector<int32_t> global_of(region.segments().size(), -1);
  for (int32_t k = 0; k < g; ++k) global_of[in.global_nodes[k]] = k;
  std::vector<std::vector<int32_t>> after(g);
  const mapdb::NodeEdges& hop1 = region.suc(0);
  for (size_t e = 0; e < hop1.size(); ++e) {
    const int32_t u = global_of[hop1.u[e]], v = global_of[hop1.v[e]];
    if (u >= 0 && v >= 0) after[u].push_back(v);
  }
  std::array<mapdb::NodeEdges, mapdb::kNumScales> suc, pre;
  mapdb::BuildDilatedRelations(std::move(after), suc, pre);
  mapdb::NodeEdges left, right;
  auto restrict = [&](const mapdb::NodeEdges& from, mapdb::NodeEdges& to) {
    for (size_t e = 0; e < from.size(); ++e) {
      const int32_t u = global_of[from.u[e]], v = global_of[from.v[e]];
      if (u >= 0 && v >= 0) {
        to.u.push_back(u);
        to.v.push_back(v);
      }
    }
  };
  restrict(region.left(), left);
  restrict(region.right(), right);
  in.global_graph.num_nodes = g;
  in.global_graph.relations.resize(config.num_relations());
  AppendRelations(pre, suc, left, right, config.num_scales, 0, in.global_graph);

  // Gather (global <- stacked) and scatter (stacked <- global), both by
  // centre distance in the map frame, poses in the receiving node's frame.
  std::vector<PoolVector> global_vectors;
  for (int32_t r : in.global_nodes) global_vectors.push_back(RegionVector(region, r));
  std::vector<PoolVector> stacked_vectors;
  for (int32_t r : in.node_region_index) stacked_vectors.push_back(RegionVector(region, r));
  in.gather_pairs = BuildPoolPairs(global_vectors, stacked_vectors, config.interactor_radius_m);
  in.scatter_pairs = BuildPoolPairs(stacked_vectors, global_vectors, config.interactor_radius_m);
  if (timings != nullptr) {
    const double total = std::chrono::duration<double>(Clock::now() - start).count();
    timings->laneroi_ms = 1e3 * roi_seconds;
    timings->features_ms = 1e3 * (total - roi_seconds);
  }
  return in;
}

}  // namespace lanercnn::model
