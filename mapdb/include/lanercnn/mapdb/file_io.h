// Reading files that may be gzip-compressed.
//
// ReadFile returns the whole file; when it starts with the gzip magic bytes it
// is inflated first, so "x.xml" and "x.xml.gz" read the same. Errors name the
// path (NotFound for a missing file).
#ifndef LANERCNN_MAPDB_FILE_IO_H_
#define LANERCNN_MAPDB_FILE_IO_H_

#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace lanercnn::mapdb {

absl::StatusOr<std::string> ReadFile(const std::string& path);

// Inflates gzip data when `bytes` begins with the gzip magic; otherwise
// returns it unchanged. `name` is used in error messages.
absl::StatusOr<std::string> MaybeGunzip(std::string bytes, std::string_view name);

// The file's name without directories, ".gz" and one further extension (and
// CommonRoad's ".cr"): "/a/DR_USA.osm" -> "DR_USA", "x.cr.xml.gz" -> "x".
std::string FileStem(std::string_view path);

// 1-based line number of byte `offset` in `text` (for parser errors).
int LineOfOffset(std::string_view text, size_t offset);

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_FILE_IO_H_
