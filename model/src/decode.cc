#include "lanercnn/model/decode.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "absl/strings/str_format.h"

namespace lanercnn::model {
namespace {

float Sigmoid(float x) { return 1.f / (1.f + std::exp(-x)); }

Vec2 ToMap(const ActorFrame& f, const Vec2& p) {
  const double c = std::cos(f.heading), s = std::sin(f.heading);
  return Vec2(f.x + c * p.x() - s * p.y(), f.y + s * p.x() + c * p.y());
}

ActorForecast KinematicFallback(const input::Window& window, int32_t track_index,
                                absl::Status reason, int future_steps) {
  ActorForecast out;
  out.track_index = track_index;
  out.status = std::move(reason);
  const input::WindowTrack& track = window.tracks[track_index];
  auto frame = ActorFrameOf(window, track);
  if (!frame.ok()) return out;  // Not observed now: nothing to extrapolate.
  const double v = EstimatePresentSpeed(window, track);
  ModeForecast mode;
  mode.probability = 1.0;
  for (int k = 1; k <= future_steps; ++k) {
    mode.positions.push_back(ToMap(*frame, Vec2(v * k * window.dt, 0.0)));
  }
  mode.goal = mode.positions.back();
  out.modes.push_back(std::move(mode));
  return out;
}

// Every mode's headings from the actor's present state.
void SetHeadings(const input::Window& window, ActorForecast& f) {
  const input::GridState& present = window.present(window.tracks[f.track_index]);
  for (ModeForecast& m : f.modes) m.headings = WaypointHeadings(present, m.positions);
}

}  // namespace

std::vector<double> WaypointHeadings(const input::GridState& present, std::span<const Vec2> path) {
  constexpr double kMinMotionM = 1e-3;
  std::vector<double> out;
  out.reserve(path.size());
  double px = present.x, py = present.y;
  double heading = present.heading.value_or(NAN);
  for (size_t k = 0; k < path.size(); ++k) {
    const double x = path[k].x(), y = path[k].y();
    if (std::hypot(x - px, y - py) > kMinMotionM) heading = std::atan2(y - py, x - px);
    if (!std::isfinite(heading)) {
      // Not moving and no heading known yet: take the first motion.
      for (size_t j = k; j < path.size(); ++j) {
        const double dx = path[j].x() - present.x, dy = path[j].y() - present.y;
        if (std::hypot(dx, dy) > kMinMotionM) {
          heading = std::atan2(dy, dx);
          break;
        }
      }
      if (!std::isfinite(heading)) heading = 0.0;
    }
    out.push_back(WrapAngle(heading));
    px = x;
    py = y;
  }
  return out;
}

Goal GoalOfNode(const SceneInput& input, int actor, int32_t local, const NetworkOutput& output) {
  const EncodedActor& a = input.actors[actor];
  const int32_t row = a.first_node + local;
  const PoolVector& node = input.node_geometry[row];
  const auto r = output.goal_residuals.row(row);
  const double c = std::cos(node.heading), s = std::sin(node.heading);
  Goal g;
  g.node = local;
  g.logit = output.goal_logits[row];
  g.position = Vec2(node.x + c * r[0] - s * r[1], node.y + s * r[0] + c * r[1]);
  g.heading = WrapAngle(node.heading + std::atan2(r[2], r[3]));
  g.score = Sigmoid(g.logit);
  return g;
}

GoalSelection GoalSelection::Of(const ModelConfig& c) {
  return GoalSelection{.dedup_m = c.goal_dedup_m,
                       .across_m = c.goal_nms_across_m,
                       .along_m = c.goal_nms_along_m,
                       .along_fast_m = c.goal_nms_along_fast_m,
                       .stay_speed_mps = c.stay_speed_mps,
                       .stay_radius_m = c.stay_radius_m};
}

double GoalSelection::AlongRadius(double speed_mps) const {
  // The INTERACTION rule's speeds (eval/metrics.h; model/ cannot include eval/).
  constexpr double kLowMps = 1.4, kHighMps = 11.0;
  if (speed_mps <= kLowMps) return along_m;
  if (speed_mps >= kHighMps) return along_fast_m;
  return along_m + (along_fast_m - along_m) * (speed_mps - kLowMps) / (kHighMps - kLowMps);
}

bool GoalSelection::Suppresses(const Goal& accepted, const Goal& candidate, double along) const {
  const Vec2 d = candidate.position - accepted.position;
  // A stay goal replaces every goal within stay_radius_m of the present.
  if (accepted.stay && d.norm() < stay_radius_m) return true;
  if (across_m <= 0.0) return d.norm() < dedup_m;
  if (along <= 0.0) return false;
  const double c = std::cos(accepted.heading), s = std::sin(accepted.heading);
  const double a = (c * d.x() + s * d.y()) / along;
  const double x = (-s * d.x() + c * d.y()) / across_m;
  return a * a + x * x < 1.0;
}

namespace {

// Greedy NMS over `order` (local nodes by decreasing logit) onto `accepted`
// (which may hold goals accepted beforehand), then the fill from the dropped.
void GreedySelect(const SceneInput& input, int actor, const NetworkOutput& output,
                  std::span<const int32_t> order, int num_modes, const GoalSelection& selection,
                  double along, std::vector<Goal>& accepted) {
  std::vector<Goal> dropped;
  for (int32_t local : order) {
    if (static_cast<int>(accepted.size()) == num_modes) break;
    Goal g = GoalOfNode(input, actor, local, output);
    const bool close = std::any_of(accepted.begin(), accepted.end(), [&](const Goal& o) {
      return selection.Suppresses(o, g, along);
    });
    // Only the first num_modes dropped goals can ever be needed.
    if (close) {
      if (static_cast<int>(dropped.size()) < num_modes) dropped.push_back(g);
    } else {
      accepted.push_back(g);
    }
  }
  for (const Goal& g : dropped) {
    if (static_cast<int>(accepted.size()) == num_modes) break;
    accepted.push_back(g);
  }
}

}  // namespace

std::vector<Goal> SelectGoals(const SceneInput& input, int actor, const NetworkOutput& output,
                              int num_modes, const GoalSelection& selection) {
  const EncodedActor& a = input.actors[actor];
  std::vector<int32_t> order(a.num_nodes);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int32_t x, int32_t y) {
    return output.goal_logits[a.first_node + x] > output.goal_logits[a.first_node + y];
  });
  const double along = selection.AlongRadius(a.speed_mps);
  std::vector<Goal> accepted;
  GreedySelect(input, actor, output, order, num_modes, selection, along, accepted);
  if (selection.stay_speed_mps > 0.0 && a.speed_mps < selection.stay_speed_mps) {
    Goal stay;
    stay.node = -1;
    stay.stay = true;
    stay.position = Vec2(0, 0);
    stay.logit = -INFINITY;
    bool any = false;
    for (const Goal& g : accepted) {
      if (g.position.norm() < selection.stay_radius_m) {
        any = true;
        stay.score += g.score;
        stay.logit = std::max(stay.logit, g.logit);
      }
    }
    if (any) {
      // The stay goal first; it suppresses the goals it replaces.
      accepted = {stay};
      GreedySelect(input, actor, output, order, num_modes, selection, along, accepted);
    }
  }
  // By score (node goals' scores follow their logits, which break exact
  // ties), a stay goal first.
  std::stable_sort(accepted.begin(), accepted.end(), [](const Goal& x, const Goal& y) {
    if (x.stay != y.stay) return x.stay;
    return x.score != y.score ? x.score > y.score : x.logit > y.logit;
  });
  return accepted;
}

absl::StatusOr<Proposal> ProposeTrajectory(const Vec2& goal, double goal_heading, double speed_mps,
                                           const ModelConfig& config) {
  auto bezier = MakeBezierProposalFromHeadings(Vec2(0, 0), 0.0, goal, goal_heading);
  if (!bezier.ok()) return bezier.status();
  auto rollout = RolloutConstantAcceleration(bezier->curve, speed_mps, config.horizon_s(),
                                             config.future_steps);
  if (!rollout.ok()) return rollout.status();
  auto frame = FrenetFrame::FromCurve(bezier->curve);
  if (frame.ok()) return Proposal{*std::move(bezier), *std::move(rollout), *std::move(frame)};
  // A hairpin too tight to sample (apex radius below a micrometre: a goal
  // just beside the actor facing back) has no usable Frenet frame; the
  // straight chord to the goal always has one.
  BezierProposal chord{QuadraticBezier(Vec2(0, 0), 0.5 * goal, goal, Vec2(1, 0)),
                       ProposalRule::kStraightChord};
  auto chord_rollout = RolloutConstantAcceleration(chord.curve, speed_mps, config.horizon_s(),
                                                   config.future_steps);
  if (!chord_rollout.ok()) return chord_rollout.status();
  auto chord_frame = FrenetFrame::FromCurve(chord.curve);
  if (!chord_frame.ok()) return chord_frame.status();
  return Proposal{std::move(chord), *std::move(chord_rollout), *std::move(chord_frame)};
}

std::vector<PoolVector> WaypointVectors(const Rollout& rollout) {
  std::vector<PoolVector> out;
  Vec2 previous(0, 0);
  for (size_t k = 0; k < rollout.positions.size(); ++k) {
    const Vec2& p = rollout.positions[k];
    const Vec2 step = p - previous;
    const Vec2 mid = 0.5 * (p + previous);
    const double len = step.norm();
    out.push_back({mid.x(), mid.y(), len >= 1e-3 ? HeadingOf(step) : rollout.headings[k], len});
    previous = p;
  }
  return out;
}

PoolPairs BuildRefinePairs(const SceneInput& input, const std::vector<int>& actors,
                           const std::vector<std::vector<Proposal>>& proposals) {
  const int t = input.config.future_steps;
  PoolPairs pairs;
  pairs.pose.resize(0, kPoseDim);
  int32_t item = 0;
  for (size_t i = 0; i < actors.size(); ++i) {
    const EncodedActor& a = input.actors[actors[i]];
    const std::span<const PoolVector> nodes(input.node_geometry.data() + a.first_node,
                                            static_cast<size_t>(a.num_nodes));
    // All of the actor's proposals in one search (one grid over its nodes).
    std::vector<PoolVector> steps;
    for (const Proposal& p : proposals[i]) {
      const std::vector<PoolVector> v = WaypointVectors(p.rollout);
      steps.insert(steps.end(), v.begin(), v.end());
    }
    AppendPairs(BuildPoolPairs(steps, nodes, input.config.refine_radius_m), item * t,
                a.first_node, pairs);
    item += static_cast<int32_t>(proposals[i].size());
  }
  pairs.num_targets = item * t;
  return pairs;
}

absl::StatusOr<std::vector<ActorForecast>> Decode(const NetworkWeights& weights,
                                                  const SceneInput& input,
                                                  const NetworkOutput& output,
                                                  const input::Window& window,
                                                  std::span<const int32_t> tracks, int num_modes) {
  const ModelConfig& config = weights.config;
  const int t = config.future_steps;
  std::vector<int> actor_of_track(window.tracks.size(), -1);
  for (size_t a = 0; a < input.actors.size(); ++a) actor_of_track[input.actors[a].track_index] = static_cast<int>(a);
  std::vector<const SkippedActor*> skipped_of_track(window.tracks.size(), nullptr);
  for (const SkippedActor& s : input.skipped) skipped_of_track[s.track_index] = &s;

  std::vector<int> actors;
  for (int32_t track : tracks) {
    if (track < 0 || track >= static_cast<int32_t>(window.tracks.size())) {
      return absl::InvalidArgumentError(absl::StrFormat("track index %d out of range", track));
    }
    if (actor_of_track[track] >= 0) actors.push_back(actor_of_track[track]);
  }
  // Goals and proposals, actor by actor in parallel (each writes its own slot).
  // A single actor runs on the calling thread: a parallel region for one
  // item only adds the barrier, which on a busy machine waits for a thread
  // the scheduler has not run yet (10+ ms measured for a 1-actor scene).
  std::vector<std::vector<Goal>> goals(actors.size());
  std::vector<std::vector<Proposal>> proposals(actors.size());
  std::vector<absl::Status> failures(actors.size());
#pragma omp parallel for schedule(dynamic, 1) if (actors.size() > 1)
  for (size_t i = 0; i < actors.size(); ++i) {
    const int a = actors[i];
    goals[i] = SelectGoals(input, a, output, num_modes, GoalSelection::Of(config));
    for (const Goal& g : goals[i]) {
      auto p = ProposeTrajectory(g.position, g.heading, input.actors[a].speed_mps, config);
      if (!p.ok()) {
        failures[i] = absl::InternalError(
            absl::StrFormat("actor %s: proposal failed: %s",
                            window.tracks[input.actors[a].track_index].id, p.status().message()));
        break;
      }
      proposals[i].push_back(*std::move(p));
    }
  }
  for (const absl::Status& f : failures) {
    if (!f.ok()) return f;
  }

  RowMatrix residuals;
  if (config.use_refinement) {
    const PoolPairs pairs = BuildRefinePairs(input, actors, proposals);
    residuals = RefineForward(weights, output.node_features, pairs, pairs.num_targets / t);
  }

  std::vector<ActorForecast> out;
  int32_t item = 0;
  size_t next = 0;
  for (int32_t track : tracks) {
    const int a = actor_of_track[track];
    if (a < 0) {
      absl::Status reason = skipped_of_track[track] != nullptr
                                ? skipped_of_track[track]->reason
                                : absl::FailedPreconditionError("actor was not encoded");
      out.push_back(KinematicFallback(window, track, std::move(reason), t));
      SetHeadings(window, out.back());
      continue;
    }
    const EncodedActor& actor = input.actors[a];
    ActorForecast f;
    f.track_index = track;
    f.roi_nodes = actor.num_nodes;
    double total = 0.0;
    for (size_t m = 0; m < proposals[next].size(); ++m, ++item) {
      const Proposal& p = proposals[next][m];
      const Goal& g = goals[next][m];
      std::vector<Vec2> points = p.rollout.positions;
      if (config.use_refinement) {
        std::vector<Vec2> sd(t);
        for (int k = 0; k < t; ++k) sd[k] = Vec2(residuals(item, 2 * k), residuals(item, 2 * k + 1));
        auto refined = ApplyFrenetResiduals(p.frame, p.rollout.arc_lengths, sd);
        if (!refined.ok()) return refined.status();
        points = *std::move(refined);
      }
      ModeForecast mode;
      for (const Vec2& q : points) mode.positions.push_back(ToMap(actor.frame, q));
      mode.goal = ToMap(actor.frame, g.position);
      if (g.stay) {
        mode.goal_anchor = ToMap(actor.frame, Vec2(0, 0));
      } else {
        const PoolVector& node = input.node_geometry[actor.first_node + g.node];
        mode.goal_anchor = ToMap(actor.frame, Vec2(node.x, node.y));
      }
      mode.proposal_end = ToMap(actor.frame, p.rollout.positions.back());
      mode.goal_node = g.stay ? -1 : actor.roi.nodes[g.node];
      mode.rule = p.bezier.rule;
      mode.probability = g.score;
      total += mode.probability;
      f.modes.push_back(std::move(mode));
    }
    for (ModeForecast& m : f.modes) {
      m.probability = total > 0 ? m.probability / total : 1.0 / static_cast<double>(f.modes.size());
    }
    ++next;
    SetHeadings(window, f);
    out.push_back(std::move(f));
  }
  return out;
}

}  // namespace lanercnn::model
