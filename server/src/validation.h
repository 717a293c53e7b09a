// Request validation: the rules of forecaster.proto checked before any work.
//
// ValidatePredictRequest checks everything that needs no map: limits first
// (RESOURCE_EXHAUSTED with a QuotaFailure naming the ServerLimits field and a
// BadRequest naming the request field), then every field rule, collecting
// every violation (INVALID_ARGUMENT + BadRequest; field paths from the
// request root, descriptions starting with the actor id). CheckMapDistance
// adds the one rule that needs the map: no state far outside its bounds.
// ValidateBatchLimits bounds a whole PredictBatch (item count and actors
// over all items) before any item is looked at; each item is then checked
// by ValidatePredictRequest like a single Predict.
#ifndef LANERCNN_SERVER_SRC_VALIDATION_H_
#define LANERCNN_SERVER_SRC_VALIDATION_H_

// No road user moves faster (highD's fastest cars are near 70 m/s): a state
// velocity above this is a unit or encoding error, and honouring it would
// pull a whole map into one LaneRoI.
inline constexpr double kMaxRoadUserSpeedMps = 100.0;

// The widest map region one actor's history may ask for: its positions over
// the history plus the forecast horizon at kMaxRoadUserSpeedMps, with room to
// spare. Histories whose positions imply more (e.g. metres apart within
// microseconds) are refused by the predictor, naming the actor.
inline constexpr double kMaxActorRegionSideM = 1500.0;

#include <string>
#include <string_view>

#include "lanercnn/mapdb/region_graph.h"
#include "config.h"
#include "errors.h"
#include "lanercnn/v1/forecaster.pb.h"

namespace lanercnn::server {

// OK, or RESOURCE_EXHAUSTED naming max_batch_items or max_batch_actors (field
// "requests").
RpcError ValidateBatchLimits(const v1::PredictBatchRequest& batch, const ServerLimits& limits);

// OK (code OK) or the error to return. `max_modes` is the model's largest K.
RpcError ValidatePredictRequest(const v1::PredictRequest& request, const ServerLimits& limits,
                                int max_modes);

// INVALID_ARGUMENT naming each forecast_actor_types[i] of `request` that
// `policy` does not forecast (by the network or kinematically) or that repeats
// an earlier entry: a request may narrow the policy, not widen it.
RpcError ValidateRequestedActorTypes(const v1::PredictRequest& request,
                                     const ForecastPolicy& policy);

// INVALID_ARGUMENT naming every state farther than `max_distance` metres
// outside `bounds` (the map's bounding box).
RpcError CheckMapDistance(const v1::PredictRequest& request, const mapdb::Box2& bounds,
                          double max_distance);

// request_id rule: at most 128 printable ASCII characters.
bool IsValidRequestId(std::string_view id);
// 1 to 64 bytes of valid UTF-8.
bool IsValidActorId(std::string_view id);

// The actor as descriptions name it: "actor 'veh-17'" (or "actor #3" when
// the id is unusable).
std::string ActorLabel(const v1::Actor& actor, int index);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_VALIDATION_H_
