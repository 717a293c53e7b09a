// Map-relative output decoding (paper 3.4, supp A): from the per-node goal
// heads to K scored trajectories per actor.
//
//  1. Goals: each node's goal is its centre plus the predicted residual
//     (along, across in the node's frame); its heading is the node's plus
//     atan2(sin, cos). Nodes are taken by decreasing logit; a goal closer
//     than goal_dedup_m to an accepted one is dropped (the lower-scored of
//     the two, since accepted goals score higher), until K are accepted. If
//     de-duplication leaves fewer than K, the dropped goals fill the rest in
//     score order (a RoI of fewer than K nodes gives fewer modes).
//  2. Proposal: MakeBezierProposalFromHeadings from the actor's present pose
//     (the origin of its frame, heading 0) to the goal pose, then
//     RolloutConstantAcceleration at the actor's present speed.
//  3. Refinement: the proposal's waypoint steps (origin -> w_1, w_1 -> w_2,
//     ...) are pooled from the RoI's final embeddings; the head's (ds, dd)
//     per waypoint are applied in the proposal's Frenet frame
//     (ApplyFrenetResiduals).
//  4. Probabilities: sigmoid(logit) of each selected goal, normalised over
//     the actor's modes (they sum to 1).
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
  int32_t node = 0;      // Local index in the actor's RoI.
  float logit = 0.f;
  Vec2 position;         // Actor frame.
  double heading = 0.0;  // Actor frame.
};

// The goal node `local` of actor `actor` predicts (step 1, without selection).
Goal GoalOfNode(const SceneInput& input, int actor, int32_t local, const NetworkOutput& output);

// Step 1 for one actor.
std::vector<Goal> SelectGoals(const SceneInput& input, int actor, const NetworkOutput& output,
                              int num_modes, double dedup_m);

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
  Vec2 goal;                    // Map frame, before refinement.
  int32_t goal_node = -1;       // Region node index; -1 for kinematic modes.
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
