// PLACEHOLDER: replaced by the real importer.
#include "lanercnn/mapdb/importer.h"
namespace lanercnn::mapdb {
absl::StatusOr<LaneGraph> ImportCommonRoad(std::string_view, std::string_view file_name, const ImportOptions&) {
  return absl::UnimplementedError(std::string(file_name) + ": importer not written yet");
}
}  // namespace lanercnn::mapdb
