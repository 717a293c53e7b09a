// Argoverse 1 forecasting CSV reader: TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME
// -> Scene (see docs/scenes.md, "### Argoverse 1").
#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "absl/strings/str_format.h"
#include "csv_util.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/scenes/readers.h"

namespace lanercnn::scenes {

absl::StatusOr<ReadResult> ReadArgoverse1Csv(std::string_view bytes, std::string_view file_name) {
  ReadResult result;
  Scene& scene = result.scene;
  ReadReport& report = result.report;
  scene.source = "argoverse1";
  scene.dt = 0.1;
  scene.recording_id = "argoverse1/" + mapdb::FileStem(file_name);

  csv::LineReader lines(bytes);
  std::string_view line;
  while (lines.Next(line) && csv::IsBlank(line)) {
  }
  if (csv::IsBlank(line)) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: empty file (no header)", file_name));
  }
  absl::StatusOr<csv::Header> header = csv::Header::Parse(line, file_name);
  if (!header.ok()) return header.status();
  absl::StatusOr<int> c_time = header->Require("TIMESTAMP");
  absl::StatusOr<int> c_track = header->Require("TRACK_ID");
  absl::StatusOr<int> c_type = header->Require("OBJECT_TYPE");
  absl::StatusOr<int> c_x = header->Require("X");
  absl::StatusOr<int> c_y = header->Require("Y");
  absl::StatusOr<int> c_city = header->Require("CITY_NAME");
  for (const auto* c : {&c_time, &c_track, &c_type, &c_x, &c_y, &c_city}) {
    if (!c->ok()) return c->status();
  }

  csv::Splitter splitter;
  csv::ActorTable actors(scene);
  std::string city;
  // The states hold TIMESTAMP as read until every row is in (see below).
  std::vector<double> sweeps;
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
      report.Note(report.malformed, absl::StrFormat("%s: empty TRACK_ID (row dropped)",
                                                    csv::Where(file_name, line_no)));
      continue;
    }
    ActorState s;
    const char* bad_column = nullptr;
    std::string_view bad_field;
    for (auto [column, name, out] : {std::tuple{*c_time, "TIMESTAMP", &s.t},
                                     std::tuple{*c_x, "X", &s.x}, std::tuple{*c_y, "Y", &s.y}}) {
      if (!csv::ParseDouble(f[column], *out)) {
        bad_column = name;
        bad_field = f[column];
        break;
      }
    }
    if (bad_column != nullptr) {
      report.Note(report.malformed,
                  absl::StrFormat("%s: actor %s: %s %s is not a number (row dropped)",
                                  csv::Where(file_name, line_no), id, bad_column,
                                  csv::Quote(bad_field)));
      continue;
    }
    // One sequence lies in one city, whose map the scene names; a row from
    // another city cannot be placed on that map.
    const std::string_view row_city = f[*c_city];
    if (row_city.empty()) {
      report.Note(report.malformed, absl::StrFormat("%s: actor %s: empty CITY_NAME (row dropped)",
                                                    csv::Where(file_name, line_no), id));
      continue;
    }
    if (!city.empty() && row_city != city) {
      report.Note(report.malformed,
                  absl::StrFormat("%s: actor %s: CITY_NAME %s differs from the file's '%s' "
                                  "(row dropped)",
                                  csv::Where(file_name, line_no), id, csv::Quote(row_city), city));
      continue;
    }
    if (city.empty()) city = std::string(row_city);

    // AV1 has no object classes: AGENT (the focal track), AV (the ego) and
    // OTHERS are all tracked road users, and like LaneGCN we take them as
    // vehicles.
    const std::string_view label = f[*c_type];
    const bool known = label == "AGENT" || label == "AV" || label == "OTHERS";
    bool created = false;
    Actor& actor = actors.Get(id, created);
    if (created) actor.type = known ? input::ActorType::kVehicle : input::ActorType::kUnknown;
    if (!known) {
      report.Note(report.unknown_types,
                  absl::StrFormat("%s: actor %s: unknown OBJECT_TYPE %s (kept as unknown)",
                                  csv::Where(file_name, line_no), id, csv::Quote(label)));
    }
    if (label == "AGENT" && std::find(scene.focal_actor_ids.begin(), scene.focal_actor_ids.end(),
                                      actor.id) == scene.focal_actor_ids.end()) {
      scene.focal_actor_ids.push_back(actor.id);
    }
    if (std::isfinite(s.t)) sweeps.push_back(s.t);
    actor.states.push_back(s);
  }
  // A sequence is 50 lidar sweeps, which the benchmark (and LaneGCN) treats
  // as 10 Hz steps 0..49: 20 observed, 30 future. The sweep times themselves
  // are irregular (some sequences span 13 s), so t is the sweep's index
  // among the file's distinct TIMESTAMPs times 0.1 s. Equal timestamps share
  // an index, so duplicates, out-of-order rows and missing sweeps of a track
  // still show up as such in NormaliseScene.
  std::sort(sweeps.begin(), sweeps.end());
  sweeps.erase(std::unique(sweeps.begin(), sweeps.end()), sweeps.end());
  for (Actor& actor : scene.actors) {
    for (ActorState& s : actor.states) {
      if (!std::isfinite(s.t)) continue;
      const auto index = std::lower_bound(sweeps.begin(), sweeps.end(), s.t) - sweeps.begin();
      s.t = static_cast<double>(index) / 10.0;
    }
  }
  scene.map_id = city.empty() ? std::string() : city + "_lane_centerlines";
  NormaliseScene(scene, report, file_name);
  // A focal track whose every row was bad is gone from the scene.
  std::erase_if(scene.focal_actor_ids, [&](const std::string& id) {
    return std::none_of(scene.actors.begin(), scene.actors.end(),
                        [&](const Actor& a) { return a.id == id; });
  });
  return result;
}

}  // namespace lanercnn::scenes
