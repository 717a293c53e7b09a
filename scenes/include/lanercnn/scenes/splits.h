// Train/val splits by whole recording, kept as file lists in the repository.
//
// scenes/splits/<source>.txt holds one line per recording: "<split> <recording id>",
// split = train | val, '#' starts a comment. The files are the source of
// truth: MakeSplitFile() wrote them once with the rule below, and they are
// committed so the split never moves when data or code change. A recording
// absent from its file is in neither split (and reported by the tools).
//
// The rule (docs/scenes.md): recordings are grouped into split units that
// must not be separated (one recording, or the windows cut from one), units
// are sorted by name within each stratum (INTERACTION: per location), and
// every fifth unit, starting with the third, goes to val; a stratum with a
// single unit goes to val.
#ifndef LANERCNN_SCENES_SPLITS_H_
#define LANERCNN_SCENES_SPLITS_H_

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace lanercnn::scenes {

enum class Split : int { kTrain = 0, kVal = 1, kAll = 2 };
std::string_view SplitName(Split s);
absl::StatusOr<Split> ParseSplit(std::string_view name);

// The unit a recording belongs to for splitting, and the stratum it is
// balanced within. `source` is a dataset source name ("interaction", "sind", ...).
struct SplitUnit {
  std::string stratum;
  std::string unit;
};
SplitUnit SplitUnitOf(std::string_view source, std::string_view recording_id);

// The rule above applied to `recording_ids`: recording id -> kTrain / kVal.
std::map<std::string, Split> AssignSplits(std::string_view source,
                                          const std::vector<std::string>& recording_ids);

// The text of scenes/splits/<source>.txt for `assignment`.
std::string MakeSplitFile(std::string_view source, const std::map<std::string, Split>& assignment);

class SplitTable {
 public:
  // Reads every <source>.txt in `dir`. Errors name the file and line.
  static absl::StatusOr<SplitTable> Load(const std::filesystem::path& dir);
  // The committed scenes/splits files, compiled into the library: a built
  // tool needs no source tree to know the split.
  static SplitTable Builtin();
  // Load(dir), or Builtin() when `dir` is empty (the tools' --splits unset).
  static absl::StatusOr<SplitTable> LoadOrBuiltin(const std::filesystem::path& dir);
  // kTrain or kVal; nullopt when the recording is not listed.
  std::optional<Split> Of(std::string_view source, std::string_view recording_id) const;
  // Whether `recording_id` belongs to `split` (kAll: listed or not).
  bool In(Split split, std::string_view source, std::string_view recording_id) const;
  size_t size() const { return splits_.size(); }

 private:
  // Adds the lines of one split file; errors name `file_label` and the line.
  absl::Status AddFile(std::string_view source, std::string_view text, std::string_view file_label);

  std::map<std::pair<std::string, std::string>, Split, std::less<>> splits_;
};

}  // namespace lanercnn::scenes

#endif  // LANERCNN_SCENES_SPLITS_H_
