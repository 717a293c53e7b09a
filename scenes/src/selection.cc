#include "lanercnn/scenes/selection.h"

#include <string>
#include <utility>

namespace lanercnn::scenes {

uint64_t StableHash(std::string_view bytes, uint64_t basis) {
  uint64_t h = basis;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

uint64_t WindowSampleRank(std::string_view window_id, uint64_t seed) {
  return StableHash(window_id, StableHash(std::to_string(seed)));
}

absl::StatusOr<SplitRecordings> ListSplitRecordings(const std::filesystem::path& data_dir,
                                                    const std::vector<Source>& sources,
                                                    Split split, const SplitTable& splits) {
  SplitRecordings out;
  for (Source source : sources) {
    auto listed = ListRecordings(data_dir, source);
    if (!listed.ok()) return listed.status();
    for (Recording& r : *listed) {
      const std::string_view name = SourceName(r.source);
      if (!splits.Of(name, r.recording_id).has_value()) ++out.unlisted;
      if (splits.In(split, name, r.recording_id)) out.recordings.push_back(std::move(r));
    }
  }
  return out;
}

}  // namespace lanercnn::scenes
