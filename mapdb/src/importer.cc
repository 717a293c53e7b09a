#include "lanercnn/mapdb/importer.h"

#include <algorithm>
#include <cctype>

#include "absl/strings/str_format.h"

namespace lanercnn::mapdb {

std::string_view MapFormatName(MapFormat f) {
  switch (f) {
    case MapFormat::kLanelet2Osm: return "lanelet2_osm";
    case MapFormat::kCommonRoadXml: return "commonroad_xml";
    case MapFormat::kArgoverse2Json: return "argoverse2_json";
    case MapFormat::kArgoverse1Csv: return "argoverse1_csv";
    case MapFormat::kOpenDrive: return "opendrive";
    case MapFormat::kUnspecified: break;
  }
  return "unspecified";
}

absl::StatusOr<MapFormat> ParseMapFormat(std::string_view name) {
  for (MapFormat f : {MapFormat::kLanelet2Osm, MapFormat::kCommonRoadXml,
                      MapFormat::kArgoverse2Json, MapFormat::kArgoverse1Csv,
                      MapFormat::kOpenDrive}) {
    if (name == MapFormatName(f)) return f;
  }
  if (name == "auto" || name.empty()) return MapFormat::kUnspecified;
  return absl::InvalidArgumentError(absl::StrFormat(
      "unknown map format '%s' (expected auto, lanelet2_osm, commonroad_xml, argoverse2_json, "
      "argoverse1_csv or opendrive)",
      name));
}

std::string_view ProjectorName(Projector p) {
  switch (p) {
    case Projector::kUtm: return "utm";
    case Projector::kMgrs: return "mgrs";
    case Projector::kLocalCartesian: return "local_cartesian";
    case Projector::kTransverseMercator: return "transverse_mercator";
  }
  return "utm";
}

absl::StatusOr<Projector> ParseProjector(std::string_view name, std::string_view field) {
  for (Projector p : {Projector::kUtm, Projector::kMgrs, Projector::kLocalCartesian,
                      Projector::kTransverseMercator}) {
    if (name == ProjectorName(p)) return p;
  }
  // Autoware's projector_type spellings (map_projector_info.yaml).
  if (name == "MGRS") return Projector::kMgrs;
  if (name == "LocalCartesianUTM") return Projector::kUtm;
  if (name == "LocalCartesian") return Projector::kLocalCartesian;
  if (name == "TransverseMercator") return Projector::kTransverseMercator;
  if (name == "Local" || name == "local") {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: projector '%s' (x, y from the nodes' local_x/local_y tags) is not supported; use "
        "utm, mgrs, local_cartesian or transverse_mercator",
        field, name));
  }
  return absl::InvalidArgumentError(absl::StrFormat(
      "%s: unknown projector '%s' (expected utm, mgrs, local_cartesian or transverse_mercator, "
      "or Autoware's MGRS, LocalCartesianUTM, LocalCartesian, TransverseMercator)",
      field, name));
}

namespace {

std::string_view SkipSpaceAndBom(std::string_view s) {
  if (s.starts_with("\xEF\xBB\xBF")) s.remove_prefix(3);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  return s;
}

}  // namespace

absl::StatusOr<MapFormat> DetectMapFormat(std::string_view file_name, std::string_view bytes) {
  const std::string_view head = SkipSpaceAndBom(bytes.substr(0, 4096));
  if (head.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: the file is empty", file_name));
  }
  if (file_name.ends_with(".xodr") || file_name.ends_with(".xodr.gz")) return MapFormat::kOpenDrive;
  if (head.front() == '<') {
    if ((head.find("<osm") != std::string_view::npos)) return MapFormat::kLanelet2Osm;
    if ((head.find("<commonRoad") != std::string_view::npos)) return MapFormat::kCommonRoadXml;
    if ((head.find("<OpenDRIVE") != std::string_view::npos)) return MapFormat::kOpenDrive;
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: XML file is neither Lanelet2 OSM (<osm>), CommonRoad (<commonRoad>) nor OpenDRIVE "
        "(<OpenDRIVE>)",
        file_name));
  }
  if (head.front() == '{') {
    if (bytes.substr(0, 1 << 20).find("\"lane_segments\"") != std::string_view::npos) {
      return MapFormat::kArgoverse2Json;
    }
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: JSON file has no \"lane_segments\" key (not an Argoverse 2 map)", file_name));
  }
  if (head.starts_with("lane_id,point_idx,x,y")) return MapFormat::kArgoverse1Csv;
  return absl::InvalidArgumentError(absl::StrFormat(
      "%s: unrecognised map format (expected Lanelet2 OSM, CommonRoad XML, Argoverse 2 JSON, "
      "Argoverse 1 centerline CSV or OpenDRIVE)",
      file_name));
}

absl::StatusOr<LaneGraph> ImportMap(std::string_view bytes, std::string_view file_name,
                                    MapFormat format, const ImportOptions& options) {
  if (format == MapFormat::kUnspecified) {
    auto detected = DetectMapFormat(file_name, bytes);
    if (!detected.ok()) return detected.status();
    format = *detected;
  }
  absl::StatusOr<LaneGraph> graph;
  switch (format) {
    case MapFormat::kLanelet2Osm: graph = ImportLanelet2Osm(bytes, file_name, options); break;
    case MapFormat::kCommonRoadXml: graph = ImportCommonRoad(bytes, file_name, options); break;
    case MapFormat::kArgoverse2Json: graph = ImportArgoverse2Json(bytes, file_name, options); break;
    case MapFormat::kArgoverse1Csv: graph = ImportArgoverse1Csv(bytes, file_name, options); break;
    case MapFormat::kOpenDrive: graph = ImportOpenDrive(bytes, file_name, options); break;
    case MapFormat::kUnspecified: return absl::InternalError("unreachable");
  }
  if (!graph.ok()) return graph.status();
  if (auto s = ValidateLaneGraph(*graph, file_name); !s.ok()) return s;
  return graph;
}

}  // namespace lanercnn::mapdb
