#include "sample_cache.h"

#include <unistd.h>

#include <cstring>
#include <fstream>
#include <type_traits>

#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "lanercnn/model/features.h"
#include "lanercnn/scenes/selection.h"
#include "nlohmann/json.hpp"
#include "zlib.h"

namespace lanercnn::train {
namespace {

constexpr char kMagic[8] = {'L', 'R', 'C', 'N', 'S', 'M', 'P', 'L'};

// Appends little-endian PODs and length-prefixed arrays.
class Writer {
 public:
  template <typename T>
  void Put(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const size_t at = out_.size();
    out_.resize(at + sizeof(T));
    std::memcpy(out_.data() + at, &v, sizeof(T));
  }
  template <typename T>
  void PutArray(const T* data, size_t n) {
    Put<uint64_t>(n);
    const size_t at = out_.size();
    out_.resize(at + n * sizeof(T));
    if (n > 0) std::memcpy(out_.data() + at, data, n * sizeof(T));
  }
  template <typename T>
  void PutVector(const std::vector<T>& v) { PutArray(v.data(), v.size()); }
  void PutString(std::string_view s) { PutArray(s.data(), s.size()); }
  template <typename T>
  void PutOptional(const std::optional<T>& v) {
    Put<uint8_t>(v.has_value());
    if (v) Put<T>(*v);
  }
  std::string Take() { return std::move(out_); }

 private:
  std::string out_;
};

class Reader {
 public:
  explicit Reader(std::string_view in) : in_(in) {}
  bool ok() const { return ok_; }
  template <typename T>
  T Get() {
    T v{};
    if (!Need(sizeof(T))) return v;
    std::memcpy(&v, in_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  template <typename T>
  std::vector<T> GetVector() {
    const auto n = Get<uint64_t>();
    std::vector<T> v;
    if (!ok_ || n > (in_.size() - at_) / sizeof(T) || !Need(n * sizeof(T))) {
      ok_ = false;
      return v;
    }
    v.resize(n);
    if (n > 0) std::memcpy(v.data(), in_.data() + at_, n * sizeof(T));
    at_ += n * sizeof(T);
    return v;
  }
  std::string GetString() {
    const std::vector<char> v = GetVector<char>();
    return std::string(v.begin(), v.end());
  }
  template <typename T>
  std::optional<T> GetOptional() {
    if (!Get<uint8_t>()) return std::nullopt;
    return Get<T>();
  }
  bool AtEnd() const { return at_ == in_.size(); }

 private:
  bool Need(size_t n) {
    if (!ok_ || in_.size() - at_ < n) ok_ = false;
    return ok_;
  }
  std::string_view in_;
  size_t at_ = 0;
  bool ok_ = true;
};

void PutEdges(Writer& w, const mapdb::NodeEdges& e) {
  w.PutVector(e.u);
  w.PutVector(e.v);
}
mapdb::NodeEdges GetEdges(Reader& r) {
  mapdb::NodeEdges e;
  e.u = r.GetVector<int32_t>();
  e.v = r.GetVector<int32_t>();
  if (e.u.size() != e.v.size()) e.u.clear(), e.v.clear();
  return e;
}

void PutGraph(Writer& w, const model::GraphRelations& g) {
  w.Put<int32_t>(g.num_nodes);
  w.Put<uint32_t>(static_cast<uint32_t>(g.relations.size()));
  for (const mapdb::NodeEdges& e : g.relations) PutEdges(w, e);
}
model::GraphRelations GetGraph(Reader& r) {
  model::GraphRelations g;
  g.num_nodes = r.Get<int32_t>();
  const auto n = r.Get<uint32_t>();
  for (uint32_t i = 0; i < n && r.ok() && i < 1024; ++i) g.relations.push_back(GetEdges(r));
  return g;
}

void PutPairs(Writer& w, const model::PoolPairs& p) {
  w.Put<int32_t>(p.num_targets);
  w.PutVector(p.target);
  w.PutVector(p.source);
  w.PutArray(p.pose.data(), static_cast<size_t>(p.pose.size()));
}
model::PoolPairs GetPairs(Reader& r) {
  model::PoolPairs p;
  p.num_targets = r.Get<int32_t>();
  p.target = r.GetVector<int32_t>();
  p.source = r.GetVector<int32_t>();
  const std::vector<float> pose = r.GetVector<float>();
  p.pose.resize(static_cast<Eigen::Index>(p.target.size()), model::kPoseDim);
  if (pose.size() == static_cast<size_t>(p.pose.size()) && p.source.size() == p.target.size()) {
    if (!pose.empty()) std::memcpy(p.pose.data(), pose.data(), pose.size() * sizeof(float));
  } else {
    p.target.clear();
    p.source.clear();
    p.pose.resize(0, model::kPoseDim);
    p.num_targets = -1;  // Flags the inconsistency to the caller.
  }
  return p;
}

void PutWindow(Writer& w, const input::Window& win) {
  w.PutString(win.id);
  w.PutString(win.source);
  w.PutString(win.recording_id);
  w.PutString(win.map_id);
  w.Put<int64_t>(win.present_frame);
  w.Put<double>(win.present_time);
  w.Put<int32_t>(win.past_steps);
  w.Put<int32_t>(win.future_steps);
  w.Put<double>(win.dt);
  w.Put<uint64_t>(win.tracks.size());
  for (const input::WindowTrack& t : win.tracks) {
    w.PutString(t.id);
    w.Put<int32_t>(static_cast<int32_t>(t.type));
    w.PutOptional(t.length);
    w.PutOptional(t.width);
    w.Put<uint64_t>(t.steps.size());
    for (const input::GridState& s : t.steps) {
      w.Put<uint8_t>(s.valid);
      w.Put<double>(s.x);
      w.Put<double>(s.y);
      w.PutOptional(s.heading);
      w.PutOptional(s.vx);
      w.PutOptional(s.vy);
    }
  }
  std::vector<int32_t> targets(win.target_indices.begin(), win.target_indices.end());
  w.PutVector(targets);
}

input::Window GetWindow(Reader& r) {
  input::Window win;
  win.id = r.GetString();
  win.source = r.GetString();
  win.recording_id = r.GetString();
  win.map_id = r.GetString();
  win.present_frame = r.Get<int64_t>();
  win.present_time = r.Get<double>();
  win.past_steps = r.Get<int32_t>();
  win.future_steps = r.Get<int32_t>();
  win.dt = r.Get<double>();
  const auto tracks = r.Get<uint64_t>();
  for (uint64_t i = 0; i < tracks && r.ok(); ++i) {
    input::WindowTrack t;
    t.id = r.GetString();
    t.type = static_cast<input::ActorType>(r.Get<int32_t>());
    t.length = r.GetOptional<double>();
    t.width = r.GetOptional<double>();
    const auto steps = r.Get<uint64_t>();
    for (uint64_t k = 0; k < steps && r.ok() && k < 100000; ++k) {
      input::GridState s;
      s.valid = r.Get<uint8_t>() != 0;
      s.x = r.Get<double>();
      s.y = r.Get<double>();
      s.heading = r.GetOptional<double>();
      s.vx = r.GetOptional<double>();
      s.vy = r.GetOptional<double>();
      t.steps.push_back(s);
    }
    win.tracks.push_back(std::move(t));
  }
  const std::vector<int32_t> targets = r.GetVector<int32_t>();
  win.target_indices.assign(targets.begin(), targets.end());
  return win;
}

void PutInput(Writer& w, const model::SceneInput& in) {
  w.PutString(in.config.ToJson());
  w.Put<uint64_t>(in.actors.size());
  for (const model::EncodedActor& a : in.actors) {
    w.Put<int32_t>(a.track_index);
    w.Put<double>(a.frame.x);
    w.Put<double>(a.frame.y);
    w.Put<double>(a.frame.heading);
    w.Put<uint8_t>(a.frame.heading_observed);
    w.Put<double>(a.speed_mps);
    w.PutVector(a.roi.nodes);
    w.PutVector(a.roi.seeds);
    w.Put<double>(a.roi.range_m);
    w.Put<int32_t>(a.first_node);
    w.Put<int32_t>(a.num_nodes);
  }
  w.Put<uint64_t>(in.skipped.size());
  for (const model::SkippedActor& s : in.skipped) {
    w.Put<int32_t>(s.track_index);
    w.Put<int32_t>(static_cast<int32_t>(s.reason.code()));
    w.PutString(std::string(s.reason.message()));
  }
  // Features: the static columns densely, the motion columns of the rows
  // that have any non-zero one.
  const auto n = static_cast<int64_t>(in.node_features.rows());
  const auto d = static_cast<int64_t>(in.node_features.cols());
  const int64_t s = std::min<int64_t>(d, model::kNodeStaticFeatures);
  w.Put<int64_t>(n);
  w.Put<int64_t>(d);
  std::vector<float> dense;
  dense.reserve(static_cast<size_t>(n * s));
  std::vector<int32_t> motion_rows;
  std::vector<float> motion;
  for (int64_t i = 0; i < n; ++i) {
    const float* row = in.node_features.data() + i * d;
    dense.insert(dense.end(), row, row + s);
    bool any = false;
    for (int64_t j = s; j < d && !any; ++j) any = row[j] != 0.f;
    if (any) {
      motion_rows.push_back(static_cast<int32_t>(i));
      motion.insert(motion.end(), row + s, row + d);
    }
  }
  w.PutVector(dense);
  w.PutVector(motion_rows);
  w.PutVector(motion);
  static_assert(std::is_trivially_copyable_v<model::PoolVector>);
  w.PutVector(in.node_geometry);
  w.PutVector(in.node_region_index);
  PutGraph(w, in.roi_graph);
  PutPairs(w, in.shortcut_pairs);
  w.PutVector(in.shortcut_valid);
  w.PutVector(in.global_nodes);
  PutGraph(w, in.global_graph);
  PutPairs(w, in.gather_pairs);
  PutPairs(w, in.scatter_pairs);
}

absl::Status GetInput(Reader& r, model::SceneInput& in) {
  auto config = model::ModelConfig::FromJson(r.GetString());
  if (!config.ok()) return config.status();
  in.config = *config;
  const auto actors = r.Get<uint64_t>();
  for (uint64_t i = 0; i < actors && r.ok(); ++i) {
    model::EncodedActor a;
    a.track_index = r.Get<int32_t>();
    a.frame.x = r.Get<double>();
    a.frame.y = r.Get<double>();
    a.frame.heading = r.Get<double>();
    a.frame.heading_observed = r.Get<uint8_t>() != 0;
    a.speed_mps = r.Get<double>();
    a.roi.nodes = r.GetVector<int32_t>();
    a.roi.seeds = r.GetVector<int32_t>();
    a.roi.range_m = r.Get<double>();
    a.first_node = r.Get<int32_t>();
    a.num_nodes = r.Get<int32_t>();
    in.actors.push_back(std::move(a));
  }
  const auto skipped = r.Get<uint64_t>();
  for (uint64_t i = 0; i < skipped && r.ok(); ++i) {
    model::SkippedActor s;
    s.track_index = r.Get<int32_t>();
    const auto code = static_cast<absl::StatusCode>(r.Get<int32_t>());
    s.reason = absl::Status(code, r.GetString());
    in.skipped.push_back(std::move(s));
  }
  const auto n = r.Get<int64_t>();
  const auto d = r.Get<int64_t>();
  const std::vector<float> dense = r.GetVector<float>();
  const std::vector<int32_t> motion_rows = r.GetVector<int32_t>();
  const std::vector<float> motion = r.GetVector<float>();
  const int64_t s = std::min<int64_t>(d, model::kNodeStaticFeatures);
  if (!r.ok() || n < 0 || d != in.config.node_feature_dim() ||
      dense.size() != static_cast<size_t>(n * s) ||
      motion.size() != motion_rows.size() * static_cast<size_t>(d - s)) {
    return absl::DataLossError("node features are inconsistent");
  }
  in.node_features = model::RowMatrix::Zero(n, d);
  for (int64_t i = 0; i < n; ++i) {
    std::memcpy(in.node_features.data() + i * d, dense.data() + i * s, sizeof(float) * s);
  }
  for (size_t k = 0; k < motion_rows.size(); ++k) {
    const int32_t row = motion_rows[k];
    if (row < 0 || row >= n) return absl::DataLossError("motion feature row out of range");
    std::memcpy(in.node_features.data() + row * d + s, motion.data() + k * (d - s),
                sizeof(float) * (d - s));
  }
  in.node_geometry = r.GetVector<model::PoolVector>();
  in.node_region_index = r.GetVector<int32_t>();
  in.roi_graph = GetGraph(r);
  in.shortcut_pairs = GetPairs(r);
  in.shortcut_valid = r.GetVector<uint8_t>();
  in.global_nodes = r.GetVector<int32_t>();
  in.global_graph = GetGraph(r);
  in.gather_pairs = GetPairs(r);
  in.scatter_pairs = GetPairs(r);
  if (!r.ok()) return absl::DataLossError("truncated scene input");
  // Every index the network follows must be in range.
  const int32_t nodes = static_cast<int32_t>(n);
  const auto g = static_cast<int32_t>(in.global_nodes.size());
  auto graph_ok = [](const model::GraphRelations& gr, int32_t size) {
    if (gr.num_nodes != size) return false;
    for (const mapdb::NodeEdges& e : gr.relations) {
      for (size_t i = 0; i < e.size(); ++i) {
        if (e.u[i] < 0 || e.u[i] >= size || e.v[i] < 0 || e.v[i] >= size) return false;
      }
    }
    return true;
  };
  auto pairs_ok = [](const model::PoolPairs& p, int32_t targets, int32_t sources) {
    if (p.num_targets != targets) return false;
    for (size_t i = 0; i < p.size(); ++i) {
      if (p.target[i] < 0 || p.target[i] >= targets || p.source[i] < 0 || p.source[i] >= sources) {
        return false;
      }
    }
    return true;
  };
  const auto pv = static_cast<int32_t>(in.actors.size()) * in.config.past_vectors();
  bool actors_ok = true;
  for (const model::EncodedActor& a : in.actors) {
    actors_ok = actors_ok && a.first_node >= 0 && a.num_nodes >= 0 &&
                a.first_node + a.num_nodes <= nodes &&
                static_cast<int32_t>(a.roi.nodes.size()) == a.num_nodes;
  }
  if (!actors_ok || in.node_geometry.size() != static_cast<size_t>(n) ||
      in.node_region_index.size() != static_cast<size_t>(n) || !graph_ok(in.roi_graph, nodes) ||
      !graph_ok(in.global_graph, g) || !pairs_ok(in.shortcut_pairs, pv, nodes) ||
      in.shortcut_valid.size() != static_cast<size_t>(pv) || !pairs_ok(in.gather_pairs, g, nodes) ||
      !pairs_ok(in.scatter_pairs, nodes, g)) {
    return absl::DataLossError("scene input indices are inconsistent");
  }
  return absl::OkStatus();
}

// The window id: the first field of a serialized sample.
absl::StatusOr<std::string> ParseWindowId(std::string_view sample) {
  Reader r(sample);
  std::string id = r.GetString();
  if (!r.ok()) return absl::DataLossError("sample too short for its window id");
  return id;
}

}  // namespace

uint64_t CacheKey(const model::ModelConfig& config, const scenes::WindowOptions& windows,
                  const SampleOptions& samples) {
  // The learned-only fields (ablation switches, decoding) do not change a sample.
  model::ModelConfig c = config;
  c.use_shortcut = c.use_interactor = c.use_refinement = true;
  c.num_modes = model::ModelConfig{}.num_modes;
  c.goal_dedup_m = model::ModelConfig{}.goal_dedup_m;
  // Decoding fields that came after the first keyed caches are left out of
  // the hash, so those caches (hours of preparation) keep their keys.
  nlohmann::json model = nlohmann::json::parse(c.ToJson());
  for (const char* decoding : {"goal_nms_across_m", "goal_nms_along_m", "goal_nms_along_fast_m",
                               "stay_speed_mps", "stay_radius_m"}) {
    model.erase(decoding);
  }
  nlohmann::json j = {
      {"version", kSampleCacheVersion},
      {"model", model},
      {"windows",
       {windows.past_steps, windows.future_steps, windows.dt, windows.stride_steps,
        static_cast<int>(windows.targets), windows.max_windows_per_track, windows.seed,
        windows.resample.on_step_tolerance, windows.resample.max_interpolation_gap,
        windows.resample.max_extrapolation}},
      {"samples",
       {samples.max_supervised_actors, samples.context_radius_m, samples.seed,
        samples.labels.negative_radius_m, samples.labels.max_positive_distance_m}},
  };
  // Keys of caches written before truncation existed stay what they were.
  if (samples.truncation.probability > 0.0) {
    j["truncation"] = {samples.truncation.probability, samples.truncation.min_steps};
  }
  return scenes::StableHash(j.dump());
}

std::string SerializeSample(const TrainingSample& sample) {
  Writer w;
  PutWindow(w, sample.window);
  PutInput(w, sample.input);
  w.Put<uint64_t>(sample.labels.size());
  for (const ActorLabel& l : sample.labels) {
    w.Put<int32_t>(l.actor);
    w.Put<int32_t>(l.positive);
    w.Put<float>(l.positive_distance_m);
    for (float v : l.goal_target) w.Put<float>(v);
    std::vector<double> future;
    for (const model::Vec2& p : l.future) future.insert(future.end(), {p.x(), p.y()});
    w.PutVector(future);
  }
  w.Put<SampleStats>(sample.stats);
  return w.Take();
}

absl::StatusOr<TrainingSample> ParseSample(std::string_view bytes) {
  Reader r(bytes);
  TrainingSample s;
  s.window = GetWindow(r);
  if (!r.ok()) return absl::DataLossError("truncated window");
  if (absl::Status st = GetInput(r, s.input); !st.ok()) return st;
  const auto labels = r.Get<uint64_t>();
  for (uint64_t i = 0; i < labels && r.ok(); ++i) {
    ActorLabel l;
    l.actor = r.Get<int32_t>();
    l.positive = r.Get<int32_t>();
    l.positive_distance_m = r.Get<float>();
    for (float& v : l.goal_target) v = r.Get<float>();
    const std::vector<double> future = r.GetVector<double>();
    for (size_t k = 0; k + 1 < future.size(); k += 2) l.future.emplace_back(future[k], future[k + 1]);
    if (l.actor < 0 || l.actor >= static_cast<int32_t>(s.input.actors.size()) || l.positive < 0 ||
        l.positive >= s.input.actors[l.actor].num_nodes ||
        static_cast<int>(l.future.size()) != s.input.config.future_steps) {
      return absl::DataLossError("label out of range");
    }
    s.labels.push_back(std::move(l));
  }
  s.stats = r.Get<SampleStats>();
  if (!r.ok() || !r.AtEnd()) return absl::DataLossError("truncated or oversized sample");
  for (const model::EncodedActor& a : s.input.actors) {
    if (a.track_index < 0 || a.track_index >= static_cast<int32_t>(s.window.tracks.size())) {
      return absl::DataLossError("actor track out of range");
    }
  }
  return s;
}

std::filesystem::path ShardPath(const std::filesystem::path& cache_dir, uint64_t key,
                                std::string_view source, std::string_view recording_id) {
  return cache_dir / absl::StrFormat("%016x", key) / std::string(source) /
         (absl::StrReplaceAll(std::string(recording_id), {{"/", "__"}}) + ".samples");
}

absl::StatusOr<std::string> CompressRecord(const std::string& sample) {
  auto id = ParseWindowId(sample);
  if (!id.ok()) return id.status();
  uLongf bound = compressBound(static_cast<uLong>(sample.size()));
  std::string packed(bound, '\0');
  if (compress2(reinterpret_cast<Bytef*>(packed.data()), &bound,
                reinterpret_cast<const Bytef*>(sample.data()), static_cast<uLong>(sample.size()),
                /*level=*/1) != Z_OK) {
    return absl::InternalError("zlib compress failed");
  }
  packed.resize(bound);
  Writer w;
  w.Put<uint32_t>(static_cast<uint32_t>(id->size()));
  std::string out = w.Take();
  out += *id;
  Writer raw;
  raw.Put<uint64_t>(sample.size());
  out += raw.Take();
  out += packed;
  return out;
}

absl::Status WriteShard(const std::filesystem::path& path, uint64_t key,
                        const std::vector<std::string>& samples) {
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path(), ec);
  if (ec) return absl::InternalError(absl::StrFormat("%s: %s", path.parent_path().string(), ec.message()));
  Writer header;
  for (char c : kMagic) header.Put<char>(c);
  header.Put<uint32_t>(kSampleCacheVersion);
  header.Put<uint64_t>(key);
  header.Put<uint32_t>(static_cast<uint32_t>(samples.size()));
  const std::filesystem::path tmp = path.string() + absl::StrFormat(".tmp%d", getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    const std::string h = header.Take();
    out.write(h.data(), static_cast<std::streamsize>(h.size()));
    for (const std::string& s : samples) {
      auto record = CompressRecord(s);
      if (!record.ok()) {
        out.close();
        std::filesystem::remove(tmp, ec);
        return record.status();
      }
      const uint64_t n = record->size();
      out.write(reinterpret_cast<const char*>(&n), sizeof(n));
      out.write(record->data(), static_cast<std::streamsize>(record->size()));
    }
    out.flush();
    if (!out) {
      std::filesystem::remove(tmp, ec);
      return absl::InternalError(absl::StrFormat("%s: write failed", tmp.string()));
    }
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    return absl::InternalError(absl::StrFormat("%s: rename failed", path.string()));
  }
  return absl::OkStatus();
}

absl::StatusOr<Shard> Shard::Open(const std::filesystem::path& path, uint64_t key) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrFormat("%s: cannot open", path.string()));
  auto bad = [&](std::string_view why) {
    return absl::DataLossError(absl::StrFormat("%s: %s", path.string(), why));
  };
  char magic[8];
  uint32_t version = 0, count = 0;
  uint64_t file_key = 0;
  in.read(magic, 8);
  in.read(reinterpret_cast<char*>(&version), 4);
  in.read(reinterpret_cast<char*>(&file_key), 8);
  in.read(reinterpret_cast<char*>(&count), 4);
  if (!in || std::memcmp(magic, kMagic, 8) != 0) return bad("not a sample shard");
  if (version != kSampleCacheVersion) return bad(absl::StrFormat("version %d, want %d", version, kSampleCacheVersion));
  if (file_key != key) return bad("cache key differs");
  Shard shard;
  shard.path_ = path;
  const uint64_t file_size = std::filesystem::file_size(path);
  uint64_t at = 24;
  for (uint32_t i = 0; i < count; ++i) {
    uint64_t n = 0;
    in.seekg(static_cast<std::streamoff>(at));
    in.read(reinterpret_cast<char*>(&n), 8);
    if (!in || at + 8 + n > file_size) return bad("truncated");
    shard.offsets_.emplace_back(at + 8, n);
    at += 8 + n;
  }
  if (at != file_size) return bad("trailing bytes");
  shard.bytes_ = file_size;
  return shard;
}

absl::StatusOr<std::string> Shard::ReadRecord(size_t index) const {
  if (index >= offsets_.size()) return absl::OutOfRangeError("sample index out of range");
  std::ifstream in(path_, std::ios::binary);
  std::string bytes(offsets_[index].second, '\0');
  in.seekg(static_cast<std::streamoff>(offsets_[index].first));
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!in) return absl::DataLossError(absl::StrFormat("%s: short read", path_.string()));
  return bytes;
}

absl::StatusOr<TrainingSample> Shard::Read(size_t index) const {
  auto record = ReadRecord(index);
  if (!record.ok()) return record.status();
  Reader r(*record);
  const auto id_size = r.Get<uint32_t>();
  if (!r.ok() || record->size() < 12 + static_cast<size_t>(id_size)) {
    return absl::DataLossError(absl::StrFormat("%s sample %d: bad record", path_.string(), index));
  }
  uint64_t raw_size = 0;
  std::memcpy(&raw_size, record->data() + 4 + id_size, 8);
  const size_t packed_at = 12 + id_size;
  if (raw_size > (uint64_t{1} << 34)) {
    return absl::DataLossError(absl::StrFormat("%s sample %d: bad size", path_.string(), index));
  }
  std::string raw(raw_size, '\0');
  uLongf out_size = static_cast<uLongf>(raw_size);
  if (uncompress(reinterpret_cast<Bytef*>(raw.data()), &out_size,
                 reinterpret_cast<const Bytef*>(record->data() + packed_at),
                 static_cast<uLong>(record->size() - packed_at)) != Z_OK ||
      out_size != raw_size) {
    return absl::DataLossError(
        absl::StrFormat("%s sample %d: corrupt compressed data", path_.string(), index));
  }
  auto s = ParseSample(raw);
  if (!s.ok()) {
    return absl::DataLossError(
        absl::StrFormat("%s sample %d: %s", path_.string(), index, s.status().message()));
  }
  return s;
}

absl::StatusOr<std::string> Shard::WindowId(size_t index) const {
  auto record = ReadRecord(index);
  if (!record.ok()) return record.status();
  Reader r(*record);
  const auto id_size = r.Get<uint32_t>();
  if (!r.ok() || record->size() < 4 + static_cast<size_t>(id_size)) {
    return absl::DataLossError(absl::StrFormat("%s: bad window id", path_.string()));
  }
  return record->substr(4, id_size);
}

}  // namespace lanercnn::train
