// The trainer's map store: makes sure a recording's map is in it, ingesting
// the map file on demand (and again when the file's SHA-256 changed), the
// same rule lanercnn-eval follows, so a fresh store fills itself.
#ifndef LANERCNN_TRAIN_MAPS_H_
#define LANERCNN_TRAIN_MAPS_H_

#include "absl/status/status.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/scenes/dataset.h"

namespace lanercnn::train {

// FailedPrecondition when the recording names no map file.
absl::Status EnsureMap(mapdb::MapStore& store, const scenes::Recording& recording);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_MAPS_H_
