// SampleSet: the TrainingSamples of one split of the chosen sources, cached
// on disk (sample_cache.h) and read back on demand.
//
// Prepare() walks the recordings of the split (the committed split files),
// and for each recording whose shard is missing: ingests its map into the
// store if needed (mapdb::EnsureMapFile), cuts it into windows
// (scenes::MakeWindows), loads one region covering every window's SampleRegion (a recording's windows all
// lie on one map), and encodes and labels every window (BuildSample). Windows
// that encode no actor or, for training, supervise none are left out of the
// shard. Recordings are prepared on `threads` worker threads; the result does
// not depend on the thread count (a shard is a function of its recording).
//
// Index order is deterministic: recordings sorted by (source, id), then the
// windows in MakeWindows order. With max_windows > 0, a sample of windows is
// kept, chosen exactly as lanercnn-eval's --max-windows/--seed chooses (rank
// by FNV-1a of the window id seeded with the decimal seed, keep the lowest),
// so a capped validation set is the same windows lanercnn-eval scores.
#ifndef LANERCNN_TRAIN_SRC_DATASET_H_
#define LANERCNN_TRAIN_SRC_DATASET_H_

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/model/model_config.h"
#include "lanercnn/scenes/dataset.h"
#include "lanercnn/scenes/splits.h"
#include "lanercnn/scenes/windows.h"
#include "lanercnn/train/sample.h"
#include "sample_cache.h"

namespace lanercnn::train {

struct DatasetSpec {
  std::filesystem::path data_dir;
  std::filesystem::path splits_dir;  // Empty: the built-in committed split.
  std::filesystem::path map_store;
  std::filesystem::path cache_dir;
  std::vector<scenes::Source> sources;
  scenes::Split split = scenes::Split::kTrain;
  scenes::WindowOptions windows;
  SampleOptions samples;
  bool require_labels = true;        // Drop windows that supervise no actor.
  model::ModelConfig model;
  int64_t max_windows = 0;           // 0: all.
  uint64_t seed = 0;                 // Of the max_windows sample.
  int threads = 2;
};

struct SampleRef {
  int32_t shard = 0;
  int32_t index = 0;
};

class SampleSet {
 public:
  // `log` gets one line per prepared recording (may be empty).
  static absl::StatusOr<SampleSet> Prepare(const DatasetSpec& spec,
                                           const std::function<void(const std::string&)>& log);

  size_t size() const { return refs_.size(); }
  // The source of sample i, as an index into sources() (spec.sources' order).
  int32_t source_of(size_t i) const { return shard_source_[refs_[i].shard]; }
  const std::vector<scenes::Source>& sources() const { return sources_; }
  absl::StatusOr<TrainingSample> Get(size_t i) const;
  uint64_t cache_bytes() const { return bytes_; }
  size_t shards() const { return shards_.size(); }
  int64_t recordings_prepared() const { return prepared_; }

 private:
  std::vector<Shard> shards_;
  std::vector<int32_t> shard_source_;  // Per shard: index into sources_.
  std::vector<scenes::Source> sources_;
  std::vector<SampleRef> refs_;
  uint64_t bytes_ = 0;
  int64_t prepared_ = 0;
};

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_DATASET_H_
