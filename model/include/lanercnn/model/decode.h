// Map-relative output decoding (paper 3.4, supp A): from the per-node goal
// heads to K scored trajectories per actor.
//
//  1. Goals: each node's goal is its centre plus the predicted residual
//     (along, across in the node's frame); its heading is the node's plus
//     atan2(sin, cos). Nodes are taken by decreasing logit; a goal too close
//     to an accepted one is dropped (the lower-scored of the two, since
//     accepted goals score higher), until K are accepted. Too close is
//     either isotropic (nearer than goal_dedup_m) or, with goal_nms_across_m
//     > 0, inside an ellipse in the accepted goal's frame, with its own
//     semi-axes across the accepted goal's heading and along it; the along
//     one grows with the actor's speed as the INTERACTION miss threshold
//     does (constant up to 1.4 m/s, constant again from 11 m/s, linear
//     between). Why: the network's best goals are mostly on the right path
//     and the misses are along it, so goals on one path may sit closer
//     together (1.5 m at low speed, 2 m fast, by default) than the 2 m
//     circle allowed, while goals across keep their 2 m. If de-duplication
//     leaves fewer than K, the dropped goals fill the rest in score order (a
//     RoI of fewer than K nodes gives fewer modes).
//     Stay rule: for an actor slower than stay_speed_mps, when some of those
//     K goals lie within stay_radius_m of its present position (the network
//     itself counts staying among its hypotheses), they are replaced by one
//     stay goal at the present position (heading 0) whose score is the sum
//     of theirs, and it is the first mode; selection then runs again with
//     the stay goal accepted first (it suppresses every goal within
//     stay_radius_m of the present, and its NMS neighbourhood), to fill the
//     freed slots. Why: the classifier is trained with every node within
//     6 m of the truth as "don't care", so for a waiting car the nodes just
//     ahead of it score alike and the top one, a metre or more ahead, sets
//     it in motion; yet a car at a standstill mostly stays there for 3 s.
//     Its proposal from the present to the present is a standstill, refined
//     like any other. The remaining modes follow in score order.
//  2. Proposal: MakeBezierProposalFromHeadings from the actor's present pose
//     (the origin of its frame, heading 0) to the goal pose, then
//     RolloutConstantAcceleration at the actor's present speed.
//  3. Refinement: the proposal's waypoint steps (origin -> w_1, w_1 -> w_2,
//     ...) are pooled from the RoI's final embeddings; the head's (ds, dd)
//     per waypoint are applied in the proposal's Frenet frame
//     (ApplyFrenetResiduals).
//  4. Probabilities: each selected goal's score (sigmoid(logit), summed for
//     a stay goal), normalised over the actor's modes (they sum to 1).
//  5. Headings: each waypoint's direction of travel (WaypointHeadings), so
//     every consumer reports the same headings.
// Everything is computed in the actor frame and mapped to the map frame last.
#ifndef LANERCNN_MODEL_DECODE_H_
#define LANERCNN_MODEL_DECODE_H_

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/input/window.h"
#include "lanercnn/model/geometry.h"
#include "lanercnn/model/network.h"
#include "lanercnn/model/scene_input.h"

namespace lanercnn::model {

struct Goal {
  int32_t node = 0;      // Local index in the actor's RoI; -1 for a stay goal.
  float logit = 0.f;     // A stay goal: the highest of the goals it replaces.
  Vec2 position = Vec2::Zero();  // Actor frame.
  double heading = 0.0;  // Actor frame.
  // sigmoid(logit); a stay goal's is the sum over the goals it replaces
  // (one hypothesis, so their scores add).
  double score = 0.0;
  bool stay = false;
};

// The goal node `local` of actor `actor` predicts (step 1, without selection).
Goal GoalOfNode(const SceneInput& input, int actor, int32_t local, const NetworkOutput& output);

// How step 1 selects: Of() reads ModelConfig's decoding fields; a
// default-constructed one is the isotropic 2 m rule without the stay rule.
struct GoalSelection {
  double dedup_m = 2.0;        // Isotropic radius, used when across_m is 0.
  double across_m = 0.0;       // Ellipse semi-axis across the accepted goal's heading.
  double along_m = 2.0;        // Semi-axis along it up to 1.4 m/s ...
  double along_fast_m = 4.0;   // ... and from 11 m/s, linear between.
  double stay_speed_mps = 0.0; // Stay rule for actors slower than this; 0: off.
  double stay_radius_m = 1.0;

  static GoalSelection Of(const ModelConfig& config);
  // The semi-axis along an accepted goal for an actor at `speed_mps`.
  double AlongRadius(double speed_mps) const;
  // Whether `accepted` (higher-scored, or a stay goal) suppresses
  // `candidate`; `along_m` is AlongRadius of the actor's speed.
  bool Suppresses(const Goal& accepted, const Goal& candidate, double along_m) const;
};

// Step 1 for one actor.
std::vector<Goal> SelectGoals(const SceneInput& input, int actor, const NetworkOutput& output,
                              int num_modes, const GoalSelection& selection);

struct Proposal {
  BezierProposal bezier;
  Rollout rollout;
  FrenetFrame frame;
};

// Step 2 (actor frame).
absl::StatusOr<Proposal> ProposeTrajectory(const Vec2& goal, double goal_heading, double speed_mps,
                                           const ModelConfig& config);

// The waypoint step vectors of a proposal (T of them): from the previous
// waypoint (the origin for the first) to this one; a step shorter than 1 mm
// takes the curve's heading there.
std::vector<PoolVector> WaypointVectors(const Rollout& rollout);

// Refinement pairs of `proposals` (one list per actor in `actors`, each
// proposal an item; items numbered actor by actor) from their actors' RoI
// nodes, sources as stacked node indices.
PoolPairs BuildRefinePairs(const SceneInput& input, const std::vector<int>& actors,
                           const std::vector<std::vector<Proposal>>& proposals);

// The heading of each point of `path`, a path that starts at `present`: the
// direction from the previous point (the present for the first) once the
// path moves more than 1 mm; before that the present's heading, else the
// direction of the path's first such motion, else 0. In (-pi, pi].
std::vector<double> WaypointHeadings(const input::GridState& present, std::span<const Vec2> path);

struct ModeForecast {
  std::vector<Vec2> positions;  // future_steps points, map frame.
  std::vector<double> headings; // One per position (WaypointHeadings), radians.
  double probability = 0.0;     // The actor's modes' probabilities sum to 1.
  Vec2 goal = Vec2::Zero();     // Map frame, before refinement.
  // Where the end point is made, map frame: the goal node's position (the
  // goal before its residual; the present for a stay goal), and the end of
  // the proposal's rollout (before the refinement's residuals).
  Vec2 goal_anchor = Vec2::Zero();
  Vec2 proposal_end = Vec2::Zero();
  int32_t goal_node = -1;       // Region node index; -1 for kinematic and stay modes.
  ProposalRule rule = ProposalRule::kStationary;
};

struct ActorForecast {
  int32_t track_index = 0;
  // Ok for a map-based forecast. Otherwise why the actor has no LaneRoI; it
  // then gets one constant-velocity mode (kinematic fallback).
  absl::Status status;
  int32_t roi_nodes = 0;            // Segments (nodes) of its LaneRoI; 0 for the fallback.
  std::vector<ModeForecast> modes;  // Best first.
};

// Steps 1-4 for `tracks` (track indices; each must be encoded or skipped in
// `input`). `window` gives the fallback actors' motion.
absl::StatusOr<std::vector<ActorForecast>> Decode(const NetworkWeights& weights,
                                                  const SceneInput& input,
                                                  const NetworkOutput& output,
                                                  const input::Window& window,
                                                  std::span<const int32_t> tracks, int num_modes);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_DECODE_H_
