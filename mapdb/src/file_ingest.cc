#include "lanercnn/mapdb/file_ingest.h"

#include <chrono>
#include <string>

#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"

namespace lanercnn::mapdb {

absl::Status EnsureMapFile(MapStore& store, std::string_view map_id,
                           const std::filesystem::path& map_file) {
  auto bytes = ReadFile(map_file.string());
  if (!bytes.ok()) return bytes.status();
  const std::string sha = Sha256Hex(*bytes);
  auto existing = store.GetMap(map_id);
  if (existing.ok() && existing->source_sha256 == sha) return absl::OkStatus();
  const auto start = std::chrono::steady_clock::now();
  auto graph = ImportMap(*bytes, map_file.string(), MapFormat::kUnspecified, {});
  if (!graph.ok()) return graph.status();
  IngestRequest request;
  request.map_id = std::string(map_id);
  request.format =
      DetectMapFormat(map_file.string(), *bytes).value_or(MapFormat::kUnspecified);
  request.source_name = map_file.filename().string();
  request.source_sha256 = sha;
  request.parse_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  auto info = store.Ingest(request, *graph);
  return info.ok() ? absl::OkStatus() : info.status();
}

}  // namespace lanercnn::mapdb
