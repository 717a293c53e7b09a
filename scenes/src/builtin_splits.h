// The committed split files, compiled into the library (builtin_splits.cmake
// generates the definition from scenes/splits/*.txt).
#ifndef LANERCNN_SCENES_BUILTIN_SPLITS_H_
#define LANERCNN_SCENES_BUILTIN_SPLITS_H_

#include <span>
#include <string_view>

namespace lanercnn::scenes::internal {

struct BuiltinSplitFile {
  std::string_view source;  // The file's stem: a source name.
  std::string_view text;    // The file's contents.
};

// Sorted by source.
std::span<const BuiltinSplitFile> BuiltinSplitFiles();

}  // namespace lanercnn::scenes::internal

#endif  // LANERCNN_SCENES_BUILTIN_SPLITS_H_
