// ModelRegistry: the model versions being served, and their replacement.
//
// The served set (one or more LoadedModels, by version, plus the labels that
// point at them) is immutable behind an atomic shared_ptr: a request takes
// one model once and finishes on it whatever happens meanwhile; a reload
// loads every version the policy selects, warms each up with one forward
// pass on a built-in synthetic scene (Warmup), and only then swaps the whole
// set. When loading or warm-up of any version fails the old set keeps
// serving.
//
// Where models come from:
//  * a model repository (numbered version directories 1/, 2/, ... each
//    holding one *.safetensors file): the versions the ModelVersionPolicy
//    selects (default: the highest one), any version by Reload(version);
//  * or a single weights file, served as version 1; Reload() (or
//    Reload(1)) reloads that file, e.g. after it was replaced in place.
// The default model (requests that pin none) is the version labelled
// "stable" when that label exists, else the highest served version. Every
// label must point at a served version, at start and after each reload.
#ifndef LANERCNN_SERVER_SRC_MODEL_REGISTRY_H_
#define LANERCNN_SERVER_SRC_MODEL_REGISTRY_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "lanercnn/model/engine.h"
#include "config.h"
#include "errors.h"
#include "lanercnn/v1/admin.pb.h"
#include "lanercnn/v1/forecaster.pb.h"

namespace lanercnn::server {

struct LoadedModel {
  model::Engine engine;
  v1::ModelInfo info;
  std::string path;
};
using ModelPtr = std::shared_ptr<const LoadedModel>;

// What is served at one moment: every version, and the labels.
struct ModelSet {
  std::map<int64_t, ModelPtr> versions;  // Non-empty once loaded.
  std::map<std::string, int64_t> labels;
  int64_t default_version = 0;

  ModelPtr Default() const;
  // The labels pointing at `version`, sorted.
  std::vector<std::string> LabelsOf(int64_t version) const;
};
using ModelSetPtr = std::shared_ptr<const ModelSet>;

// One forward pass on a synthetic two-lane road with three actors.
absl::Status Warmup(const model::Engine& engine);

class ModelRegistry {
 public:
  struct Options {
    std::string weights;     // Used when repository is empty.
    std::string repository;  // Numbered version directories.
    ModelVersionPolicy policy;
    std::map<std::string, int64_t> labels;  // Label -> version; "stable" is the default.
  };
  explicit ModelRegistry(Options options);

  // Loads and warms the first model (the highest repository version, or the
  // weights file). The message says what is missing and how to fix it.
  absl::Status LoadInitial();

  // The default model; null before LoadInitial succeeded.
  ModelPtr Current() const;
  // Everything served now; null before LoadInitial succeeded.
  ModelSetPtr Served() const { return current_.load(); }

  // The model a request asks for: `version` (0: not pinned) or `label`
  // (empty: not pinned); neither: the default. A version or label not served
  // is FAILED_PRECONDITION with ERROR_REASON_MODEL_VERSION_UNAVAILABLE; no
  // model loaded yet is UNAVAILABLE (warming up).
  RpcError Select(int64_t version, const std::string& label, ModelPtr& out) const;

  struct ReloadOutcome {
    RpcError error;  // OK on success.
    v1::ReloadModelResponse response;
  };
  // Loads the versions the policy selects (with `version` set: `latest: N`
  // takes the N highest up to `version`; `specific` requires `version` to be
  // listed), warms them up and swaps the set in. ABORTED when another reload
  // runs. The response's model / previous_model are the default models.
  ReloadOutcome Reload(std::optional<int64_t> version);

  std::string last_reload_result() const;
  bool reloading() const { return reloading_.load(); }

 private:
  // The (version, weights path) pairs to serve, or NOT_FOUND.
  absl::StatusOr<std::vector<std::pair<int64_t, std::string>>> Resolve(
      std::optional<int64_t> version) const;
  // The weights path of repository version `version`, or NOT_FOUND.
  absl::StatusOr<std::string> WeightsOf(int64_t version) const;
  // Loads and warms every version in `where`, checks the labels.
  absl::StatusOr<ModelSetPtr> LoadSet(const std::vector<std::pair<int64_t, std::string>>& where,
                                      double* load_s, double* warm_s, RpcError* error) const;
  absl::StatusOr<ModelPtr> LoadAndWarm(int64_t version, const std::string& path, double* load_s,
                                       double* warm_s) const;

  Options options_;
  std::atomic<ModelSetPtr> current_;
  std::atomic<bool> reloading_{false};
  mutable std::mutex result_mutex_;
  std::string last_reload_result_;
};

// Model metadata for a loaded engine (name, version, sha256, times, shape).
v1::ModelInfo DescribeModel(const model::Engine& engine, int64_t version,
                            const std::string& weights_sha256);

// The numeric entries of a weights file's "val_metrics" metadata (a JSON
// object; nested objects flattened as "outer.inner"); empty when absent or
// not JSON.
std::map<std::string, double> ParseValMetrics(const std::string& json);

// Repository versions present under `repository` (numbered directories >= 1),
// ascending.
std::vector<int64_t> ListRepositoryVersions(const std::string& repository);

// The versions `policy` selects from `present` (ascending), with `upto` (when
// set) as the highest to consider for `latest`. NOT_FOUND names what is
// missing.
absl::StatusOr<std::vector<int64_t>> SelectVersions(const ModelVersionPolicy& policy,
                                                    const std::vector<int64_t>& present,
                                                    std::optional<int64_t> upto);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_MODEL_REGISTRY_H_
