// Scene files -> PredictRequest, in the client (which uses only the API, so
// it reads these small formats itself rather than linking scenes/):
//
//  * our scene JSON (docs/scenes.md, "lanercnn.scene.v1"); t in seconds
//    becomes timestamp_us = round(t * 1e6);
//  * an INTERACTION track file (vehicle_tracks_NNN.csv: track_id,
//    timestamp_ms, agent_type, x, y[, vx, vy, psi_rad, length, width]);
//  * an Argoverse 1 forecasting CSV (TIMESTAMP, TRACK_ID, OBJECT_TYPE, X, Y,
//    CITY_NAME; sweeps numbered 0.1 s apart as the scenes reader does; the
//    AGENT is the target; map id "<CITY>_lane_centerlines").
//
// A window is cut at the present time `at` (seconds on the file's clock):
// states after it are dropped, and so are states more than `history_seconds`
// before it; the request's reference_time_us is `at`. Without `at`: the
// latest state (scene JSON), the first full 2 s window (INTERACTION: first
// timestamp + 1.9 s), step 19 (Argoverse 1). States are sorted and exact
// duplicate timestamps dropped, so every request is well-formed. Files that
// start with the gzip magic are inflated first ("x.csv.gz" reads as "x.csv").
#ifndef LANERCNN_CLIENT_SRC_SCENE_FILE_H_
#define LANERCNN_CLIENT_SRC_SCENE_FILE_H_

#include <optional>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "lanercnn/v1/forecaster.pb.h"

namespace lanercnn::client {

enum class SceneFormat { kAuto, kSceneJson, kInteractionCsv, kArgoverse1Csv };

struct SceneFileOptions {
  SceneFormat format = SceneFormat::kAuto;  // Auto: .json, else the CSV header decides.
  std::string map_id;                       // Overrides the file's (required for INTERACTION
                                            // unless the parent folder names the location).
  std::optional<double> at;                 // Present time, seconds.
  double history_seconds = 2.0;
  bool focal_only = false;  // Targets = the file's focal actors.
};

// `text` is the file's content, `path` its name (for errors and defaults).
absl::StatusOr<v1::PredictRequest> SceneToRequest(std::string_view text, const std::string& path,
                                                  const SceneFileOptions& options);
absl::StatusOr<v1::PredictRequest> ReadSceneFile(const std::string& path,
                                                 const SceneFileOptions& options);

// "vehicle" -> ACTOR_TYPE_VEHICLE, ... (unknown names -> ACTOR_TYPE_UNKNOWN).
v1::ActorType ActorTypeFromName(std::string_view name);

}  // namespace lanercnn::client

#endif  // LANERCNN_CLIENT_SRC_SCENE_FILE_H_
