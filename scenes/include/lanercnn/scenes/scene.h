// Scene: the recorded (or requested) tracks of the road actors on one map.
//
// States are in the map's local metric frame (metres, ENU; heading radians
// counter-clockwise from +x), time in seconds on the recording's own clock.
// Every reader produces a Scene plus a ReadReport; a Scene returned by a
// reader promises: actor ids are unique, each actor's states are strictly
// increasing in time with finite x/y, and optional fields are either finite
// or absent. Rows that break those rules are not silently dropped or kept:
// they are counted in the ReadReport (and dropped from the Scene).
#ifndef LANERCNN_SCENES_SCENE_H_
#define LANERCNN_SCENES_SCENE_H_

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "lanercnn/input/actor_type.h"

namespace lanercnn::scenes {

struct ActorState {
  double t = 0.0;  // Seconds.
  double x = 0.0;
  double y = 0.0;
  std::optional<double> heading;  // Radians.
  std::optional<double> vx;       // m/s; vx and vy are set together.
  std::optional<double> vy;
};

struct Actor {
  std::string id;
  input::ActorType type = input::ActorType::kUnknown;
  std::optional<double> length;  // Metres.
  std::optional<double> width;
  std::vector<ActorState> states;  // Strictly increasing t.
};

struct Scene {
  std::string source;        // "interaction", "commonroad_sind", "argoverse1", ...
  std::string recording_id;  // Unit of the train/val split (one file or log).
  std::string map_id;        // Id of the map in the store (see docs/scenes.md).
  double dt = 0.1;           // Nominal sampling interval of the source, seconds.
  std::vector<Actor> actors;
  // Actors a source marks as its own forecasting targets (Argoverse's AGENT,
  // AV2's focal track); empty when the source has none.
  std::vector<std::string> focal_actor_ids;
};

// What a reader saw and did, counted per kind of problem. A problem row is
// dropped from the Scene and counted here; `examples` names the first few
// (file, line, actor id).
struct ReadReport {
  int64_t rows = 0;               // Data rows (or states) read.
  int64_t rows_kept = 0;
  int64_t non_finite = 0;         // NaN/inf position (row dropped) or optional field (field cleared).
  int64_t duplicate_timestamps = 0;
  int64_t out_of_order = 0;       // Timestamp earlier than the previous one of that actor.
  int64_t unknown_types = 0;      // Rows whose type the reader does not know (kept as kUnknown).
  int64_t gaps = 0;               // Missing steps inside a track (kept; windows skip them).
  int64_t malformed = 0;          // Unparseable rows (dropped).
  int64_t resampled_states = 0;   // States made by resampling to 10 Hz (e.g. exiD's 5 Hz).
  int64_t time_base_corrections = 0;  // Files whose declared time step was wrong (rescaled).
  std::vector<std::string> examples;  // At most kMaxExamples.
  static constexpr size_t kMaxExamples = 10;

  void Note(int64_t& counter, std::string example);
  void Merge(const ReadReport& other);
  std::string Summary() const;  // One line: "rows 1234 kept 1230: 2 NaN, 1 duplicate ...".
};

// Applies the header's promises to states appended in file order: counts
// out-of-order states (earlier than the actor's previous state), sorts, drops
// and counts duplicate timestamps (within 1 ms; the first is kept) and
// non-finite positions, clears non-finite optional fields (counted), and
// counts gaps (a step more than 1.5 dt after the previous one). Actors left
// with no state are removed. Readers append rows as they come and call this
// last; they count malformed rows and unknown types themselves.
void NormaliseScene(Scene& scene, ReadReport& report, std::string_view file_name);

// Checks the header's promises (used on scenes from the client).
absl::Status ValidateScene(const Scene& scene);

}  // namespace lanercnn::scenes

#endif  // LANERCNN_SCENES_SCENE_H_
