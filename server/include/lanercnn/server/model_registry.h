// ModelRegistry: the model being served, and its replacement.
//
// The serving model is an immutable LoadedModel behind an atomic shared_ptr:
// a request takes the pointer once and finishes on that model whatever
// happens meanwhile; a reload loads the new weights, warms them up with one
// forward pass on a built-in synthetic scene (Warmup), and only then swaps
// the pointer. When loading or warm-up fails the old model keeps serving.
//
// Where models come from:
//  * a model repository (numbered version directories 1/, 2/, ... each
//    holding one *.safetensors file): the highest version at start, any
//    version by Reload(version);
//  * or a single weights file, served as version 1; Reload() (or
//    Reload(1)) reloads that file, e.g. after it was replaced in place.
#ifndef LANERCNN_SERVER_MODEL_REGISTRY_H_
#define LANERCNN_SERVER_MODEL_REGISTRY_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/model/engine.h"
#include "lanercnn/server/errors.h"
#include "lanercnn/v1/admin.pb.h"
#include "lanercnn/v1/forecaster.pb.h"

namespace lanercnn::server {

struct LoadedModel {
  model::Engine engine;
  v1::ModelInfo info;
  std::string path;
};
using ModelPtr = std::shared_ptr<const LoadedModel>;

// One forward pass on a synthetic two-lane road with three actors.
absl::Status Warmup(const model::Engine& engine);

class ModelRegistry {
 public:
  struct Options {
    std::string weights;     // Used when repository is empty.
    std::string repository;  // Numbered version directories.
  };
  explicit ModelRegistry(Options options);

  // Loads and warms the first model (the highest repository version, or the
  // weights file). The message says what is missing and how to fix it.
  absl::Status LoadInitial();

  // The model serving now; null before LoadInitial succeeded.
  ModelPtr Current() const { return current_.load(); }

  struct ReloadOutcome {
    RpcError error;  // OK on success.
    v1::ReloadModelResponse response;
  };
  // Loads `version` (unset: the highest / the weights file), warms it up and
  // swaps it in. ABORTED when another reload runs.
  ReloadOutcome Reload(std::optional<int64_t> version);

  std::string last_reload_result() const;
  bool reloading() const { return reloading_.load(); }

 private:
  // The weights path of `version` (unset: highest) or NOT_FOUND.
  absl::StatusOr<std::pair<int64_t, std::string>> Resolve(std::optional<int64_t> version) const;
  absl::StatusOr<ModelPtr> LoadAndWarm(int64_t version, const std::string& path, double* load_s,
                                       double* warm_s) const;

  Options options_;
  std::atomic<ModelPtr> current_;
  std::atomic<bool> reloading_{false};
  mutable std::mutex result_mutex_;
  std::string last_reload_result_;
};

// Model metadata for a loaded engine (name, version, sha256, times, shape).
v1::ModelInfo DescribeModel(const model::Engine& engine, int64_t version,
                            const std::string& weights_sha256);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_MODEL_REGISTRY_H_
