// PLACEHOLDER: replaced by the real CommonRoad obstacle reader.
#include "lanercnn/scenes/readers.h"
namespace lanercnn::scenes {
absl::StatusOr<ReadResult> ReadCommonRoadScenario(std::string_view, std::string_view file_name,
                                                  std::string_view) {
  return absl::UnimplementedError(std::string(file_name) + ": CommonRoad reader not written yet");
}
}  // namespace lanercnn::scenes
