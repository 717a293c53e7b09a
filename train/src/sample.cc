#include "lanercnn/train/sample.h"

#include <algorithm>
#include <cmath>

#include "lanercnn/scenes/selection.h"
#include "epoch_order.h"

namespace lanercnn::train {
namespace {

double PresentDistance(const input::Window& w, int32_t a, int32_t b) {
  const input::GridState& p = w.present(w.tracks[a]);
  const input::GridState& q = w.present(w.tracks[b]);
  return std::hypot(p.x - q.x, p.y - q.y);
}

}  // namespace

input::Window TruncateHistories(const input::Window& window, const SampleOptions& options) {
  input::Window out = window;
  const HistoryTruncation& t = options.truncation;
  const int past = window.past_steps;
  const int min_steps = std::clamp(t.min_steps, 1, std::max(past - 1, 1));
  if (t.probability <= 0.0 || past <= min_steps) return out;
  const uint64_t basis = scenes::StableHash(window.id, scenes::StableHash("truncation", options.seed + 1));
  for (input::WindowTrack& track : out.tracks) {
    // FNV's high bits barely move between ids that differ in the last byte:
    // the draws come from a mixed copy.
    const uint64_t h = scenes::StableHash(track.id, basis);
    const double u = static_cast<double>(MixSeeds(h, 1) >> 11) * 0x1.0p-53;
    if (u >= t.probability) continue;
    const uint64_t h2 = MixSeeds(h, 2);
    const int keep = min_steps + static_cast<int>(h2 % static_cast<uint64_t>(past - min_steps));
    for (int i = 0; i < past - keep; ++i) track.steps[i] = input::GridState{};
  }
  return out;
}

ActorSelection SelectActors(const input::Window& window, const SampleOptions& options) {
  ActorSelection out;
  std::vector<int32_t> targets(window.target_indices.begin(), window.target_indices.end());
  if (options.max_supervised_actors > 0 &&
      static_cast<int>(targets.size()) > options.max_supervised_actors) {
    const uint64_t h = scenes::WindowSampleRank(window.id, options.seed);
    const int32_t pivot = targets[h % targets.size()];
    std::stable_sort(targets.begin(), targets.end(), [&](int32_t a, int32_t b) {
      return PresentDistance(window, a, pivot) < PresentDistance(window, b, pivot);
    });
    targets.resize(options.max_supervised_actors);
  }
  std::sort(targets.begin(), targets.end());
  out.supervised = targets;
  for (int32_t t = 0; t < static_cast<int32_t>(window.tracks.size()); ++t) {
    bool keep = options.context_radius_m <= 0.0 ||
                std::binary_search(targets.begin(), targets.end(), t);
    for (size_t i = 0; !keep && i < targets.size(); ++i) {
      keep = PresentDistance(window, t, targets[i]) <= options.context_radius_m;
    }
    if (keep) out.context.push_back(t);
  }
  return out;
}

mapdb::Box2 SampleRegion(const input::Window& window, const SampleOptions& options,
                         const model::ModelConfig& config) {
  const input::Window truncated = TruncateHistories(window, options);
  const ActorSelection s = SelectActors(truncated, options);
  return model::SceneRegion(truncated, s.context, config);
}

absl::StatusOr<TrainingSample> BuildSample(const mapdb::RegionGraph& region,
                                           const input::Window& window,
                                           const model::ModelConfig& config,
                                           const SampleOptions& options) {
  const input::Window truncated = TruncateHistories(window, options);
  const ActorSelection selection = SelectActors(truncated, options);
  auto input = model::EncodeScene(region, truncated, selection.context, config);
  if (!input.ok()) return input.status();
  TrainingSample sample;
  sample.window = truncated;
  sample.input = *std::move(input);
  sample.stats.tracks = static_cast<int32_t>(window.tracks.size());
  sample.stats.context = static_cast<int32_t>(selection.context.size());
  sample.stats.encoded = static_cast<int32_t>(sample.input.actors.size());
  sample.stats.candidates = static_cast<int32_t>(selection.supervised.size());
  std::vector<int32_t> actor_of_track(window.tracks.size(), -1);
  for (size_t a = 0; a < sample.input.actors.size(); ++a) {
    actor_of_track[sample.input.actors[a].track_index] = static_cast<int32_t>(a);
  }
  for (int32_t t : selection.supervised) {
    const int32_t a = actor_of_track[t];
    if (a < 0) {
      ++sample.stats.unlabelled;
      continue;
    }
    auto label = MakeActorLabel(sample.input, truncated, a, options.labels);
    if (!label.ok()) {
      ++sample.stats.unlabelled;
      continue;
    }
    sample.labels.push_back(*std::move(label));
  }
  return sample;
}

}  // namespace lanercnn::train
