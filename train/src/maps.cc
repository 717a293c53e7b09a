#include "lanercnn/train/maps.h"

#include <chrono>

#include "absl/strings/str_format.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"

namespace lanercnn::train {

absl::Status EnsureMap(mapdb::MapStore& store, const scenes::Recording& recording) {
  if (recording.map_path.empty()) {
    return absl::FailedPreconditionError(
        absl::StrFormat("recording %s has no map file", recording.recording_id));
  }
  auto bytes = mapdb::ReadFile(recording.map_path.string());
  if (!bytes.ok()) return bytes.status();
  const std::string sha = mapdb::Sha256Hex(*bytes);
  auto existing = store.GetMap(recording.map_id);
  if (existing.ok() && existing->source_sha256 == sha) return absl::OkStatus();
  const auto start = std::chrono::steady_clock::now();
  auto graph = mapdb::ImportMap(*bytes, recording.map_path.string(),
                                mapdb::MapFormat::kUnspecified, {});
  if (!graph.ok()) return graph.status();
  mapdb::IngestRequest request;
  request.map_id = recording.map_id;
  request.format = mapdb::DetectMapFormat(recording.map_path.string(), *bytes)
                       .value_or(mapdb::MapFormat::kUnspecified);
  request.source_name = recording.map_path.filename().string();
  request.source_sha256 = sha;
  request.parse_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  auto info = store.Ingest(request, *graph);
  return info.ok() ? absl::OkStatus() : info.status();
}

}  // namespace lanercnn::train
