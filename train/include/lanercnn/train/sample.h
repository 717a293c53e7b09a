// TrainingSample: one window made ready for training — the network's input
// (SceneInput, from model/'s EncodeScene, the only LaneRoI / feature code),
// the labels of its supervised actors, and the window itself (for the
// ground truth and for validation through the engine's Decode).
//
// Which actors a window encodes and supervises (SampleOptions):
//  * supervised: the window's targets (scenes' TargetRule: by default vehicles
//    observed at every past and future step) that get a LaneRoI and a label;
//    with max_supervised_actors > 0, only that many: the targets nearest (at
//    the present) to one target drawn by a seeded hash of the window id;
//  * context (LaneRoIs that take part in the interactor): every track of the
//    window, as the engine does, or with context_radius_m > 0 only the tracks
//    within that distance of a supervised actor at the present (cheaper:
//    the network's cost is linear in the stacked RoI nodes).
//  * history truncation: with truncation.probability > 0, each track of the
//    window (targets and context alike) keeps, with that probability, only its
//    last L past steps, L uniform in [truncation.min_steps, past_steps - 1];
//    the older steps become unobserved, as a track that has just appeared is
//    to the server. The draw is a seeded hash of (window id, track id), so a
//    sample is a function of its window and the options.
#ifndef LANERCNN_TRAIN_SAMPLE_H_
#define LANERCNN_TRAIN_SAMPLE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/region_graph.h"
#include "lanercnn/model/model_config.h"
#include "lanercnn/model/scene_input.h"
#include "lanercnn/scenes/windows.h"
#include "lanercnn/train/labels.h"

namespace lanercnn::train {

struct HistoryTruncation {
  double probability = 0.0;  // 0: every track keeps its whole past.
  int min_steps = 2;         // Observed past steps kept at least, the present included.
};

struct SampleOptions {
  int max_supervised_actors = 0;  // 0: every target.
  double context_radius_m = 0.0;  // 0: every track of the window is context.
  HistoryTruncation truncation;
  LabelOptions labels;
  uint64_t seed = 0;              // Of the capped selection.
};

struct SampleStats {
  int32_t tracks = 0;         // In the window.
  int32_t context = 0;        // Asked to be encoded.
  int32_t encoded = 0;        // Got a LaneRoI.
  int32_t candidates = 0;     // Targets considered for supervision.
  int32_t unlabelled = 0;     // Of those: no LaneRoI, or no label (NotFound / FailedPrecondition).
};

struct TrainingSample {
  input::Window window;
  model::SceneInput input;
  std::vector<ActorLabel> labels;  // One per supervised actor.
  SampleStats stats;
};

// The tracks to encode for `window` and the targets to supervise (rules above).
struct ActorSelection {
  std::vector<int32_t> context;     // Track indices, ascending.
  std::vector<int32_t> supervised;  // Track indices (a subset of context).
};
ActorSelection SelectActors(const input::Window& window, const SampleOptions& options);

// The region SelectActors' context needs (SceneRegion of those tracks).
mapdb::Box2 SampleRegion(const input::Window& window, const SampleOptions& options,
                         const model::ModelConfig& config);

// `window` with the truncation of `options` applied (a copy when it applies).
input::Window TruncateHistories(const input::Window& window, const SampleOptions& options);

// Encodes and labels `window` on `region` (which covers SampleRegion); the
// sample's window is the truncated one.
absl::StatusOr<TrainingSample> BuildSample(const mapdb::RegionGraph& region,
                                           const input::Window& window,
                                           const model::ModelConfig& config,
                                           const SampleOptions& options);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SAMPLE_H_
