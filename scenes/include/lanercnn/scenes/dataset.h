// The recordings of a data folder laid out like shared/data, each with the
// map file the store ingests for it, and loading one through its reader.
//
// Any folder with the same layout works (a held-out copy, a subset):
//   interaction/recorded_trackfiles/<location>/*.csv[.gz]   maps: interaction/maps/<location>.osm
//   commonroad_{sind,ngsim,highd,exid}/*.xml[.gz]           map: the scenario file itself
//   argoverse1/forecasting/*.csv[.gz]                       maps: argoverse1/map_centerlines/<CITY>_lane_centerlines.csv
//   argoverse2/forecasting/<scenario>/scenario_*.csv        map: log_map_archive_*.json beside it (or in map/)
//   argoverse2/sensor_logs/<log>/tracks_city_DERIVED.csv    map: <log>/map/log_map_archive_*.json (or beside it)
// Map ids follow the store's rule (mapdb::FileStem of the map file), so a
// recording's map_id finds its map in a store built by
// scripts/ingest-shared-maps.sh from the same folder.
#ifndef LANERCNN_SCENES_DATASET_H_
#define LANERCNN_SCENES_DATASET_H_

#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/scenes/readers.h"

namespace lanercnn::scenes {

enum class Source : int {
  kInteraction = 0,
  kCommonRoadSind,
  kCommonRoadNgsim,
  kCommonRoadHighd,
  kCommonRoadExid,
  kArgoverse1,
  kArgoverse2Scenario,
  kArgoverse2SensorLog,
};
inline constexpr std::array<Source, 8> kAllSources = {
    Source::kInteraction,     Source::kCommonRoadSind, Source::kCommonRoadNgsim,
    Source::kCommonRoadHighd, Source::kCommonRoadExid, Source::kArgoverse1,
    Source::kArgoverse2Scenario, Source::kArgoverse2SensorLog};

// "interaction", "sind", "ngsim", "highd", "exid", "argoverse1", "argoverse2",
// "argoverse2_sensor".
std::string_view SourceName(Source source);
// The inverse of SourceName; InvalidArgument listing the names otherwise.
absl::StatusOr<Source> ParseSource(std::string_view name);

struct Recording {
  Source source = Source::kInteraction;
  // The id its reader gives the scene: "<location>/vehicle_tracks_000",
  // "argoverse1/<stem>", "argoverse2/<scenario id>", "argoverse2_sensor/<log
  // id>", and for CommonRoad the file stem (the benchmark id).
  std::string recording_id;
  std::filesystem::path path;  // The file its reader reads.
  std::string map_id;          // mapdb::FileStem(map_path).
  // The map file the store ingests for it; empty when the folder has none
  // (an INTERACTION location without its .osm, an AV1 file with no city).
  std::filesystem::path map_path;
};

// Every recording of `source` under `data_dir`, sorted by recording id.
// NotFound when data_dir is not a folder; an empty list when it lacks the
// source's folder. AV2 scenario folders without the CSV conversion of their
// parquet are not listed (there is no parquet reader).
absl::StatusOr<std::vector<Recording>> ListRecordings(const std::filesystem::path& data_dir,
                                                      Source source);

// Reads the recording's file (gunzipping .gz) with its source's reader.
// CommonRoad scenes get the source "commonroad_<name>" (e.g.
// "commonroad_sind"), as Scene::source documents.
absl::StatusOr<ReadResult> LoadRecording(const Recording& recording);

}  // namespace lanercnn::scenes

#endif  // LANERCNN_SCENES_DATASET_H_
