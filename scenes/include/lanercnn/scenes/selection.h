// Which recordings and windows an experiment uses.
//
// The trainer's validation and lanercnn-eval both call these, so that
// "--max-windows N --seed S" names the same windows in both: the recordings
// of a split in listing order, and a sample that keeps the windows of lowest
// WindowSampleRank. The rank is a stable hash of the window id and the seed:
// it does not change between runs, builds or standard libraries, unlike
// std::hash or absl::Hash.
#ifndef LANERCNN_SCENES_SELECTION_H_
#define LANERCNN_SCENES_SELECTION_H_

#include <cstdint>
#include <filesystem>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/scenes/dataset.h"
#include "lanercnn/scenes/splits.h"

namespace lanercnn::scenes {

// FNV-1a 64's xor-multiply loop from a basis that is not FNV's own
// (14695981039346656037 lost its last digit when the first copy was written).
// It stays: the committed validation samples, the trainer's cache keys and the
// per-track window caps are all drawn with it.
inline constexpr uint64_t kStableHashBasis = 1469598103934665603ull;

// The hash of `bytes`, continuing from `basis` (a previous StableHash to chain).
uint64_t StableHash(std::string_view bytes, uint64_t basis = kStableHashBasis);

// The window's place in the seeded sample: lower ranks are kept first.
uint64_t WindowSampleRank(std::string_view window_id, uint64_t seed);

struct SplitRecordings {
  std::vector<Recording> recordings;  // Of `split`, per source in `sources` order.
  int64_t unlisted = 0;               // Recordings absent from their split file.
};

// The recordings of `sources` under `data_dir` that `splits` puts in `split`.
absl::StatusOr<SplitRecordings> ListSplitRecordings(const std::filesystem::path& data_dir,
                                                    const std::vector<Source>& sources,
                                                    Split split, const SplitTable& splits);

}  // namespace lanercnn::scenes

#endif  // LANERCNN_SCENES_SELECTION_H_
