// libFuzzer target: one recorded-scene reader (chosen at build time by
// LANERCNN_FUZZ_READER) on arbitrary bytes, then what the harness does with
// an accepted scene: normalisation, validation and windowing.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "lanercnn/scenes/readers.h"
#include "lanercnn/scenes/scene.h"
#include "lanercnn/scenes/windows.h"

namespace {

using lanercnn::scenes::ReadResult;

absl::StatusOr<ReadResult> Read(std::string_view bytes) {
  using namespace lanercnn::scenes;
  switch (LANERCNN_FUZZ_READER) {
    case 0:
      return ReadInteractionTracks(bytes, "vehicle_tracks_000.csv", "fuzz_map");
    case 1:
      return ReadCommonRoadScenario(bytes, "fuzz.xml", "commonroad_fuzz");
    case 2:
      return ReadArgoverse1Csv(bytes, "1.csv");
    case 3:
      return ReadArgoverse2ScenarioCsv(bytes, "scenario.csv", "fuzz_map");
    case 4:
      return ReadArgoverse2SensorTracksCsv(bytes, "tracks.csv", "fuzz_map");
    default:
      return ReadSceneJson(bytes, "scene.json");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto read = Read(std::string_view(reinterpret_cast<const char*>(data), size));
  if (!read.ok()) return 0;
  lanercnn::scenes::NormaliseScene(read->scene, read->report, "fuzz-input");
  if (!lanercnn::scenes::ValidateScene(read->scene).ok()) return 0;
  lanercnn::scenes::WindowOptions options;
  options.stride_steps = 5;
  (void)lanercnn::scenes::MakeWindows(read->scene, options);
  return 0;
}
