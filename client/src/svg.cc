#include "svg.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "absl/strings/str_format.h"

namespace lanercnn::client {
namespace {

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

const char* const kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e",
                                "#17becf", "#e377c2", "#8c564b", "#bcbd22", "#7f7f7f"};

}  // namespace

std::vector<double> SceneBounds(const v1::PredictRequest& request,
                                const v1::PredictResponse& response, double margin_m) {
  double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
  auto add = [&](double x, double y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  };
  for (const v1::Actor& a : request.actors()) {
    for (const v1::ActorState& s : a.states()) add(s.x(), s.y());
  }
  for (const v1::ActorForecast& f : response.forecasts()) {
    for (const v1::ForecastMode& m : f.modes()) {
      for (const v1::Waypoint& w : m.waypoints()) add(w.x(), w.y());
    }
  }
  if (!std::isfinite(x0)) {
    x0 = y0 = -margin_m;
    x1 = y1 = margin_m;
  }
  return {x0 - margin_m, y0 - margin_m, x1 + margin_m, y1 + margin_m};
}

std::string RenderSvg(const v1::PredictRequest& request, const v1::PredictResponse& response,
                      const std::vector<v1::Lane>& lanes, const SvgOptions& options) {
  const std::vector<double> b = SceneBounds(request, response, options.margin_m);
  const double w_m = b[2] - b[0], h_m = b[3] - b[1];
  const double scale = options.width_px / w_m;
  const int height_px = static_cast<int>(std::ceil(h_m * scale)) + 40;
  auto X = [&](double x) { return (x - b[0]) * scale; };
  auto Y = [&](double y) { return (b[3] - y) * scale + 40; };
  auto path = [&](const auto& points) {
    std::string d;
    for (const auto& [x, y] : points) {
      d += absl::StrFormat("%s%.1f,%.1f", d.empty() ? "M" : " L", X(x), Y(y));
    }
    return d;
  };

  std::string out = absl::StrFormat(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\" "
      "font-family=\"sans-serif\" font-size=\"12\">\n",
      options.width_px, height_px, options.width_px, height_px);
  out += absl::StrFormat("<rect width=\"%d\" height=\"%d\" fill=\"#fbfbf8\"/>\n", options.width_px,
                         height_px);
  const std::string title =
      options.title.empty()
          ? absl::StrFormat("%s v%d · model %s v%d · %d forecast, %d skipped", response.map_id(),
                            response.map_version(), response.model().name(),
                            response.model().version(), response.forecasts_size(),
                            response.skipped_actors_size())
          : options.title;
  out += absl::StrFormat("<text x=\"8\" y=\"18\" font-size=\"14\">%s</text>\n", Escape(title));

  // Lanes.
  out += "<g fill=\"none\" stroke-linecap=\"round\">\n";
  for (const v1::Lane& lane : lanes) {
    for (const auto* bound : {&lane.left_boundary(), &lane.right_boundary()}) {
      if (bound->empty()) continue;
      std::vector<std::pair<double, double>> pts;
      for (const v1::Point2& p : *bound) pts.emplace_back(p.x(), p.y());
      out += absl::StrFormat("<path d=\"%s\" stroke=\"#b8b8b0\" stroke-width=\"1\"/>\n", path(pts));
    }
    std::vector<std::pair<double, double>> pts;
    for (const v1::Point2& p : lane.centerline()) pts.emplace_back(p.x(), p.y());
    out += absl::StrFormat(
        "<path d=\"%s\" stroke=\"%s\" stroke-width=\"%.1f\" stroke-dasharray=\"6 4\"/>\n",
        path(pts), lane.attributes().is_intersection() ? "#d9d3bf" : "#cfcfc8",
        std::max(1.0, 0.15 * scale));
  }
  out += "</g>\n";

  // Forecasts under the histories.
  std::set<std::string> forecast_ids;
  int colour = 0;
  out += "<g fill=\"none\" stroke-linecap=\"round\" stroke-linejoin=\"round\">\n";
  for (const v1::ActorForecast& f : response.forecasts()) {
    forecast_ids.insert(f.actor_id());
    const char* c = kPalette[colour++ % 10];
    const v1::Actor* actor = nullptr;
    for (const v1::Actor& a : request.actors()) {
      if (a.id() == f.actor_id()) actor = &a;
    }
    for (int m = f.modes_size() - 1; m >= 0; --m) {
      const v1::ForecastMode& mode = f.modes(m);
      std::vector<std::pair<double, double>> pts;
      if (actor != nullptr && actor->states_size() > 0) {
        pts.emplace_back(actor->states(actor->states_size() - 1).x(),
                         actor->states(actor->states_size() - 1).y());
      }
      for (const v1::Waypoint& w : mode.waypoints()) pts.emplace_back(w.x(), w.y());
      const double opacity = 0.2 + 0.8 * std::clamp(mode.probability(), 0.0, 1.0);
      out += absl::StrFormat(
          "<path d=\"%s\" stroke=\"%s\" stroke-width=\"2.5\" stroke-opacity=\"%.2f\"><title>%s "
          "mode %d p=%.3f</title></path>\n",
          path(pts), c, opacity, Escape(f.actor_id()), m + 1, mode.probability());
      if (!pts.empty()) {
        out += absl::StrFormat(
            "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"3\" fill=\"%s\" fill-opacity=\"%.2f\"/>\n",
            X(pts.back().first), Y(pts.back().second), c, opacity);
        out += absl::StrFormat(
            "<text x=\"%.1f\" y=\"%.1f\" font-size=\"10\" fill=\"%s\">%.0f%%</text>\n",
            X(pts.back().first) + 4, Y(pts.back().second) - 4, c, 100 * mode.probability());
      }
    }
  }
  out += "</g>\n";

  // Histories and present positions.
  out += "<g fill=\"none\" stroke-linecap=\"round\">\n";
  for (const v1::Actor& a : request.actors()) {
    if (a.states_size() == 0) continue;
    std::vector<std::pair<double, double>> pts;
    for (const v1::ActorState& s : a.states()) pts.emplace_back(s.x(), s.y());
    const bool forecast = forecast_ids.count(a.id()) > 0;
    out += absl::StrFormat("<path d=\"%s\" stroke=\"%s\" stroke-width=\"2\"/>\n", path(pts),
                           forecast ? "#222" : "#999");
    const auto& last = pts.back();
    out += absl::StrFormat(
        "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"4\" fill=\"%s\"><title>%s</title></circle>\n",
        X(last.first), Y(last.second), forecast ? "#222" : "#999", Escape(a.id()));
    out += absl::StrFormat("<text x=\"%.1f\" y=\"%.1f\" fill=\"#333\">%s</text>\n",
                           X(last.first) + 6, Y(last.second) + 14, Escape(a.id()));
  }
  out += "</g>\n";

  // Scale bar: 10 m.
  const double bar = 10 * scale;
  out += absl::StrFormat(
      "<g stroke=\"#333\" stroke-width=\"2\"><line x1=\"10\" y1=\"%d\" x2=\"%.1f\" y2=\"%d\"/></g>"
      "<text x=\"10\" y=\"%d\">10 m</text>\n",
      height_px - 12, 10 + bar, height_px - 12, height_px - 18);
  out += "</svg>\n";
  return out;
}

}  // namespace lanercnn::client
