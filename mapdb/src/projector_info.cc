// map_projector_info.yaml reader (see projector_info.h), on yaml-cpp.
#include "lanercnn/mapdb/projector_info.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/str_format.h"
#include "lanercnn/base/numbers.h"

namespace lanercnn::mapdb {
namespace {

// "file:line" of a node (yaml-cpp lines are 0-based; a node without a mark
// gives the file alone).
std::string Where(std::string_view file, const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  if (mark.line < 0) return std::string(file);
  return absl::StrFormat("%s:%d", file, mark.line + 1);
}

absl::StatusOr<std::optional<std::string>> ScalarField(const YAML::Node& map,
                                                       std::string_view file,
                                                       const std::string& key,
                                                       std::string_view field) {
  const YAML::Node node = map[key];
  if (!node.IsDefined() || node.IsNull()) return std::optional<std::string>();
  if (!node.IsScalar()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: %s: expected a scalar", Where(file, node), field));
  }
  return std::optional<std::string>(node.Scalar());
}

absl::StatusOr<std::optional<double>> NumberField(const YAML::Node& map, std::string_view file,
                                                  const std::string& key, std::string_view field) {
  auto text = ScalarField(map, file, key, field);
  if (!text.ok()) return text.status();
  if (!text->has_value()) return std::optional<double>();
  const std::optional<double> v = base::ParseFiniteDouble(**text);
  if (!v) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s: '%s' is not a finite number",
                                                      Where(file, map[key]), field, **text));
  }
  return v;
}

absl::Status Apply(const YAML::Node& root, std::string_view file, ImportOptions& options) {
  if (!root.IsMap()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: expected a mapping with projector_type (an Autoware map_projector_info.yaml)",
        Where(file, root)));
  }
  auto type = ScalarField(root, file, "projector_type", "projector_type");
  if (!type.ok()) return type.status();
  if (!type->has_value()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: projector_type: missing (MGRS, LocalCartesianUTM, LocalCartesian or "
                        "TransverseMercator)",
                        file));
  }
  auto projector = ParseProjector(**type, "projector_type");
  if (!projector.ok()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s", Where(file, root["projector_type"]),
                                                      projector.status().message()));
  }
  ImportOptions out = options;
  out.projector = *projector;
  out.origin_lat.reset();
  out.origin_lon.reset();
  out.origin_alt.reset();
  out.mgrs_grid.clear();
  out.vertical_datum.clear();
  auto datum = ScalarField(root, file, "vertical_datum", "vertical_datum");
  if (!datum.ok()) return datum.status();
  if (datum->has_value()) out.vertical_datum = **datum;
  auto grid = ScalarField(root, file, "mgrs_grid", "mgrs_grid");
  if (!grid.ok()) return grid.status();
  if (grid->has_value()) out.mgrs_grid = **grid;
  if (out.projector == Projector::kMgrs && out.mgrs_grid.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: mgrs_grid: missing; projector_type MGRS needs the 100 km square, "
                        "e.g. 54SUE",
                        file));
  }
  const YAML::Node origin = root["map_origin"];
  if (origin.IsDefined() && !origin.IsNull()) {
    if (!origin.IsMap()) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: map_origin: expected a mapping with latitude, longitude, altitude",
          Where(file, origin)));
    }
    auto lat = NumberField(origin, file, "latitude", "map_origin.latitude");
    if (!lat.ok()) return lat.status();
    auto lon = NumberField(origin, file, "longitude", "map_origin.longitude");
    if (!lon.ok()) return lon.status();
    auto alt = NumberField(origin, file, "altitude", "map_origin.altitude");
    if (!alt.ok()) return alt.status();
    if (lat->has_value() != lon->has_value()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: map_origin.%s: missing (latitude and longitude go together)",
                          Where(file, origin), lat->has_value() ? "longitude" : "latitude"));
    }
    if (lat->has_value() && (std::abs(**lat) > 90.0 || std::abs(**lon) > 180.0)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: map_origin: latitude %g longitude %g is not a geodetic point",
                          Where(file, origin), **lat, **lon));
    }
    out.origin_lat = *lat;
    out.origin_lon = *lon;
    out.origin_alt = *alt;
  }
  // LocalCartesianUTM, LocalCartesian and TransverseMercator are defined by
  // their origin; MGRS by its grid (Autoware ignores map_origin there).
  if (out.projector != Projector::kMgrs && !out.origin_lat.has_value()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: map_origin: missing; projector_type %s needs map_origin.latitude and "
        "map_origin.longitude",
        file, **type));
  }
  if (out.projector == Projector::kMgrs) {
    out.origin_lat.reset();
    out.origin_lon.reset();
    out.origin_alt.reset();
  }
  options = std::move(out);
  return absl::OkStatus();
}

}  // namespace

absl::Status ApplyMapProjectorInfo(std::string_view yaml, std::string_view file_name,
                                   ImportOptions& options) {
  try {
    const YAML::Node root = YAML::Load(std::string(yaml));
    return Apply(root, file_name, options);
  } catch (const YAML::Exception& e) {
    // yaml-cpp lines are 0-based.
    if (e.mark.is_null()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: YAML error: %s", file_name, e.msg));
    }
    return absl::InvalidArgumentError(absl::StrFormat("%s:%d: YAML parse error: %s", file_name,
                                                      e.mark.line + 1, e.msg));
  }
}

}  // namespace lanercnn::mapdb
