// Training labels of one supervised actor, from its window's ground-truth
// future (paper 3.5, supp C). Only the trainer sees the future; the network's
// inputs (SceneInput) never do.
//
//  * positive node: the RoI node whose centre is closest to the ground-truth
//    end point (ties: the lower local index);
//  * negatives: every RoI node whose centre is more than `negative_radius_m`
//    (6 m) from the end point; the nodes between are "don't care";
//  * goal regression target of the positive node, in the node's frame as the
//    reg head predicts it (decode.h GoalOfNode): along and across offsets of
//    the end point from the node centre, sin and cos of the ground-truth final
//    heading minus the node heading;
//  * the future itself in the actor frame (refinement targets are made from
//    it on the fly against the proposal, FrenetResiduals).
// The ground-truth final heading is the recorded heading at the last step when
// the source gives one, else the direction to the end point from the latest
// future point at least 0.1 m before it (eval's EstimateFinalState rule), else
// the actor's present heading.
// An actor is not labelled (NotFound) when its end point is farther than
// `max_positive_distance_m` from every node of its RoI: the closest node is
// then no sensible goal class (the actor leaves its lanes: parking, off-map),
// and FailedPrecondition when its future is not observed at every step.
#ifndef LANERCNN_TRAIN_LABELS_H_
#define LANERCNN_TRAIN_LABELS_H_

#include <array>
#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/input/window.h"
#include "lanercnn/model/geometry.h"
#include "lanercnn/model/scene_input.h"

namespace lanercnn::train {

struct LabelOptions {
  double negative_radius_m = 6.0;
  double max_positive_distance_m = 6.0;
};

struct ActorLabel {
  int32_t actor = 0;             // Index into SceneInput::actors.
  int32_t positive = 0;          // Local node index in the actor's RoI.
  float positive_distance_m = 0.f;
  std::array<float, 4> goal_target = {0.f, 0.f, 0.f, 1.f};  // along, across, sin, cos.
  std::vector<model::Vec2> future;  // future_steps points, actor frame.
};

absl::StatusOr<ActorLabel> MakeActorLabel(const model::SceneInput& input,
                                          const input::Window& window, int32_t actor,
                                          const LabelOptions& options);

// The goal regression target of `node` toward `end` whose final heading is
// `end_heading` (both in the actor frame): the rule above for any node.
std::array<float, 4> GoalTargetOf(const model::PoolVector& node, const model::Vec2& end,
                                  double end_heading);

// The goal target of the label's node `local` toward its end (its final
// heading recovered from the positive's target): what a node near the end
// regresses when the trainer's reg_radius_m asks for more than the positive.
std::array<float, 4> GoalTargetAt(const model::SceneInput& input, const ActorLabel& label,
                                  int32_t local);

// Local indices of the actor's RoI nodes farther than `radius_m` from the end
// point of `label.future`.
std::vector<int32_t> NegativeNodes(const model::SceneInput& input, const ActorLabel& label,
                                   double radius_m);

// The ground-truth heading of `track` in the map frame at future step
// `future_steps` (rule above; `present_heading` is the fallback).
double GroundTruthFinalHeading(const input::Window& window, const input::WindowTrack& track,
                               int future_steps, double present_heading);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_LABELS_H_
