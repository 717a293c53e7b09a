// Readers of recorded traffic: file bytes -> Scene + ReadReport.
//
// Every reader takes the file's bytes (already gunzipped: use
// mapdb::ReadFile) and its name, and returns InvalidArgument naming the file
// (and line/element) when the file as a whole is unusable (wrong format,
// truncated XML, missing columns). Individual bad rows never fail the read:
// they are counted in the ReadReport (see scene.h). Readers never throw.
//
// Map ids follow the store's convention (the map file's name without
// extensions, as `lanercnn-map ingest` and scripts/ingest-shared-maps.sh
// name them), so a scene's map_id finds its map in a store of the shared
// maps; the caller passes it where the track file alone cannot know it.
#ifndef LANERCNN_SCENES_READERS_H_
#define LANERCNN_SCENES_READERS_H_

#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "lanercnn/scenes/scene.h"

namespace lanercnn::scenes {

struct ReadResult {
  Scene scene;
  ReadReport report;
};

// INTERACTION `vehicle_tracks_NNN.csv`: track_id,frame_id,timestamp_ms,
// agent_type,x,y,vx,vy,psi_rad,length,width. map_id: the location, e.g.
// "DR_USA_Intersection_MA"; recording_id "<location>/vehicle_tracks_NNN".
absl::StatusOr<ReadResult> ReadInteractionTracks(std::string_view bytes,
                                                 std::string_view file_name,
                                                 std::string map_id);

// CommonRoad scenario XML (2018b `<obstacle><role>dynamic</role>` and 2020a
// `<dynamicObstacle>`). map_id: the file stem (benchmark id). Sources sampled
// at 0.2 s (exiD) are resampled to 10 Hz (see docs/scenes.md).
absl::StatusOr<ReadResult> ReadCommonRoadScenario(std::string_view bytes,
                                                  std::string_view file_name,
                                                  std::string_view source);

// Argoverse 1 forecasting CSV: TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME.
// map_id "<CITY>_lane_centerlines"; the AGENT track is the focal actor.
absl::StatusOr<ReadResult> ReadArgoverse1Csv(std::string_view bytes, std::string_view file_name);

// Argoverse 2 forecasting scenario CSV (the parquet's 18 columns) and the AV2
// sensor-log `tracks_city_DERIVED.csv`. The caller passes the map id (the stem
// of the folder's log_map_archive_*.json).
absl::StatusOr<ReadResult> ReadArgoverse2ScenarioCsv(std::string_view bytes,
                                                     std::string_view file_name,
                                                     std::string map_id);
absl::StatusOr<ReadResult> ReadArgoverse2SensorTracksCsv(std::string_view bytes,
                                                         std::string_view file_name,
                                                         std::string map_id);

// Our own scene file (docs/scenes.md): the format the client also sends.
absl::StatusOr<ReadResult> ReadSceneJson(std::string_view bytes, std::string_view file_name);
std::string WriteSceneJson(const Scene& scene);

}  // namespace lanercnn::scenes

#endif  // LANERCNN_SCENES_READERS_H_
