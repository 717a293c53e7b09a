// Argoverse 2 readers: the forecasting scenario CSV (the parquet's 18 columns)
// and the sensor-log tracks_city_DERIVED.csv -> Scene (see docs/scenes.md,
// "### Argoverse 2").
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "csv_util.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/scenes/readers.h"

namespace lanercnn::scenes {
namespace {

// A label's actor type; nullopt for strings the dataset does not define
// (those, and only those, count as unknown types).
using TypeMap = std::optional<input::ActorType> (*)(std::string_view);

// AV2 forecasting `object_type`. static/background/construction/
// riderless_bicycle/unknown are AV2's own labels for things that are not
// road users we forecast: kUnknown, but known labels, so not counted.
std::optional<input::ActorType> ScenarioType(std::string_view s) {
  if (s == "vehicle") return input::ActorType::kVehicle;
  if (s == "bus") return input::ActorType::kBus;
  if (s == "pedestrian") return input::ActorType::kPedestrian;
  if (s == "cyclist") return input::ActorType::kCyclist;
  if (s == "motorcyclist") return input::ActorType::kMotorcyclist;
  if (s == "riderless_bicycle" || s == "static" || s == "background" || s == "construction" ||
      s == "unknown") {
    return input::ActorType::kUnknown;
  }
  return std::nullopt;
}

// AV2 sensor-dataset cuboid `category` (the 30 annotation classes plus the
// EGO_VEHICLE that annotations_with_ego adds). A ridden bicycle or
// motorcycle is annotated twice, as the rider (BICYCLIST, MOTORCYCLIST) and
// as the vehicle (BICYCLE, MOTORCYCLE); the rider is the road user, and the
// vehicle class alone is what parked ones get, which matches the forecasting
// set's cyclist vs riderless_bicycle.
std::optional<input::ActorType> SensorType(std::string_view s) {
  if (s == "REGULAR_VEHICLE" || s == "EGO_VEHICLE") return input::ActorType::kVehicle;
  if (s == "LARGE_VEHICLE" || s == "BOX_TRUCK" || s == "TRUCK" || s == "TRUCK_CAB") {
    return input::ActorType::kTruck;
  }
  if (s == "BUS" || s == "SCHOOL_BUS" || s == "ARTICULATED_BUS") return input::ActorType::kBus;
  if (s == "PEDESTRIAN" || s == "WHEELCHAIR" || s == "OFFICIAL_SIGNALER") {
    return input::ActorType::kPedestrian;
  }
  if (s == "BICYCLIST" || s == "WHEELED_RIDER") return input::ActorType::kCyclist;
  if (s == "MOTORCYCLIST") return input::ActorType::kMotorcyclist;
  if (s == "BICYCLE" || s == "MOTORCYCLE" || s == "WHEELED_DEVICE" || s == "STROLLER" ||
      s == "VEHICULAR_TRAILER" || s == "RAILED_VEHICLE" || s == "BOLLARD" ||
      s == "CONSTRUCTION_CONE" || s == "CONSTRUCTION_BARREL" || s == "SIGN" ||
      s == "STOP_SIGN" || s == "MOBILE_PEDESTRIAN_CROSSING_SIGN" ||
      s == "MESSAGE_BOARD_TRAILER" || s == "TRAFFIC_LIGHT_TRAILER" || s == "DOG" ||
      s == "ANIMAL") {
    return input::ActorType::kUnknown;
  }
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

struct Columns {
  int track = -1;
  int type = -1;
  int x = -1;
  int y = -1;
  std::optional<int> heading, vx, vy, length, width;
};

// What differs between the two files in the row loop.
struct Reader {
  std::string_view file_name;
  const char* type_column;
  const char* time_column;  // An integer column: AV2 timestep or timestamp_ns.
  TypeMap type_map;
};

// Both AV2 files share their shape, so one loop reads either. `ticks[a][k]`
// is the integer time of actor a's k-th state, turned into seconds by the
// caller (exactly, before NormaliseScene sorts the states).
void ReadRows(const Reader& r, csv::LineReader& lines, const csv::Header& header,
              const Columns& c, int time_column, Scene& scene, ReadReport& report,
              std::vector<std::vector<int64_t>>& ticks,
              const std::function<void(const std::vector<std::string_view>&, const Actor&)>& on_row) {
  csv::Splitter splitter;
  csv::ActorTable actors(scene);
  std::string_view line;
  while (lines.Next(line)) {
    if (csv::IsBlank(line)) continue;
    ++report.rows;
    const int line_no = lines.line_number();
    const std::vector<std::string_view>& f = splitter.Split(line);
    if (static_cast<int>(f.size()) != header.size()) {
      report.Note(report.malformed,
                  absl::StrFormat("%s: expected %d fields, got %d (row dropped)",
                                  csv::Where(r.file_name, line_no), header.size(), f.size()));
      continue;
    }
    const std::string_view id = f[c.track];
    if (id.empty()) {
      report.Note(report.malformed, absl::StrFormat("%s: empty track id (row dropped)",
                                                    csv::Where(r.file_name, line_no)));
      continue;
    }
    const char* bad_column = nullptr;
    std::string_view bad_field;
    auto fail = [&](const char* name, std::string_view field) {
      if (bad_column == nullptr) {
        bad_column = name;
        bad_field = field;
      }
    };
    int64_t tick = 0;
    if (!csv::ParseInt64(f[time_column], tick)) fail(r.time_column, f[time_column]);
    ActorState s;
    if (!csv::ParseDouble(f[c.x], s.x)) fail(header.Name(c.x).c_str(), f[c.x]);
    if (!csv::ParseDouble(f[c.y], s.y)) fail(header.Name(c.y).c_str(), f[c.y]);
    auto optional_number = [&](const std::optional<int>& column, std::optional<double>& out) {
      if (!column.has_value() || f[*column].empty()) return;
      double v = 0;
      if (!csv::ParseDouble(f[*column], v)) {
        fail(header.Name(*column).c_str(), f[*column]);
        return;
      }
      out = v;
    };
    std::optional<double> vx, vy, length, width;
    optional_number(c.heading, s.heading);
    optional_number(c.vx, vx);
    optional_number(c.vy, vy);
    optional_number(c.length, length);
    optional_number(c.width, width);
    if (bad_column != nullptr) {
      report.Note(report.malformed,
                  absl::StrFormat("%s: actor %s: %s %s is not a number (row dropped)",
                                  csv::Where(r.file_name, line_no), id, bad_column,
                                  csv::Quote(bad_field)));
      continue;
    }
    s.vx = vx;
    s.vy = vy;
    const std::optional<input::ActorType> type = r.type_map(f[c.type]);
    bool created = false;
    Actor& actor = actors.Get(id, created);
    const size_t index = static_cast<size_t>(&actor - scene.actors.data());
    if (created) {
      actor.type = type.value_or(input::ActorType::kUnknown);
      ticks.emplace_back();
    }
    if (!type.has_value()) {
      report.Note(report.unknown_types,
                  absl::StrFormat("%s: actor %s: unknown %s %s (kept as unknown)",
                                  csv::Where(r.file_name, line_no), id, r.type_column,
                                  csv::Quote(f[c.type])));
    }
    for (auto [value, field, name] : {std::tuple{length, &actor.length, "length"},
                                      std::tuple{width, &actor.width, "width"}}) {
      if (!value.has_value()) continue;
      if (!std::isfinite(*value)) {
        report.Note(report.non_finite, absl::StrFormat("%s: actor %s: non-finite %s ignored",
                                                       csv::Where(r.file_name, line_no), id,
                                                       name));
      } else if (!field->has_value()) {
        *field = *value;
      }
    }
    actor.states.push_back(s);
    ticks[index].push_back(tick);
    if (on_row) on_row(f, actor);
  }
}

absl::StatusOr<Columns> FindColumns(const csv::Header& h, const char* track, const char* type,
                                    const char* x, const char* y, const char* heading,
                                    const char* vx, const char* vy, const char* length,
                                    const char* width) {
  Columns c;
  for (auto [name, out] : {std::pair{track, &c.track}, std::pair{type, &c.type},
                           std::pair{x, &c.x}, std::pair{y, &c.y}}) {
    absl::StatusOr<int> i = h.Require(name);
    if (!i.ok()) return i.status();
    *out = *i;
  }
  for (auto [name, out] : {std::pair{heading, &c.heading}, std::pair{vx, &c.vx},
                           std::pair{vy, &c.vy}, std::pair{length, &c.length},
                           std::pair{width, &c.width}}) {
    if (name != nullptr) *out = h.Find(name);
  }
  // A velocity needs both components.
  if (!c.vx.has_value() || !c.vy.has_value()) c.vx = c.vy = std::nullopt;
  return c;
}

absl::StatusOr<csv::Header> ReadHeader(csv::LineReader& lines, std::string_view file_name) {
  std::string_view line;
  while (lines.Next(line) && csv::IsBlank(line)) {
  }
  if (csv::IsBlank(line)) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: empty file (no header)", file_name));
  }
  return csv::Header::Parse(line, file_name);
}

void DropMissingFocal(Scene& scene) {
  std::erase_if(scene.focal_actor_ids, [&](const std::string& id) {
    return std::none_of(scene.actors.begin(), scene.actors.end(),
                        [&](const Actor& a) { return a.id == id; });
  });
}

}  // namespace

absl::StatusOr<ReadResult> ReadArgoverse2ScenarioCsv(std::string_view bytes,
                                                     std::string_view file_name,
                                                     std::string map_id) {
  ReadResult result;
  Scene& scene = result.scene;
  ReadReport& report = result.report;
  scene.source = "argoverse2";
  scene.dt = 0.1;
  scene.map_id = std::move(map_id);
  // AV2 names the file scenario_<scenario_id>; the id alone is the recording.
  std::string stem = mapdb::FileStem(file_name);
  if (stem.starts_with("scenario_")) stem.erase(0, 9);
  scene.recording_id = "argoverse2/" + stem;

  csv::LineReader lines(bytes);
  absl::StatusOr<csv::Header> header = ReadHeader(lines, file_name);
  if (!header.ok()) return header.status();
  absl::StatusOr<Columns> columns =
      FindColumns(*header, "track_id", "object_type", "position_x", "position_y", "heading",
                  "velocity_x", "velocity_y", nullptr, nullptr);
  if (!columns.ok()) return columns.status();
  absl::StatusOr<int> c_timestep = header->Require("timestep");
  if (!c_timestep.ok()) return c_timestep.status();
  const std::optional<int> c_focal = header->Find("focal_track_id");
  const std::optional<int> c_category = header->Find("object_category");

  // The focal track is named on every row; AV2's object_category 3
  // (FOCAL_TRACK) says the same and is the fallback without that column.
  std::vector<std::vector<int64_t>> ticks;
  const Reader r{file_name, "object_type", "timestep", ScenarioType};
  auto on_row = [&](const std::vector<std::string_view>& f, const Actor& actor) {
    std::string_view focal;
    if (c_focal.has_value()) {
      focal = f[*c_focal];
    } else if (c_category.has_value() && f[*c_category] == "3") {
      focal = actor.id;
    }
    if (!focal.empty() && std::find(scene.focal_actor_ids.begin(), scene.focal_actor_ids.end(),
                                    focal) == scene.focal_actor_ids.end()) {
      scene.focal_actor_ids.emplace_back(focal);
    }
  };
  ReadRows(r, lines, *header, *columns, *c_timestep, scene, report, ticks, on_row);
  // timestep counts 10 Hz steps from the scenario's start_timestamp.
  for (size_t a = 0; a < scene.actors.size(); ++a) {
    for (size_t k = 0; k < scene.actors[a].states.size(); ++k) {
      scene.actors[a].states[k].t = static_cast<double>(ticks[a][k]) / 10.0;
    }
  }
  NormaliseScene(scene, report, file_name);
  DropMissingFocal(scene);
  return result;
}

absl::StatusOr<ReadResult> ReadArgoverse2SensorTracksCsv(std::string_view bytes,
                                                         std::string_view file_name,
                                                         std::string map_id) {
  ReadResult result;
  Scene& scene = result.scene;
  ReadReport& report = result.report;
  scene.source = "argoverse2_sensor";
  scene.dt = 0.1;
  scene.map_id = std::move(map_id);
  // The file is always tracks_city_DERIVED.csv; its log folder names it.
  std::string_view log = ParentFolderName(file_name);
  scene.recording_id =
      "argoverse2_sensor/" + (log.empty() ? mapdb::FileStem(file_name) : std::string(log));

  csv::LineReader lines(bytes);
  absl::StatusOr<csv::Header> header = ReadHeader(lines, file_name);
  if (!header.ok()) return header.status();
  // Cuboids carry no velocity; none is made up from differences.
  absl::StatusOr<Columns> columns =
      FindColumns(*header, "track_uuid", "category", "x_city_m", "y_city_m", "yaw_city_rad",
                  nullptr, nullptr, "length_m", "width_m");
  if (!columns.ok()) return columns.status();
  absl::StatusOr<int> c_time = header->Require("timestamp_ns");
  if (!c_time.ok()) return c_time.status();

  std::vector<std::vector<int64_t>> ticks;
  const Reader r{file_name, "category", "timestamp_ns", SensorType};
  ReadRows(r, lines, *header, *columns, *c_time, scene, report, ticks, nullptr);
  // Nanoseconds since the log's first sweep, subtracted in integers so that
  // the ~3.2e17 ns epoch values lose nothing.
  int64_t first = std::numeric_limits<int64_t>::max();
  for (const auto& track : ticks) {
    for (int64_t ns : track) first = std::min(first, ns);
  }
  for (size_t a = 0; a < scene.actors.size(); ++a) {
    for (size_t k = 0; k < scene.actors[a].states.size(); ++k) {
      scene.actors[a].states[k].t = static_cast<double>(static_cast<uint64_t>(ticks[a][k]) -
                                                      static_cast<uint64_t>(first)) /
                                  1e9;
    }
  }
  NormaliseScene(scene, report, file_name);
  return result;
}

}  // namespace lanercnn::scenes
