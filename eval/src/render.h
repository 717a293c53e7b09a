// Pictures of one forecasting window: a standalone SVG showing the lanes, each
// target's history, its ground-truth future, the predicted modes shaded by
// probability and the other actors, for looking at chosen windows by eye (and
// for the README; docs/evaluation.md, "Pictures").
//
// Promises of RenderWindowSvg:
//   * the output is a well-formed, standalone SVG 1.1 document (xmlns and
//     viewBox set, no external resources, no scripts);
//   * it is deterministic: the same inputs give byte-identical output (every
//     coordinate is printed with two decimals, elements in input order);
//   * every piece of caller text (ids, source, title) is XML-escaped, and bytes
//     that are not valid UTF-8 or not allowed in XML become U+FFFD;
//   * it never throws and accepts anything: non-finite points are skipped,
//     out-of-range options fall back to their defaults, missing lanes or
//     predictions simply leave those layers out.
//
// Lanes come from a LaneGraph (centrelines, and boundaries where the map has
// them) or, when only a RegionGraph is at hand, from its 1 m segments (no
// boundaries). When both are given the LaneGraph is drawn and the RegionGraph
// ignored, since it is the richer of the two. Only geometry inside the view is
// written: polylines are clipped to the view box, so a whole city map costs
// no more than the lanes in the picture.
//
// Element classes (stable; tests and stylesheets rely on them): "lane-surface",
// "lane-boundary", "lane-centre", "lane-arrow" (each with an " intersection"
// suffix class for intersection lanes), "context-tail", "context-box",
// "target-past", "target-past-dot", "ground-truth", "target-box",
// "target-heading", "target-label", "mode" (one polyline per predicted mode; stroke-opacity
// carries the probability), "mode-end", "mode-label", "legend", "scale-bar",
// "title".
#ifndef LANERCNN_EVAL_SRC_RENDER_H_
#define LANERCNN_EVAL_SRC_RENDER_H_

#include <string>
#include <vector>

#include "lanercnn/eval/prediction.h"
#include "lanercnn/input/window.h"
#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/mapdb/region_graph.h"

namespace lanercnn::eval {

struct RenderOptions {
  double width_px = 900;  // Image width; the height follows from the view's aspect.
  double margin_m = 15;   // Added around the fitted view on every side.
  bool show_context_actors = true;
  bool show_lane_boundaries = true;
  // Headline, e.g. "minADE6 0.42 m, minFDE6 0.97 m". Empty: the window id.
  // The id, source, map and time are always shown on the line below it.
  std::string title;
  // 0: fit every target's past, future and predicted modes (plus margin_m).
  // > 0: a square of this half-width around the first target's present.
  double view_radius_m = 0;
};

// Where the map sits in the picture. Pixel of a world point:
//   px = (x - world.min_x) * scale_px_per_m
//   py = map_top_px + (world.max_y - y) * scale_px_per_m   (y flipped: north up)
// The fitted view is widened (or heightened) about its centre so that its
// height is between 0.5 and 1.0 times its width, which keeps a straight road
// from becoming a thin strip.
struct RenderView {
  mapdb::Box2 world;            // Metres, the visible part of the map.
  double scale_px_per_m = 1.0;
  double map_top_px = 0.0;      // Height of the title band above the map.
  double map_height_px = 0.0;
  double width_px = 0.0;        // Whole image.
  double height_px = 0.0;       // Title band + map + legend band.

  mapdb::Point2 ToPixel(mapdb::Point2 p) const {
    return {(p.x - world.min_x) * scale_px_per_m, map_top_px + (world.max_y - p.y) * scale_px_per_m};
  }
};

// The view RenderWindowSvg uses for these inputs.
RenderView ComputeRenderView(const input::Window& window,
                             const std::vector<MultiModalPrediction>& predictions,
                             const RenderOptions& options);

// `predictions[i]` belongs to the target `window.target_indices[i]`; the list
// may be empty or shorter than the targets (those targets get no modes). Mode
// opacity is 0.15 + 0.85 * p / p_max, so the best mode is opaque and the
// ordering of opacities is that of the probabilities; labels show the top
// three modes' probabilities normalised over the target's modes. The ground
// truth and the modes start at the target's present position so that they
// join its history.
std::string RenderWindowSvg(const input::Window& window, const mapdb::RegionGraph* lanes_or_null,
                            const mapdb::LaneGraph* full_lanes_or_null,
                            const std::vector<MultiModalPrediction>& predictions,
                            const RenderOptions& options);

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_SRC_RENDER_H_
