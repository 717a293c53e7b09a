#include "lanercnn/input/actor_type.h"

namespace lanercnn::input {

std::string_view ActorTypeName(ActorType t) {
  switch (t) {
    case ActorType::kVehicle: return "vehicle";
    case ActorType::kPedestrian: return "pedestrian";
    case ActorType::kCyclist: return "cyclist";
    case ActorType::kMotorcyclist: return "motorcyclist";
    case ActorType::kBus: return "bus";
    case ActorType::kTruck: return "truck";
    case ActorType::kUnknown: break;
  }
  return "unknown";
}

bool IsVehicleType(ActorType t) {
  return t == ActorType::kVehicle || t == ActorType::kBus || t == ActorType::kTruck;
}

}  // namespace lanercnn::input
