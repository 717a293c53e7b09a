// ActorType: the kind of road actor, as every module names it — the recorded
// data's readers, the model's features and its forecast policy, the server's
// requests. The values are stable (they are written into the trainer's sample
// cache and compared across versions).
#ifndef LANERCNN_INPUT_ACTOR_TYPE_H_
#define LANERCNN_INPUT_ACTOR_TYPE_H_

#include <string_view>

namespace lanercnn::input {

enum class ActorType : int {
  kUnknown = 0,
  kVehicle = 1,  // Cars and vans.
  kPedestrian = 2,
  kCyclist = 3,
  kMotorcyclist = 4,
  kBus = 5,
  kTruck = 6,
};
std::string_view ActorTypeName(ActorType t);  // "vehicle", "pedestrian", ...
// Vehicles, buses and trucks: the types the model forecasts by default.
bool IsVehicleType(ActorType t);

}  // namespace lanercnn::input

#endif  // LANERCNN_INPUT_ACTOR_TYPE_H_
