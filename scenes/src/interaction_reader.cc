// INTERACTION track reader: recorded_trackfiles/<location>/vehicle_tracks_NNN.csv
// -> Scene (see docs/scenes.md, "### INTERACTION").
#include <cmath>
#include <optional>
#include <string>
#include <string_view>
#include <tuple>

#include "absl/strings/str_format.h"
#include "csv_util.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/scenes/readers.h"

namespace lanercnn::scenes {
namespace {

// INTERACTION's agent_type values. Only "car" occurs in the DR vehicle
// files; the others are the dataset's documented types (its pedestrian files
// use "pedestrian/bicycle" for one merged vulnerable-road-user class, which
// we call pedestrians because most of them walk).
std::optional<input::ActorType> InteractionType(std::string_view s) {
  if (s == "car" || s == "van") return input::ActorType::kVehicle;
  if (s == "truck" || s == "trailer") return input::ActorType::kTruck;
  if (s == "bus") return input::ActorType::kBus;
  if (s == "pedestrian" || s == "pedestrian/bicycle") return input::ActorType::kPedestrian;
  if (s == "bicycle" || s == "cyclist") return input::ActorType::kCyclist;
  if (s == "motorcycle" || s == "motorcyclist") return input::ActorType::kMotorcyclist;
  return std::nullopt;
}

// The folder a path names its file in ("" when it has none).
std::string_view ParentFolderName(std::string_view path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string_view::npos) return {};
  std::string_view dir = path.substr(0, slash);
  const size_t up = dir.find_last_of('/');
  return up == std::string_view::npos ? dir : dir.substr(up + 1);
}

}  // namespace

absl::StatusOr<ReadResult> ReadInteractionTracks(std::string_view bytes,
                                                 std::string_view file_name,
                                                 std::string map_id) {
  ReadResult result;
  Scene& scene = result.scene;
  ReadReport& report = result.report;
  scene.source = "interaction";
  scene.dt = 0.1;
  std::string_view location = ParentFolderName(file_name);
  if (location.empty() || location == "." || location == "..") location = map_id;
  const std::string stem = mapdb::FileStem(file_name);
  scene.recording_id = location.empty() ? stem : absl::StrFormat("%s/%s", location, stem);
  scene.map_id = std::move(map_id);

  csv::LineReader lines(bytes);
  std::string_view line;
  while (lines.Next(line) && csv::IsBlank(line)) {
  }
  if (csv::IsBlank(line)) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: empty file (no header)", file_name));
  }
  absl::StatusOr<csv::Header> header = csv::Header::Parse(line, file_name);
  if (!header.ok()) return header.status();
  // Only what a forecast needs is required, so the dataset's pedestrian files
  // (no psi_rad/length/width) read too.
  absl::StatusOr<int> c_track = header->Require("track_id");
  absl::StatusOr<int> c_time = header->Require("timestamp_ms");
  absl::StatusOr<int> c_type = header->Require("agent_type");
  absl::StatusOr<int> c_x = header->Require("x");
  absl::StatusOr<int> c_y = header->Require("y");
  for (const auto* c : {&c_track, &c_time, &c_type, &c_x, &c_y}) {
    if (!c->ok()) return c->status();
  }
  const std::optional<int> c_vx = header->Find("vx");
  const std::optional<int> c_vy = header->Find("vy");
  const std::optional<int> c_psi = header->Find("psi_rad");
  const std::optional<int> c_length = header->Find("length");
  const std::optional<int> c_width = header->Find("width");
  const bool has_velocity = c_vx.has_value() && c_vy.has_value();

  csv::Splitter splitter;
  csv::ActorTable actors(scene);
  while (lines.Next(line)) {
    if (csv::IsBlank(line)) continue;
    ++report.rows;
    const int line_no = lines.line_number();
    const std::vector<std::string_view>& f = splitter.Split(line);
    if (static_cast<int>(f.size()) != header->size()) {
      report.Note(report.malformed,
                  absl::StrFormat("%s: expected %d fields, got %d (row dropped)",
                                  csv::Where(file_name, line_no), header->size(), f.size()));
      continue;
    }
    const std::string_view id = f[*c_track];
    if (id.empty()) {
      report.Note(report.malformed, absl::StrFormat("%s: empty track_id (row dropped)",
                                                    csv::Where(file_name, line_no)));
      continue;
    }
    // Every number of the row is parsed before anything is kept, so a
    // malformed row leaves no trace but its count.
    const char* bad_column = nullptr;
    std::string_view bad_field;
    auto number = [&](int column, const char* name, double& out) {
      if (bad_column != nullptr) return;
      if (!csv::ParseDouble(f[column], out)) {
        bad_column = name;
        bad_field = f[column];
      }
    };
    // Optional columns may be empty; that leaves the value unset.
    auto optional_number = [&](const std::optional<int>& column, const char* name,
                               std::optional<double>& out) {
      if (!column.has_value() || f[*column].empty()) return;
      double v = 0;
      number(*column, name, v);
      out = v;
    };
    double time_ms = 0;
    ActorState s;
    std::optional<double> vx, vy, length, width;
    number(*c_time, "timestamp_ms", time_ms);
    number(*c_x, "x", s.x);
    number(*c_y, "y", s.y);
    optional_number(c_psi, "psi_rad", s.heading);
    if (has_velocity) {
      optional_number(c_vx, "vx", vx);
      optional_number(c_vy, "vy", vy);
    }
    optional_number(c_length, "length", length);
    optional_number(c_width, "width", width);
    if (bad_column != nullptr) {
      report.Note(report.malformed,
                  absl::StrFormat("%s: actor %s: %s %s is not a number (row dropped)",
                                  csv::Where(file_name, line_no), id, bad_column,
                                  csv::Quote(bad_field)));
      continue;
    }
    s.t = time_ms / 1000.0;
    // A lone vx or vy is not a velocity; NormaliseScene clears and counts it.
    s.vx = vx;
    s.vy = vy;

    const std::optional<input::ActorType> type = InteractionType(f[*c_type]);
    bool created = false;
    Actor& actor = actors.Get(id, created);
    if (created) actor.type = type.value_or(input::ActorType::kUnknown);
    if (!type.has_value()) {
      report.Note(report.unknown_types,
                  absl::StrFormat("%s: actor %s: unknown agent_type %s (kept as unknown)",
                                  csv::Where(file_name, line_no), id,
                                  csv::Quote(f[*c_type])));
    }
    // Size is per track: the first finite value wins.
    for (auto [value, field, name] :
         {std::tuple{length, &actor.length, "length"}, std::tuple{width, &actor.width, "width"}}) {
      if (!value.has_value()) continue;
      if (!std::isfinite(*value)) {
        report.Note(report.non_finite,
                    absl::StrFormat("%s: actor %s: non-finite %s ignored",
                                    csv::Where(file_name, line_no), id, name));
      } else if (!field->has_value()) {
        *field = *value;
      }
    }
    actor.states.push_back(s);
  }
  NormaliseScene(scene, report, file_name);
  return result;
}

}  // namespace lanercnn::scenes
