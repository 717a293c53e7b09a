// The cache of preprocessed windows: TrainingSamples serialized to disk so
// epochs after the first do no map, LaneRoI or feature work.
//
// Layout: one shard file per recording,
//   <cache dir>/<key as 16 hex digits>/<source>/<recording id, '/' -> '__'>.samples
// where the key hashes everything a sample depends on (CacheKey): the format
// version, the non-learned ModelConfig fields, the window options and the
// sample options. A shard is written to a temporary file and renamed, so a
// shard that exists is complete; a crash leaves at most a stray temporary.
//
// Shard format (little-endian):
//   "LRCNSMPL" | u32 version | u64 key | u32 count | count x record
//   record: u64 record size | u32 n | n bytes window id | u64 sample size |
//           the sample bytes, zlib-compressed (level 1: ~3x smaller, ~3 ms to
//           inflate a 1 MB sample)
// The window id stands uncompressed so a sample can be drawn by id without
// inflating it.
// Sample bytes: the window (every track step), the SceneInput (actors with
// frame, speed and RoI node list — the RoI's own relation lists are not kept,
// the stacked roi_graph has them —, skipped actors with their status, node
// features stored sparsely: the 11 static columns of every node plus the
// motion columns of the nodes that have any, node geometry, relation lists,
// pool pairs with poses, global graph), the labels, the stats. Readers check
// magic, version, key and every length; a bad shard is DataLoss naming it.
//
// Bump kSampleCacheVersion whenever EncodeScene's output or the labels change
// meaning (the code is not hashed); stale shards then live under another key.
#ifndef LANERCNN_TRAIN_SRC_SAMPLE_CACHE_H_
#define LANERCNN_TRAIN_SRC_SAMPLE_CACHE_H_

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/model/model_config.h"
#include "lanercnn/scenes/windows.h"
#include "lanercnn/train/sample.h"

namespace lanercnn::train {

inline constexpr uint32_t kSampleCacheVersion = 3;

uint64_t CacheKey(const model::ModelConfig& config, const scenes::WindowOptions& windows,
                  const SampleOptions& samples);

std::string SerializeSample(const TrainingSample& sample);
absl::StatusOr<TrainingSample> ParseSample(std::string_view bytes);

// Writes a shard atomically (temporary file + rename).
absl::Status WriteShard(const std::filesystem::path& path, uint64_t key,
                        const std::vector<std::string>& serialized_samples);

// An opened shard: the offsets of its samples; Read() reads one on demand.
class Shard {
 public:
  static absl::StatusOr<Shard> Open(const std::filesystem::path& path, uint64_t key);
  size_t size() const { return offsets_.size(); }
  const std::filesystem::path& path() const { return path_; }
  uint64_t bytes() const { return bytes_; }
  absl::StatusOr<TrainingSample> Read(size_t index) const;
  // The window id of sample `index` (the first field of its bytes), without
  // parsing the rest.
  absl::StatusOr<std::string> WindowId(size_t index) const;

 private:
  absl::StatusOr<std::string> ReadRecord(size_t index) const;

  std::filesystem::path path_;
  std::vector<std::pair<uint64_t, uint64_t>> offsets_;  // (offset, size).
  uint64_t bytes_ = 0;
};

std::filesystem::path ShardPath(const std::filesystem::path& cache_dir, uint64_t key,
                                std::string_view source, std::string_view recording_id);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_SAMPLE_CACHE_H_
