#include "lanercnn/eval/lanercnn_predictor.h"

#include "absl/strings/str_format.h"

namespace lanercnn::eval {

LaneRcnnPredictor::LaneRcnnPredictor(model::Engine engine, std::string name)
    : engine_(std::move(engine)), name_(std::move(name)) {}

absl::StatusOr<std::vector<MultiModalPrediction>> LaneRcnnPredictor::Predict(
    const input::Window& window, const PredictionContext& context) {
  if (context.regions == nullptr) {
    return absl::FailedPreconditionError("lanercnn needs a source of map regions");
  }
  // A shorter past than the model's is fine: its oldest steps count as unobserved.
  if (window.future_steps != engine_.config().future_steps || window.past_steps < 1) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "window %s has %d past / %d future steps; the model needs >= 1 past and %d future",
        window.id, window.past_steps, window.future_steps, engine_.config().future_steps));
  }
  const std::vector<int32_t> targets(window.target_indices.begin(), window.target_indices.end());
  model::PredictOptions options;
  options.num_modes = context.num_modes;
  auto scene = engine_.Predict(window, *context.regions, targets, options);
  if (!scene.ok()) {
    return absl::Status(scene.status().code(),
                        absl::StrFormat("window %s: %s", window.id, scene.status().message()));
  }
  ++stats_.windows;
  const model::StageTimings& t = scene->timings;
  stats_.total.region_ms += t.region_ms;
  stats_.total.laneroi_ms += t.laneroi_ms;
  stats_.total.features_ms += t.features_ms;
  stats_.total.network_ms += t.network_ms;
  stats_.total.decode_ms += t.decode_ms;
  std::vector<MultiModalPrediction> out;
  for (const model::ActorForecast& actor : scene->actors) {
    ++stats_.targets;
    if (!actor.status.ok()) ++stats_.fallback_targets;
    if (actor.modes.empty()) {
      return absl::InternalError(absl::StrFormat("window %s: actor %s has no forecast: %s",
                                                 window.id, window.tracks[actor.track_index].id,
                                                 actor.status.message()));
    }
    MultiModalPrediction p;
    for (const model::ModeForecast& m : actor.modes) {
      Trajectory traj;
      for (const model::Vec2& q : m.positions) traj.push_back({q.x(), q.y()});
      p.modes.push_back(std::move(traj));
      p.probabilities.push_back(m.probability);
      if (actor.status.ok()) {
        p.stages.push_back({{m.goal_anchor.x(), m.goal_anchor.y()},
                            {m.goal.x(), m.goal.y()},
                            {m.proposal_end.x(), m.proposal_end.y()}});
      }
    }
    out.push_back(std::move(p));
  }
  return out;
}

absl::StatusOr<std::unique_ptr<LaneRcnnPredictor>> MakeLaneRcnnPredictor(
    const std::string& weights_path) {
  auto engine = model::Engine::Load(weights_path);
  if (!engine.ok()) return engine.status();
  return std::make_unique<LaneRcnnPredictor>(*std::move(engine));
}

std::unique_ptr<LaneRcnnPredictor> MakeRandomLaneRcnnPredictor(uint32_t seed) {
  return std::make_unique<LaneRcnnPredictor>(
      model::Engine(model::NetworkWeights::Random(model::ModelConfig{}, seed)),
      "lanercnn_random");
}

}  // namespace lanercnn::eval
