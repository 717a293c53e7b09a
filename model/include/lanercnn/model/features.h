// Node features of a LaneRoI (paper 3.2), in the actor's frame.
//
// Every feature is expressed in the actor frame: origin at the actor's
// present position, +x along its present heading. So the features (and
// everything the network computes from them) are invariant to a rigid motion
// of the whole scene. Row k describes LaneRoI node k; columns (P = past
// steps, D = P - 1 past displacements):
//
//   0, 1      node centre (x, y), metres
//   2, 3      node direction (cos, sin) relative to the actor heading
//   4         signed curvature of the lane at the node, 1/m (positive = left)
//   5, 6      lane turns left / right (one-hot; straight or unknown = 0, 0)
//   7         lane is in an intersection
//   8         lane has traffic control (light, stop, yield, all-way stop)
//   9         lane is not a general vehicle lane (bus, bike)
//   10        1 when the actor's motion features below are present (node
//             within `actor_clamp_m` of the actor's present position), else 0
//   11 + 4d.. for each past displacement d = 0 .. D-1 (oldest first): its
//             start relative to the node centre and the displacement itself,
//             both in the node's own frame (x along the node): 4 numbers;
//             zero when either end of the displacement is missing or the node
//             is farther than `actor_clamp_m` from the actor (the paper's clamp).
#ifndef LANERCNN_MODEL_FEATURES_H_
#define LANERCNN_MODEL_FEATURES_H_

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "lanercnn/input/window.h"
#include "lanercnn/mapdb/region_graph.h"
#include "lanercnn/model/laneroi.h"

namespace lanercnn::model {

struct FeatureOptions {
  int past_steps = 20;
  double actor_clamp_m = 5.0;
};

inline constexpr int kNodeStaticFeatures = 11;
inline int NodeFeatureDim(const FeatureOptions& o) { return kNodeStaticFeatures + 4 * (o.past_steps - 1); }

// The actor's present pose: the frame of every feature.
struct ActorFrame {
  double x = 0.0;
  double y = 0.0;
  double heading = 0.0;
  // False when neither a recorded heading nor a displacement gave it (a
  // parked actor, one seen once): heading is then 0 in the map frame, which
  // callers with a map replace by the lane's direction (EncodeScene).
  bool heading_observed = true;
};

// The actor frame of `track`: its present position, and its present heading
// when recorded, else the direction of its last displacement of >= 0.1 m,
// else 0. InvalidArgument when the present step is not valid.
absl::StatusOr<ActorFrame> ActorFrameOf(const input::Window& window, const input::WindowTrack& track);

// Features of `roi`'s nodes for `track` (the window's past steps only), in
// `frame` when given, else in ActorFrameOf(window, track).
absl::StatusOr<Eigen::MatrixXf> NodeFeatures(const mapdb::RegionGraph& region, const LaneRoi& roi,
                                             const input::Window& window,
                                             const input::WindowTrack& track,
                                             const FeatureOptions& options = {},
                                             const ActorFrame* frame = nullptr);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_FEATURES_H_
