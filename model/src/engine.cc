#include "lanercnn/model/engine.h"

#include <chrono>
#include <numeric>

namespace lanercnn::model {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t) {
  return 1e3 * std::chrono::duration<double>(Clock::now() - t).count();
}

}  // namespace

Engine::Engine(NetworkWeights weights) : weights_(std::move(weights)) {}

absl::StatusOr<Engine> Engine::Load(const std::string& path) {
  auto weights = NetworkWeights::Load(path);
  if (!weights.ok()) return weights.status();
  return Engine(*std::move(weights));
}

absl::StatusOr<ScenePrediction> Engine::Predict(const input::Window& window,
                                                const mapdb::RegionGraph& region,
                                                std::span<const int32_t> targets,
                                                const PredictOptions& options) const {
  ScenePrediction out;
  out.map_id = region.map_id();
  out.map_version = region.map_version();
  std::vector<int32_t> context(window.tracks.size());
  std::iota(context.begin(), context.end(), 0);
  EncodeTimings encode_timings;
  auto input = EncodeScene(region, window, context, config(), &encode_timings);
  if (!input.ok()) return input.status();
  out.timings.laneroi_ms = encode_timings.laneroi_ms;
  out.timings.features_ms = encode_timings.features_ms;
  out.context_actors = static_cast<int32_t>(input->actors.size());
  out.roi_nodes = input->num_nodes();
  out.global_nodes = static_cast<int32_t>(input->global_nodes.size());

  auto t = Clock::now();
  auto network = NetworkForward(weights_, *input);
  if (!network.ok()) return network.status();
  out.timings.network_ms = MsSince(t);

  t = Clock::now();
  const int modes = options.num_modes > 0 ? options.num_modes : config().num_modes;
  auto decoded = Decode(weights_, *input, *network, window, targets, modes);
  if (!decoded.ok()) return decoded.status();
  out.actors = *std::move(decoded);
  out.timings.decode_ms = MsSince(t);
  return out;
}

absl::StatusOr<ScenePrediction> Engine::Predict(const input::Window& window,
                                                mapdb::RegionSource& regions,
                                                std::span<const int32_t> targets,
                                                const PredictOptions& options) const {
  std::vector<int32_t> context(window.tracks.size());
  std::iota(context.begin(), context.end(), 0);
  const auto t = Clock::now();
  auto region = regions.LoadRegion(window.map_id, SceneRegion(window, context, config()));
  if (!region.ok()) return region.status();
  const double region_ms = MsSince(t);
  auto out = Predict(window, **region, targets, options);
  if (out.ok()) out->timings.region_ms = region_ms;
  return out;
}

}  // namespace lanercnn::model
