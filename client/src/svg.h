// An SVG picture of one forecast: the lanes around the scene (centrelines and
// boundaries from QueryLanes), every actor's history and present position,
// and each forecast mode as a line whose opacity grows with its
// probability, with a 10 m scale bar. x east, y north (the picture is not
// mirrored).
#ifndef LANERCNN_CLIENT_SRC_SVG_H_
#define LANERCNN_CLIENT_SRC_SVG_H_

#include <string>
#include <vector>

#include "lanercnn/v1/forecaster.pb.h"
#include "lanercnn/v1/map_service.pb.h"

namespace lanercnn::client {

struct SvgOptions {
  int width_px = 900;
  double margin_m = 15.0;  // Around the actors and forecasts.
  std::string title;
};

// The box (min x, min y, max x, max y) the picture shows: every history and
// waypoint plus the margin.
std::vector<double> SceneBounds(const v1::PredictRequest& request,
                                const v1::PredictResponse& response, double margin_m);

std::string RenderSvg(const v1::PredictRequest& request, const v1::PredictResponse& response,
                      const std::vector<v1::Lane>& lanes, const SvgOptions& options = {});

}  // namespace lanercnn::client

#endif  // LANERCNN_CLIENT_SRC_SVG_H_
