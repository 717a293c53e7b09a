// SceneInput: everything non-learned the network consumes for one scene,
// built once per request (the engine) or once per training window (the
// trainer caches it): each actor's LaneRoI and node features, the LaneRoIs
// stacked into one block-diagonal graph, the global graph of the interactor,
// and the LanePool neighbourhoods with their relative poses.
//
// Stacking: actor a's nodes are rows [first_node, first_node + num_nodes) of
// every per-node matrix; relation edges carry stacked indices, so one
// LaneConv over the stacked graph is a LaneConv over every LaneRoI at once
// (no edge crosses two RoIs).
//
// Frames: node features, node geometry and the shortcut's past vectors are in
// their actor's frame. The interactor's poses are computed in the map frame
// between the two nodes involved and expressed in the receiving node's own
// frame, so every input is invariant to a rigid motion of the scene.
#ifndef LANERCNN_MODEL_SCENE_INPUT_H_
#define LANERCNN_MODEL_SCENE_INPUT_H_

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/input/window.h"
#include "lanercnn/mapdb/region_graph.h"
#include "lanercnn/model/features.h"
#include "lanercnn/model/lane_conv.h"
#include "lanercnn/model/laneroi.h"
#include "lanercnn/model/layers.h"
#include "lanercnn/model/model_config.h"

namespace lanercnn::model {

// A directed 2-D vector for LanePool: its midpoint, direction and length.
struct PoolVector {
  double x = 0.0;
  double y = 0.0;
  double heading = 0.0;
  double length = 0.0;
};

struct EncodedActor {
  int32_t track_index = 0;  // Into window.tracks.
  ActorFrame frame;         // Map frame pose of the actor frame.
  double speed_mps = 0.0;   // Present speed (>= 0).
  LaneRoi roi;
  int32_t first_node = 0;   // Stacked row of the RoI's local node 0.
  int32_t num_nodes = 0;
};

// An actor without a LaneRoI, and why (off the map, unusable history, too
// large a RoI). The engine still forecasts it kinematically.
struct SkippedActor {
  int32_t track_index = 0;
  absl::Status reason;
};

struct SceneInput {
  ModelConfig config;
  std::vector<EncodedActor> actors;
  std::vector<SkippedActor> skipped;

  // Stacked LaneRoI nodes.
  RowMatrix node_features;                  // nodes x config.node_feature_dim().
  std::vector<PoolVector> node_geometry;    // In the node's actor frame.
  std::vector<int32_t> node_region_index;   // Region node of each stacked node.
  GraphRelations roi_graph;                 // Block-diagonal.

  // Shortcut: target a * past_vectors + t is actor a's displacement t (oldest
  // first, in its frame); sources are stacked nodes of the same actor.
  PoolPairs shortcut_pairs;
  std::vector<uint8_t> shortcut_valid;

  // Interactor: the global graph is the union of the RoIs' region nodes.
  std::vector<int32_t> global_nodes;        // Region node indices, ascending.
  GraphRelations global_graph;
  PoolPairs gather_pairs;                   // Target global node <- stacked node.
  PoolPairs scatter_pairs;                  // Target stacked node <- global node.

  int32_t num_nodes() const { return static_cast<int32_t>(node_geometry.size()); }
};

// The present speed of `track` (m/s): the recorded velocity when given, else
// a least-squares fit through the last valid steps (up to 5, over at most
// 0.5 s); 0 for an actor seen once.
double EstimatePresentSpeed(const input::Window& window, const input::WindowTrack& track);

// The actor's past as the LaneRoI builder wants it (map frame).
ActorHistory HistoryOf(const input::Window& window, const input::WindowTrack& track);

// The box a region must cover for all of `tracks`' LaneRoIs.
mapdb::Box2 SceneRegion(const input::Window& window, std::span<const int32_t> tracks,
                        const ModelConfig& config);

// Pairs (target t, source s) with |centre_s - midpoint_t| <= radius (+0.1 mm
// so that rounding cannot break the exact ties of 1 m node spacing), pose in
// t's frame; ordered by target, then source.
PoolPairs BuildPoolPairs(std::span<const PoolVector> targets, std::span<const PoolVector> sources,
                         double radius);

// Appends `part` to `into`, shifting its target and source indices (the
// stacking of per-actor pairs). `into.num_targets` is not changed.
void AppendPairs(const PoolPairs& part, int32_t target_offset, int32_t source_offset,
                 PoolPairs& into);

// The relative pose of `source` in `target`'s frame (one PoolPairs row).
void RelativePose(const PoolVector& target, const PoolVector& source, float* out);

// Encodes `tracks` (indices into window.tracks) on `region`, which must
// cover SceneRegion(). Actors that cannot get a LaneRoI land in `skipped`
// with the reason; InvalidArgument only for a window without a present step
// or a bad track index. A window with fewer past steps than the model's is
// encoded as if its oldest steps were unobserved (input::WithPastSteps), and
// gives the same input as that padded window.
struct EncodeTimings {
  double laneroi_ms = 0.0;   // LaneRoiBuilder (adjacency + every Build).
  double features_ms = 0.0;  // Everything else.
};
absl::StatusOr<SceneInput> EncodeScene(const mapdb::RegionGraph& region,
                                       const input::Window& window,
                                       std::span<const int32_t> tracks, const ModelConfig& config,
                                       EncodeTimings* timings = nullptr);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_SCENE_INPUT_H_
