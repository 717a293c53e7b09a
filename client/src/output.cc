#include "output.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "google/protobuf/util/json_util.h"

namespace lanercnn::client {
namespace {

std::string TypeShort(v1::ActorType t) {
  std::string name = v1::ActorType_Name(t);
  if (name.rfind("ACTOR_TYPE_", 0) == 0) name = name.substr(11);
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return name;
}

std::string ReasonShort(v1::ForecastSkipReason r) {
  std::string name = v1::ForecastSkipReason_Name(r);
  if (name.rfind("FORECAST_SKIP_REASON_", 0) == 0) name = name.substr(21);
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return name;
}

std::string MethodShort(v1::ForecastMethod m) {
  std::string name = v1::ForecastMethod_Name(m);
  if (name.rfind("FORECAST_METHOD_", 0) == 0) name = name.substr(16);
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return name;
}

const v1::Actor* FindActor(const v1::PredictRequest& request, const std::string& id) {
  for (const v1::Actor& a : request.actors()) {
    if (a.id() == id) return &a;
  }
  return nullptr;
}

}  // namespace

std::string FormatTable(const v1::PredictRequest& request, const v1::PredictResponse& response) {
  const std::string label =
      response.model_label().empty() ? "" : absl::StrFormat(" (%s)", response.model_label());
  std::string out = absl::StrFormat("map %s v%d, model %s v%d%s, request %s\n", response.map_id(),
                                    response.map_version(), response.model().name(),
                                    response.model().version(), label, response.request_id());
  out += absl::StrFormat("%-20s %-12s %-20s %4s %6s %10s %10s %8s\n", "ACTOR", "TYPE", "METHOD",
                         "MODE", "PROB", "END_X", "END_Y", "LENGTH");
  for (const v1::ActorForecast& f : response.forecasts()) {
    for (int m = 0; m < f.modes_size(); ++m) {
      const v1::ForecastMode& mode = f.modes(m);
      double length = 0;
      const v1::Actor* actor = FindActor(request, f.actor_id());
      double px = NAN, py = NAN;
      if (actor != nullptr && actor->states_size() > 0) {
        px = actor->states(actor->states_size() - 1).x();
        py = actor->states(actor->states_size() - 1).y();
      }
      for (const v1::Waypoint& w : mode.waypoints()) {
        if (std::isfinite(px)) length += std::hypot(w.x() - px, w.y() - py);
        px = w.x();
        py = w.y();
      }
      const v1::Waypoint* end =
          mode.waypoints().empty() ? nullptr : &mode.waypoints().Get(mode.waypoints_size() - 1);
      out +=
          absl::StrFormat("%-20s %-12s %-20s %4d %6.3f %10.2f %10.2f %8.1f\n",
                          m == 0 ? f.actor_id() : "", m == 0 ? TypeShort(f.actor_type()) : "",
                          m == 0 ? MethodShort(f.method()) : "", m + 1, mode.probability(),
                          end ? end->x() : NAN, end ? end->y() : NAN, length);
    }
  }
  for (const v1::SkippedActor& s : response.skipped_actors()) {
    out += absl::StrFormat("%-20s skipped: %s (%s)\n", s.actor_id(), ReasonShort(s.reason()),
                           s.message());
  }
  const v1::StageTimings& t = response.timings();
  out += absl::StrFormat(
      "timings (ms): total %.2f = queue %.2f + region %.2f + laneroi %.2f + features %.2f + "
      "network %.2f + decode %.2f (+ validation %.2f)\n",
      1e-3 * t.total_us(), 1e-3 * t.queue_us(), 1e-3 * t.region_load_us(), 1e-3 * t.lane_roi_us(),
      1e-3 * t.features_us(), 1e-3 * t.network_us(), 1e-3 * t.decode_us(),
      1e-3 * t.validation_us());
  return out;
}

std::string ToJson(const google::protobuf::Message& message) {
  std::string out;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = false;
  (void)google::protobuf::util::MessageToJsonString(message, &out, options);
  return out;
}

absl::StatusOr<geo::LocalFrame> Wgs84FrameOf(const v1::MapFrame& frame) {
  geo::FrameSpec spec;
  switch (frame.kind()) {
    case v1::MAP_FRAME_KIND_UTM: spec.kind = geo::FrameKind::kUtm; break;
    case v1::MAP_FRAME_KIND_MGRS: spec.kind = geo::FrameKind::kMgrs; break;
    case v1::MAP_FRAME_KIND_LOCAL_CARTESIAN: spec.kind = geo::FrameKind::kLocalCartesian; break;
    case v1::MAP_FRAME_KIND_TRANSVERSE_MERCATOR:
      spec.kind = geo::FrameKind::kTransverseMercator;
      break;
    default:
      return absl::FailedPreconditionError(absl::StrFormat(
          "map frame %s has no geodetic reference: coordinates stay local metres",
          v1::MapFrameKind_Name(frame.kind())));
  }
  spec.utm_zone = frame.utm_zone();
  spec.utm_north = frame.utm_north();
  spec.origin_x = frame.origin_x();
  spec.origin_y = frame.origin_y();
  if (frame.has_origin_lat()) spec.origin_lat = frame.origin_lat();
  if (frame.has_origin_lon()) spec.origin_lon = frame.origin_lon();
  if (frame.has_origin_alt()) spec.origin_alt = frame.origin_alt();
  return geo::LocalFrame::Create(spec);
}

absl::StatusOr<std::string> ToGeoJson(const v1::PredictRequest& request,
                                      const v1::PredictResponse& response,
                                      const geo::LocalFrame* wgs84) {
  absl::Status failed;
  auto point = [&](double x, double y) -> nlohmann::json {
    if (wgs84 == nullptr) return {x, y};
    auto ll = wgs84->ToWgs84({x, y});
    if (!ll.ok()) {
      if (failed.ok()) failed = ll.status();
      return {0.0, 0.0};
    }
    return {ll->lon, ll->lat};  // RFC 7946: longitude first.
  };
  nlohmann::json features = nlohmann::json::array();
  for (const v1::Actor& a : request.actors()) {
    nlohmann::json coords = nlohmann::json::array();
    for (const v1::ActorState& s : a.states()) coords.push_back(point(s.x(), s.y()));
    if (coords.empty()) continue;
    if (coords.size() == 1) coords.push_back(coords[0]);
    features.push_back(
        {{"type", "Feature"},
         {"geometry", {{"type", "LineString"}, {"coordinates", coords}}},
         {"properties",
          {{"kind", "history"}, {"actor_id", a.id()}, {"actor_type", TypeShort(a.type())}}}});
  }
  for (const v1::ActorForecast& f : response.forecasts()) {
    const v1::Actor* actor = FindActor(request, f.actor_id());
    for (int m = 0; m < f.modes_size(); ++m) {
      nlohmann::json coords = nlohmann::json::array();
      if (actor != nullptr && actor->states_size() > 0) {
        const auto& last = actor->states(actor->states_size() - 1);
        coords.push_back(point(last.x(), last.y()));
      }
      for (const v1::Waypoint& w : f.modes(m).waypoints()) coords.push_back(point(w.x(), w.y()));
      features.push_back({{"type", "Feature"},
                          {"geometry", {{"type", "LineString"}, {"coordinates", coords}}},
                          {"properties",
                           {{"kind", "forecast"},
                            {"actor_id", f.actor_id()},
                            {"method", MethodShort(f.method())},
                            {"mode", m + 1},
                            {"probability", f.modes(m).probability()}}}});
    }
  }
  if (!failed.ok()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("GeoJSON in WGS84: %s (write local metres instead with "
                        "--local-coordinates)",
                        failed.message()));
  }
  nlohmann::json doc = {{"type", "FeatureCollection"},
                        {"lanercnn",
                         {{"map_id", response.map_id()},
                          {"map_version", response.map_version()},
                          {"coordinates",
                           wgs84 != nullptr ? "WGS84 longitude, latitude (RFC 7946)"
                                            : "local metres of the map frame (x east, y "
                                              "north), not WGS84"}}},
                        {"features", features}};
  return doc.dump(1) + "\n";
}

std::string FormatMapTable(const std::vector<v1::MapInfo>& maps) {
  std::string out = absl::StrFormat("%-40s %7s %-18s %8s %9s %9s\n", "MAP", "VERSION", "FORMAT",
                                    "LANES", "SEGMENTS", "RELATIONS");
  for (const v1::MapInfo& m : maps) {
    std::string format = v1::MapFormat_Name(m.source_format());
    if (format.rfind("MAP_FORMAT_", 0) == 0) format = format.substr(11);
    out += absl::StrFormat("%-40s %7d %-18s %8d %9d %9d\n", m.map_id(), m.version(), format,
                           m.stats().lane_count(), m.stats().segment_count(),
                           m.stats().relation_count());
  }
  out += absl::StrFormat("%d maps\n", maps.size());
  return out;
}

std::string FormatMapInfo(const v1::MapInfo& m) {
  std::string out;
  out += absl::StrFormat("map        %s (version %d)\n", m.map_id(), m.version());
  out += absl::StrFormat("source     %s (%s, sha256 %s)\n", m.source_file_name(),
                         v1::MapFormat_Name(m.source_format()), m.source_sha256());
  out += absl::StrFormat("frame      %s: %s\n", v1::MapFrameKind_Name(m.frame().kind()),
                         m.frame().description());
  out += absl::StrFormat("bounds     [%.2f, %.2f] - [%.2f, %.2f]\n", m.bounds().min_x(),
                         m.bounds().min_y(), m.bounds().max_x(), m.bounds().max_y());
  out += absl::StrFormat("lanes      %d (%.0f m of centreline)\n", m.stats().lane_count(),
                         m.stats().total_lane_length());
  out += absl::StrFormat("segments   %d\n", m.stats().segment_count());
  out += absl::StrFormat("relations  %d (%d inferred)\n", m.stats().relation_count(),
                         m.stats().inferred_relation_count());
  out += absl::StrFormat("warnings   %d\n", m.warning_count());
  return out;
}

std::string FormatLaneTable(const std::vector<v1::Lane>& lanes) {
  std::string out =
      absl::StrFormat("%7s %-16s %8s %9s %-10s %5s %5s %4s %4s %8s\n", "LANE", "SOURCE", "LENGTH",
                      "DISTANCE", "TURN", "PRED", "SUCC", "LEFT", "RGHT", "INTERSEC");
  for (const v1::Lane& l : lanes) {
    std::string turn = v1::TurnDirection_Name(l.attributes().turn_direction());
    if (turn.rfind("TURN_DIRECTION_", 0) == 0) turn = turn.substr(15);
    out += absl::StrFormat(
        "%7d %-16s %8.1f %9s %-10s %5d %5d %4d %4d %8s\n", l.lane_id(), l.source_id(), l.length(),
        l.has_distance() ? absl::StrFormat("%.2f", l.distance()) : "-", turn, l.predecessors_size(),
        l.successors_size(), l.left_neighbors_size(), l.right_neighbors_size(),
        l.attributes().is_intersection() ? "yes" : "no");
  }
  out += absl::StrFormat("%d lanes\n", lanes.size());
  return out;
}

}  // namespace lanercnn::client
