// Keeping a store in step with a map file on disk.
//
// The trainer and the evaluator fill their stores on demand from the map
// files that the recordings name. EnsureMapFile is their one rule: the store
// holds `map_id` as the file is now, judged by the file's SHA-256 recorded at
// ingest; an absent map or a changed file is (re-)ingested, an unchanged one
// costs one file read and one row lookup. Errors name the file.
#ifndef LANERCNN_MAPDB_FILE_INGEST_H_
#define LANERCNN_MAPDB_FILE_INGEST_H_

#include <filesystem>
#include <string_view>

#include "absl/status/status.h"
#include "lanercnn/mapdb/map_store.h"

namespace lanercnn::mapdb {

// OK when the store already held the file's bytes or now does; the importer's
// or the store's error otherwise (the store is then as it was).
absl::Status EnsureMapFile(MapStore& store, std::string_view map_id,
                           const std::filesystem::path& map_file);

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_FILE_INGEST_H_
