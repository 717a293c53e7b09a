#include "dataset.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <set>
#include <thread>

#include "absl/strings/str_format.h"
#include "lanercnn/mapdb/file_ingest.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/scenes/selection.h"

namespace lanercnn::train {
namespace {

using Clock = std::chrono::steady_clock;

struct ShardResult {
  absl::Status status;
  std::string line;
};

// Encodes one recording into its shard.
ShardResult PrepareRecording(const DatasetSpec& spec, mapdb::MapStore& store,
                             const scenes::Recording& recording, uint64_t key,
                             const std::filesystem::path& path) {
  const auto start = Clock::now();
  auto read = scenes::LoadRecording(recording);
  if (!read.ok()) return {read.status(), ""};
  const std::vector<input::Window> windows = scenes::MakeWindows(read->scene, spec.windows);
  std::vector<std::string> serialized;
  int64_t labels = 0, nodes = 0, failed = 0;
  if (!windows.empty()) {
    // One region for the whole recording: the union of its windows' regions.
    mapdb::Box2 box = SampleRegion(windows.front(), spec.samples, spec.model);
    for (const input::Window& w : windows) {
      const mapdb::Box2 b = SampleRegion(w, spec.samples, spec.model);
      box = {std::min(box.min_x, b.min_x), std::min(box.min_y, b.min_y),
             std::max(box.max_x, b.max_x), std::max(box.max_y, b.max_y)};
    }
    auto region = store.LoadRegion(recording.map_id, box);
    if (!region.ok()) return {region.status(), ""};
    for (const input::Window& w : windows) {
      auto sample = BuildSample(*region, w, spec.model, spec.samples);
      if (!sample.ok()) {
        ++failed;
        continue;
      }
      if (spec.require_labels && (sample->labels.empty() || sample->input.actors.empty())) continue;
      labels += static_cast<int64_t>(sample->labels.size());
      nodes += sample->input.num_nodes();
      serialized.push_back(SerializeSample(*sample));
    }
  }
  uint64_t bytes = 0;
  for (const std::string& s : serialized) bytes += s.size();
  if (absl::Status s = WriteShard(path, key, serialized); !s.ok()) return {s, ""};
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return {absl::OkStatus(),
          absl::StrFormat("%s: %d windows -> %d samples, %d supervised actors, %.0f nodes/sample, "
                          "%d failed, %.1f MB before compression, %.1f s (%.1f ms/window)",
                          recording.recording_id, windows.size(), serialized.size(), labels,
                          serialized.empty() ? 0.0 : double(nodes) / serialized.size(), failed,
                          bytes / 1e6, seconds,
                          windows.empty() ? 0.0 : 1e3 * seconds / windows.size())};
}

}  // namespace

absl::StatusOr<SampleSet> SampleSet::Prepare(const DatasetSpec& spec,
                                             const std::function<void(const std::string&)>& log) {
  auto splits = scenes::SplitTable::LoadOrBuiltin(spec.splits_dir);
  if (!splits.ok()) return splits.status();
  auto listed = scenes::ListSplitRecordings(spec.data_dir, spec.sources, spec.split, *splits);
  if (!listed.ok()) return listed.status();
  const std::vector<scenes::Recording>& recordings = listed->recordings;
  if (recordings.empty()) {
    return absl::NotFoundError(absl::StrFormat("no recordings of split %s under %s",
                                               scenes::SplitName(spec.split),
                                               spec.data_dir.string()));
  }
  const uint64_t key = CacheKey(spec.model, spec.windows, spec.samples);
  std::vector<std::filesystem::path> paths;
  std::vector<size_t> missing;
  for (size_t i = 0; i < recordings.size(); ++i) {
    paths.push_back(ShardPath(spec.cache_dir, key, scenes::SourceName(recordings[i].source),
                              recordings[i].recording_id));
    if (!Shard::Open(paths.back(), key).ok()) missing.push_back(i);
  }

  SampleSet set;
  if (!missing.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(spec.map_store.parent_path(), ec);
    auto store = mapdb::MapStore::Open(spec.map_store.string());
    if (!store.ok()) return store.status();
    std::set<std::string> maps;
    for (size_t i : missing) {
      if (!maps.insert(recordings[i].map_id).second) continue;
      if (recordings[i].map_path.empty()) {
        return absl::FailedPreconditionError(
            absl::StrFormat("recording %s has no map file", recordings[i].recording_id));
      }
      if (absl::Status s = mapdb::EnsureMapFile(**store, recordings[i].map_id,
                                                recordings[i].map_path);
          !s.ok()) {
        return s;
      }
    }
    std::atomic<size_t> next{0};
    std::mutex mu;
    absl::Status first_error;
    auto worker = [&] {
      for (size_t k; (k = next.fetch_add(1)) < missing.size();) {
        const size_t i = missing[k];
        ShardResult r = PrepareRecording(spec, **store, recordings[i], key, paths[i]);
        std::lock_guard<std::mutex> lock(mu);
        if (!r.status.ok()) {
          if (first_error.ok()) {
            first_error = absl::Status(r.status.code(),
                                       absl::StrFormat("%s: %s", recordings[i].recording_id,
                                                       r.status.message()));
          }
          next = missing.size();
          continue;
        }
        ++set.prepared_;
        if (log) log(absl::StrFormat("[%d/%d] %s", set.prepared_, missing.size(), r.line));
      }
    };
    std::vector<std::thread> threads;
    for (int t = 0; t < std::max(1, spec.threads); ++t) threads.emplace_back(worker);
    for (std::thread& t : threads) t.join();
    if (!first_error.ok()) return first_error;
  }

  std::vector<std::pair<uint64_t, SampleRef>> ranked;
  set.sources_ = spec.sources;
  for (size_t i = 0; i < recordings.size(); ++i) {
    auto shard = Shard::Open(paths[i], key);
    if (!shard.ok()) return shard.status();
    const auto source = std::find(spec.sources.begin(), spec.sources.end(), recordings[i].source);
    set.shard_source_.push_back(static_cast<int32_t>(source - spec.sources.begin()));
    set.bytes_ += shard->bytes();
    const auto s = static_cast<int32_t>(set.shards_.size());
    for (size_t k = 0; k < shard->size(); ++k) {
      SampleRef ref{s, static_cast<int32_t>(k)};
      if (spec.max_windows > 0) {
        auto id = shard->WindowId(k);
        if (!id.ok()) return id.status();
        ranked.emplace_back(scenes::WindowSampleRank(*id, spec.seed), ref);
      } else {
        set.refs_.push_back(ref);
      }
    }
    set.shards_.push_back(*std::move(shard));
  }
  if (spec.max_windows > 0) {
    // lanercnn-eval keeps the lowest ranks; the kept windows stay in index order.
    std::stable_sort(ranked.begin(), ranked.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    if (static_cast<int64_t>(ranked.size()) > spec.max_windows) ranked.resize(spec.max_windows);
    std::sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
      return std::tie(a.second.shard, a.second.index) < std::tie(b.second.shard, b.second.index);
    });
    for (const auto& r : ranked) set.refs_.push_back(r.second);
  }
  return set;
}

absl::StatusOr<TrainingSample> SampleSet::Get(size_t i) const {
  if (i >= refs_.size()) return absl::OutOfRangeError("sample index out of range");
  return shards_[refs_[i].shard].Read(refs_[i].index);
}

}  // namespace lanercnn::train
