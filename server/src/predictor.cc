#include "predictor.h"

#include <atomic>
#include <cmath>
#include <random>
#include <span>

#include "absl/strings/str_format.h"
#include "lanercnn/model/decode.h"
#include "lanercnn/model/kinematics.h"
#include "lanercnn/model/scene_input.h"
#include "scene_request.h"
#include "validation.h"

namespace lanercnn::server {
namespace {

using Clock = std::chrono::steady_clock;

int64_t MicrosBetween(SteadyTime a, SteadyTime b) {
  return std::chrono::duration_cast<std::chrono::microseconds>(b - a).count();
}
int64_t Micros(double ms) { return static_cast<int64_t>(std::llround(ms * 1e3)); }

// Checks the deadline and cancellation before `stage`. The deadline comes
// first: gRPC also marks a call cancelled when its deadline passes, and the
// caller should hear DEADLINE_EXCEEDED then, not CANCELLED.
RpcError Check(const PredictContext& ctx, const char* stage, const char* before) {
  if (Clock::now() >= ctx.deadline) return DeadlineExceeded(stage, before);
  if (ctx.cancelled && ctx.cancelled()) {
    return ctx.cancelled_error ? ctx.cancelled_error() : Cancelled();
  }
  return RpcError{};
}

bool AllFinite(const model::ModeForecast& m) {
  if (!std::isfinite(m.probability)) return false;
  for (const auto& p : m.positions) {
    if (!std::isfinite(p.x()) || !std::isfinite(p.y())) return false;
  }
  return true;
}

}  // namespace

std::string GenerateRequestId() {
  static std::atomic<uint64_t> counter{0};
  thread_local std::mt19937_64 rng(std::random_device{}());
  const uint64_t v = rng() ^ (counter.fetch_add(1) * 0x9e3779b97f4a7c15ULL);
  return absl::StrFormat("req-%016x", v);
}

Predictor::Predictor(const ServerConfig& config, MapCatalog& catalog, RegionCache& regions,
                     ModelRegistry& models)
    : config_(config), catalog_(catalog), regions_(regions), models_(models) {}

SteadyTime Predictor::Deadline(const v1::PredictRequest& request, SteadyTime received,
                               SteadyTime rpc_deadline) {
  SteadyTime d = rpc_deadline;
  if (request.has_timeout_ms() && request.timeout_ms() > 0) {
    d = std::min(d, received + std::chrono::milliseconds(request.timeout_ms()));
  }
  return d;
}

namespace {

// Each actor's own region (its positions, and its speed over the horizon)
// must be one a road user can need; the first that is not is named.
RpcError CheckActorRegions(const v1::PredictRequest& request, const SceneRequest& scene,
                           const model::ModelConfig& mc) {
  for (size_t t = 0; t < scene.window.tracks.size(); ++t) {
    const int32_t track = static_cast<int32_t>(t);
    const mapdb::Box2 b = model::SceneRegion(scene.window, std::span<const int32_t>(&track, 1), mc);
    const double width = b.max_x - b.min_x, height = b.max_y - b.min_y;
    if (width <= kMaxActorRegionSideM && height <= kMaxActorRegionSideM) continue;
    const int actor = scene.actor_of_track[t];
    return InvalidField(
        absl::StrFormat("actors[%d].states", actor),
        absl::StrFormat("%s: its states imply a map region of %.6g x %.6g m, more than the "
                        "%g m any road user covers in the history and forecast horizon (positions "
                        "far apart within a short time, or wrong units?)",
                        ActorLabel(request.actors(actor), actor), width, height,
                        kMaxActorRegionSideM));
  }
  return RpcError{};
}

}  // namespace

std::string Predictor::ModelLabelOf(const v1::PredictRequest& request) const {
  if (!request.model_label().empty() || request.model_version() != 0) return request.model_label();
  const MapModelRule* rule = MatchMapModel(config_.map_models, request.map_id());
  return rule != nullptr ? rule->label : "";
}

RpcError Predictor::Validate(const v1::PredictRequest& request) const {
  ModelPtr model;
  if (!models_.Select(request.model_version(), ModelLabelOf(request), model).ok()) {
    model = models_.Current();
  }
  const int max_modes = model ? model->engine.config().num_modes : 6;
  RpcError e = ValidatePredictRequest(request, config_.limits, max_modes);
  if (!e.ok()) return e;
  return ValidateRequestedActorTypes(request, config_.forecast_policy);
}

RpcError Predictor::Run(const v1::PredictRequest& request, const PredictContext& ctx,
                        v1::PredictResponse& response, PredictTrace& trace) const {
  const SteadyTime started = Clock::now();
  v1::StageTimings& timings = *response.mutable_timings();
  timings.set_validation_us(ctx.validation_us);
  timings.set_queue_us(std::max<int64_t>(0, MicrosBetween(ctx.enqueued, started)));
  response.set_request_id(ctx.request_id);

  trace.stage = "queue";
  if (RpcError e = Check(ctx, "queue", "the request left the queue"); !e.ok()) return e;
  trace.stage = "model";
  // A request that pins no model gets the one its map's rule names.
  const std::string label = ModelLabelOf(request);
  ModelPtr model;
  if (RpcError e = models_.Select(request.model_version(), label, model); !e.ok()) return e;
  response.set_model_label(label);
  const model::ModelConfig& mc = model->engine.config();

  // Map.
  trace.stage = "map";
  // Resolved once: the region below is read at this version (any held one).
  const std::optional<int64_t> pinned =
      request.has_map_version() ? std::optional<int64_t>(request.map_version()) : std::nullopt;
  auto meta = catalog_.Get(request.map_id(), pinned);
  if (!meta.ok()) return catalog_.LookupError(meta.status(), request.map_id(), pinned);
  if (RpcError e = CheckMapDistance(request, meta->bounds, config_.limits.max_distance_from_map);
      !e.ok()) {
    return e;
  }

  // Scene.
  trace.stage = "scene";
  GridSpec grid;
  grid.past_steps = mc.past_steps;
  grid.future_steps = mc.future_steps;
  grid.dt = mc.dt;
  grid.history_seconds = mc.past_steps * mc.dt;
  SceneRequest scene = BuildSceneRequest(request, config_.forecast_policy, grid);
  response.set_reference_time_us(scene.reference_time_us);
  response.set_map_id(request.map_id());
  response.set_map_version(meta->version);
  *response.mutable_model() = model->info;
  int num_modes = request.num_modes() > 0 ? request.num_modes() : config_.limits.default_num_modes;
  num_modes = std::min(num_modes, mc.num_modes);

  // Reasons per request actor; forecasts per request actor.
  std::vector<const SkipDecision*> skip_of(request.actors_size(), nullptr);
  for (const SkipDecision& s : scene.skipped) skip_of[s.actor] = &s;
  std::vector<SkipDecision> late_skips;  // Decided on the map or by the engine.
  std::vector<const model::ActorForecast*> forecast_of(request.actors_size(), nullptr);

  model::ScenePrediction prediction;
  if (!scene.targets.empty()) {
    trace.stage = "region_load";
    if (RpcError e = Check(ctx, "region_load", "loading the map region"); !e.ok()) return e;
    std::vector<int32_t> all(scene.window.tracks.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int32_t>(i);
    if (RpcError e = CheckActorRegions(request, scene, mc); !e.ok()) return e;
    const mapdb::Box2 box = model::SceneRegion(scene.window, all, mc);
    const SteadyTime t0 = Clock::now();
    auto region = regions_.Get(request.map_id(), meta->version, box);
    if (!region.ok()) {
      if (absl::IsNotFound(region.status())) return MapNotFound(request.map_id());
      return FromAbsl(region.status());
    }
    timings.set_region_load_us(MicrosBetween(t0, Clock::now()));
    trace.region_cache_hit = region->hit;
    const mapdb::RegionGraph& graph = *region->region;
    if (graph.map_version() != meta->version) {
      if (request.has_map_version()) {
        return catalog_.VersionUnavailable(request.map_id(), request.map_version());  // Pruned.
      }
      response.set_map_version(graph.map_version());  // Re-ingested meanwhile: the newer one.
    }

    // Off the map: no lane near the present position.
    std::vector<int32_t> targets;
    for (int32_t track : scene.targets) {
      const input::GridState& now = scene.window.present(scene.window.tracks[track]);
      const mapdb::Point2 p{now.x, now.y};
      const std::vector<int32_t> near = graph.Nearest(p, 1);
      const double d = near.empty() ? INFINITY : graph.DistanceTo(near[0], p);
      if (d > config_.forecast_policy.max_lane_distance) {
        late_skips.push_back({scene.actor_of_track[track], v1::FORECAST_SKIP_REASON_OFF_MAP,
                              near.empty()
                                  ? absl::StrFormat("no lane within %.6g m",
                                                    config_.forecast_policy.max_lane_distance)
                                  : absl::StrFormat("nearest lane is %.6g m away, more than %.6g m",
                                                    d, config_.forecast_policy.max_lane_distance)});
      } else {
        targets.push_back(track);
      }
    }

    if (!targets.empty()) {
      trace.stage = "network";
      if (RpcError e = Check(ctx, "network", "running the model"); !e.ok()) return e;
      model::PredictOptions options;
      options.num_modes = num_modes;
      auto out = model->engine.Predict(scene.window, graph, targets, options);
      if (!out.ok()) {
        return Internal(absl::StrFormat("engine failed: %s", out.status().message()));
      }
      prediction = *std::move(out);
      timings.set_lane_roi_us(Micros(prediction.timings.laneroi_ms));
      timings.set_features_us(Micros(prediction.timings.features_ms));
      timings.set_network_us(Micros(prediction.timings.network_ms));
      timings.set_decode_us(Micros(prediction.timings.decode_ms));
      trace.context_actors = prediction.context_actors;
      trace.roi_nodes = prediction.roi_nodes;
      for (const model::ActorForecast& f : prediction.actors) {
        const int actor = scene.actor_of_track[f.track_index];
        if (!f.status.ok()) {
          late_skips.push_back({actor, v1::FORECAST_SKIP_REASON_NO_LANE_ROI,
                                absl::StrFormat("no LaneRoI: %s", f.status.message())});
        } else if (f.roi_nodes < config_.forecast_policy.min_lane_roi_segments) {
          late_skips.push_back(
              {actor, v1::FORECAST_SKIP_REASON_NO_LANE_ROI,
               absl::StrFormat(
                   "LaneRoI too small: %d segments, fewer than min_lane_roi_segments %d",
                   f.roi_nodes, config_.forecast_policy.min_lane_roi_segments)});
        } else if (static_cast<int>(f.modes.size()) < num_modes) {
          late_skips.push_back({actor, v1::FORECAST_SKIP_REASON_NO_LANE_ROI,
                                absl::StrFormat("LaneRoI too small: %d distinct goals for K = %d",
                                                f.modes.size(), num_modes)});
        } else {
          bool finite = true;
          for (const model::ModeForecast& m : f.modes) finite = finite && AllFinite(m);
          if (!finite) {
            late_skips.push_back({actor, v1::FORECAST_SKIP_REASON_INTERNAL_ERROR,
                                  "the network produced non-finite values"});
          } else {
            forecast_of[actor] = &f;
          }
        }
      }
    }
    trace.stage = "response";
    if (RpcError e = Check(ctx, "response", "the response was ready"); !e.ok()) return e;
  }
  // Road users off the lane graph: their kinematic forecaster, no map needed.
  std::vector<v1::ForecastMethod> method_of(request.actors_size(), v1::FORECAST_METHOD_LANERCNN);
  std::vector<model::ActorForecast> kinematic;
  kinematic.reserve(scene.kinematic_targets.size());  // forecast_of points into it.
  for (const KinematicTarget& k : scene.kinematic_targets) {
    const int actor = scene.actor_of_track[k.track];
    auto motion = model::EstimateMotion(scene.window.tracks[k.track], scene.window.past_steps,
                                        scene.window.dt);
    if (!motion.ok()) {
      late_skips.push_back({actor, v1::FORECAST_SKIP_REASON_INTERNAL_ERROR,
                            absl::StrFormat("no motion state: %s", motion.status().message())});
      continue;
    }
    const input::WindowTrack& track = scene.window.tracks[k.track];
    // (positions, probability) per mode, best first.
    std::vector<model::KinematicForecastMode> paths;
    if (k.method == v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL) {
      paths = model::MultiModalKinematicRollout(*motion,
                                                model::FittedKinematicModes().For(track.type),
                                                num_modes, mc.future_steps, mc.dt);
    } else {
      paths.push_back({k.method == v1::FORECAST_METHOD_CTRV
                           ? model::CtrvRollout(*motion, mc.future_steps, mc.dt)
                           : model::ConstantVelocityRollout(*motion, mc.future_steps, mc.dt),
                       1.0});
    }
    model::ActorForecast f;
    f.track_index = k.track;
    bool finite = !paths.empty();
    for (const model::KinematicForecastMode& path : paths) {
      model::ModeForecast mode;
      mode.probability = path.probability;
      for (const mapdb::Point2& p : path.positions) mode.positions.emplace_back(p.x, p.y);
      mode.headings = model::WaypointHeadings(scene.window.present(track), mode.positions);
      finite = finite && AllFinite(mode);
      f.modes.push_back(std::move(mode));
    }
    if (!finite) {
      late_skips.push_back({actor, v1::FORECAST_SKIP_REASON_INTERNAL_ERROR,
                            "the kinematic forecast has non-finite values"});
      continue;
    }
    kinematic.push_back(std::move(f));
    forecast_of[actor] = &kinematic.back();
    method_of[actor] = k.method;
  }
  for (const SkipDecision& s : late_skips) skip_of[s.actor] = &s;

  // Response, in request order.
  for (int i = 0; i < request.actors_size(); ++i) {
    const v1::Actor& actor = request.actors(i);
    if (const model::ActorForecast* f = forecast_of[i]; f != nullptr) {
      v1::ActorForecast* out = response.add_forecasts();
      out->set_actor_id(actor.id());
      out->set_actor_type(actor.type());
      out->set_method(method_of[i]);
      // The network's forecasts have at least num_modes modes, the
      // multi-modal kinematic ones min(num_modes, 6), the others one.
      const int modes = std::min(num_modes, static_cast<int>(f->modes.size()));
      double total = 0.0;
      for (int m = 0; m < modes; ++m) total += f->modes[m].probability;
      for (int m = 0; m < modes; ++m) {
        const model::ModeForecast& mode = f->modes[m];
        v1::ForecastMode* pm = out->add_modes();
        pm->set_probability(total > 0 ? mode.probability / total : 1.0 / modes);
        // Headings are the decoder's (model::WaypointHeadings), kinematic modes' too.
        for (size_t k = 0; k < mode.positions.size(); ++k) {
          v1::Waypoint* w = pm->add_waypoints();
          w->set_t(std::round((k + 1) * mc.dt * 1e6) / 1e6);
          w->set_x(mode.positions[k].x());
          w->set_y(mode.positions[k].y());
          w->set_heading(mode.headings[k]);
        }
      }
      // Sorted by decreasing probability (the engine returns best first;
      // keep that order but make it exact after renormalisation).
      std::stable_sort(out->mutable_modes()->begin(), out->mutable_modes()->end(),
                       [](const v1::ForecastMode& a, const v1::ForecastMode& b) {
                         return a.probability() > b.probability();
                       });
      ++trace.forecasts;
    } else {
      const SkipDecision* s = skip_of[i];
      v1::SkippedActor* out = response.add_skipped_actors();
      out->set_actor_id(actor.id());
      if (s != nullptr) {
        out->set_reason(s->reason);
        out->set_message(s->message);
      } else {
        out->set_reason(v1::FORECAST_SKIP_REASON_INTERNAL_ERROR);
        out->set_message("actor was neither forecast nor skipped (server bug)");
      }
      ++trace.skipped;
    }
  }
  timings.set_total_us(MicrosBetween(ctx.received, Clock::now()));
  return RpcError{};
}

}  // namespace lanercnn::server
