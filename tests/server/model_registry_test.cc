// ModelRegistry: a missing file is explained, a weights file is version 1,
// a repository serves its highest version, reload swaps, failures keep the
// old model, concurrent reloads are refused; the version policy (latest N,
// specific), labels and the default model, pinned selection and its errors,
// reload keeping the policy, the model card's val_metrics, and the shipped
// serving config (models/serving.json: both shipped models, the all-sources one by default).
#include "model_registry.h"

#include <filesystem>
#include <fstream>

#include "absl/strings/str_format.h"
#include "server/server_test_support.h"

namespace lanercnn::server {
namespace {

namespace fs = std::filesystem;

ModelRegistry::Options Opts(std::string weights, std::string repository) {
  ModelRegistry::Options o;
  o.weights = std::move(weights);
  o.repository = std::move(repository);
  return o;
}

TEST(ModelRegistry, AMissingWeightsFileSaysWhatToDo) {
  ModelRegistry r(Opts("/nonexistent/w.safetensors", ""));
  const absl::Status s = r.LoadInitial();
  EXPECT_TRUE(absl::IsNotFound(s));
  EXPECT_NE(s.message().find("/nonexistent/w.safetensors"), std::string::npos);
  EXPECT_NE(s.message().find("--weights"), std::string::npos);
  EXPECT_EQ(r.Current(), nullptr);
}

TEST(ModelRegistry, AWeightsFileIsVersionOne) {
  const auto dir = testing::MakeTempDir("registry_file");
  const std::string path = (dir / "w.safetensors").string();
  testing::WriteWeights(path);
  ModelRegistry r(Opts(path, ""));
  ASSERT_TRUE(r.LoadInitial().ok());
  const ModelPtr m = r.Current();
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->info.name(), "lanercnn");
  EXPECT_EQ(m->info.version(), 1);
  EXPECT_EQ(m->info.weights_sha256().size(), 64u);
  EXPECT_DOUBLE_EQ(m->info.history_seconds(), 2.0);
  EXPECT_DOUBLE_EQ(m->info.horizon_seconds(), 3.0);
  EXPECT_EQ(m->info.output_rate_hz(), 10);
  EXPECT_EQ(m->info.max_modes(), 6);

  // Replaced in place and reloaded.
  testing::WriteWeights(path, 99);
  auto out = r.Reload(std::nullopt);
  ASSERT_TRUE(out.error.ok()) << out.error.message;
  EXPECT_NE(out.response.model().weights_sha256(), out.response.previous_model().weights_sha256());
  EXPECT_NE(r.Current().get(), m.get());
  EXPECT_EQ(r.last_reload_result(), "OK");
  EXPECT_EQ(r.Reload(2).error.code, absl::StatusCode::kNotFound);
  EXPECT_EQ(r.Reload(0).error.code, absl::StatusCode::kInvalidArgument);
}

TEST(ModelRegistry, ARepositoryServesItsHighestVersionAndSurvivesBadOnes) {
  const auto dir = testing::MakeTempDir("registry_repo");
  for (int v : {1, 2}) {
    fs::create_directories(dir / std::to_string(v));
    testing::WriteWeights((dir / std::to_string(v) / "model.safetensors").string(), v);
  }
  fs::create_directories(dir / "notes");  // Not a version.
  ModelRegistry r(Opts("", dir.string()));
  ASSERT_TRUE(r.LoadInitial().ok());
  EXPECT_EQ(r.Current()->info.version(), 2);
  auto back = r.Reload(1);
  ASSERT_TRUE(back.error.ok());
  EXPECT_EQ(back.response.previous_model().version(), 2);
  EXPECT_EQ(r.Current()->info.version(), 1);

  fs::create_directories(dir / "3");
  {
    std::ofstream bad(dir / "3" / "model.safetensors", std::ios::binary);
    bad << "garbage";
  }
  auto broken = r.Reload(3);
  EXPECT_EQ(broken.error.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(broken.error.reason, v1::ERROR_REASON_MODEL_LOAD_FAILED);
  EXPECT_EQ(broken.error.metadata.at("version"), "3");
  EXPECT_EQ(r.Current()->info.version(), 1);
  EXPECT_NE(r.last_reload_result().find("FAILED_PRECONDITION"), std::string::npos);
  fs::create_directories(dir / "4");  // Empty version directory.
  EXPECT_EQ(r.Reload(4).error.code, absl::StatusCode::kNotFound);
  EXPECT_EQ(r.Reload(7).error.code, absl::StatusCode::kNotFound);
  EXPECT_FALSE(r.reloading());
}

TEST(ModelRegistry, WarmupRunsOnRandomWeights) {
  const model::Engine engine(model::NetworkWeights::Random(model::ModelConfig{}, 3));
  EXPECT_TRUE(Warmup(engine).ok());
}

TEST(ModelVersionPolicy, SelectsLatestNOrSpecificVersions) {
  const std::vector<int64_t> present = {1, 2, 3, 5};
  ModelVersionPolicy latest1;
  EXPECT_EQ(*SelectVersions(latest1, present, std::nullopt), std::vector<int64_t>({5}));
  EXPECT_EQ(*SelectVersions(latest1, present, 2), std::vector<int64_t>({2}));
  ModelVersionPolicy latest2{.latest = 2, .specific = {}};
  EXPECT_EQ(*SelectVersions(latest2, present, std::nullopt), std::vector<int64_t>({3, 5}));
  EXPECT_EQ(*SelectVersions(latest2, present, 3), std::vector<int64_t>({2, 3}));
  EXPECT_EQ(*SelectVersions(latest2, present, 1), std::vector<int64_t>({1}));
  ModelVersionPolicy latest9{.latest = 9, .specific = {}};
  EXPECT_EQ(*SelectVersions(latest9, present, std::nullopt), present);
  EXPECT_TRUE(absl::IsNotFound(SelectVersions(latest2, present, 4).status()));
  EXPECT_TRUE(absl::IsNotFound(SelectVersions(latest1, {}, std::nullopt).status()));

  ModelVersionPolicy specific{.latest = 1, .specific = {3, 1, 3}};
  EXPECT_EQ(*SelectVersions(specific, present, std::nullopt), std::vector<int64_t>({1, 3}));
  EXPECT_EQ(*SelectVersions(specific, present, 3), std::vector<int64_t>({1, 3}));
  const auto not_listed = SelectVersions(specific, present, 2);
  EXPECT_TRUE(absl::IsNotFound(not_listed.status()));
  EXPECT_NE(not_listed.status().message().find("specific"), std::string::npos);
  ModelVersionPolicy missing{.latest = 1, .specific = {4}};
  EXPECT_TRUE(absl::IsNotFound(SelectVersions(missing, present, std::nullopt).status()));
}

TEST(ModelVersionPolicy, ValMetricsAreTheNumericEntries) {
  const auto m = ParseValMetrics(R"({"min_ade": 1.5, "miss_rate": 0.25, "windows": 100,
                                     "by_type": {"vehicle": 1.25, "name": "x"}, "note": "hi"})");
  EXPECT_EQ(m.size(), 4u);
  EXPECT_DOUBLE_EQ(m.at("min_ade"), 1.5);
  EXPECT_DOUBLE_EQ(m.at("windows"), 100);
  EXPECT_DOUBLE_EQ(m.at("by_type.vehicle"), 1.25);
  // The trainer's per-source rows are two levels deep.
  const auto nested = ParseValMetrics(
      R"({"minFDE6": 0.9, "sources": {"highd": {"minFDE6": 1.5, "targets": 7}}})");
  EXPECT_EQ(nested.size(), 3u);
  EXPECT_DOUBLE_EQ(nested.at("sources.highd.minFDE6"), 1.5);
  EXPECT_TRUE(ParseValMetrics("not json").empty());
  EXPECT_TRUE(ParseValMetrics("[1, 2]").empty());
}

TEST(ModelRegistry, ServesSeveralVersionsWithLabelsAndADefault) {
  const fs::path dir = testing::MakeRepository("registry_side_by_side", 3);
  ModelRegistry::Options o;
  o.repository = dir.string();
  o.policy.latest = 2;
  o.labels = {{"stable", 2}, {"canary", 3}};
  ModelRegistry r(o);
  ASSERT_TRUE(r.LoadInitial().ok());
  const ModelSetPtr set = r.Served();
  ASSERT_NE(set, nullptr);
  ASSERT_EQ(set->versions.size(), 2u);
  EXPECT_TRUE(set->versions.contains(2));
  EXPECT_TRUE(set->versions.contains(3));
  // The default follows "stable", not the highest version.
  EXPECT_EQ(set->default_version, 2);
  EXPECT_EQ(r.Current()->info.version(), 2);
  EXPECT_EQ(set->LabelsOf(3), std::vector<std::string>({"canary"}));
  EXPECT_DOUBLE_EQ(set->versions.at(3)->info.val_metrics().at("min_ade"), 3.5);
  // Two different engines.
  EXPECT_NE(set->versions.at(2)->info.weights_sha256(), set->versions.at(3)->info.weights_sha256());

  ModelPtr m;
  ASSERT_TRUE(r.Select(0, "", m).ok());
  EXPECT_EQ(m->info.version(), 2);
  ASSERT_TRUE(r.Select(3, "", m).ok());
  EXPECT_EQ(m->info.version(), 3);
  ASSERT_TRUE(r.Select(0, "canary", m).ok());
  EXPECT_EQ(m->info.version(), 3);
  const RpcError v1_err = r.Select(1, "", m);
  EXPECT_EQ(v1_err.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(v1_err.reason, v1::ERROR_REASON_MODEL_VERSION_UNAVAILABLE);
  EXPECT_EQ(v1_err.metadata.at("requested_version"), "1");
  EXPECT_EQ(v1_err.metadata.at("served_versions"), "2,3");
  EXPECT_EQ(v1_err.metadata.at("labels"), "canary=3,stable=2");
  const RpcError label_err = r.Select(0, "beta", m);
  EXPECT_EQ(label_err.reason, v1::ERROR_REASON_MODEL_VERSION_UNAVAILABLE);
  EXPECT_EQ(label_err.metadata.at("requested_label"), "beta");

  // Reload keeps the policy: a new version 4 makes the set {3, 4}, but
  // "stable" = 2 would point at a version not served: refused, old set stays.
  fs::create_directories(dir / "4");
  testing::WriteWeights((dir / "4" / "model.safetensors").string(), 4);
  auto refused = r.Reload(std::nullopt);
  EXPECT_EQ(refused.error.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(refused.error.reason, v1::ERROR_REASON_MODEL_LOAD_FAILED);
  EXPECT_EQ(refused.error.metadata.at("label"), "stable");
  EXPECT_EQ(r.Served(), set);
  // Up to version 3 the labels still hold: the set is reloaded as {2, 3}.
  auto again = r.Reload(3);
  ASSERT_TRUE(again.error.ok()) << again.error.message;
  EXPECT_EQ(again.response.model().version(), 2);
  EXPECT_EQ(again.response.previous_model().version(), 2);
  EXPECT_EQ(r.Served()->versions.size(), 2u);
  EXPECT_NE(r.Served(), set);
}

TEST(ModelRegistry, WithoutLabelsTheHighestServedVersionIsTheDefault) {
  const fs::path dir = testing::MakeRepository("registry_specific", 3);
  ModelRegistry::Options o;
  o.repository = dir.string();
  o.policy.specific = {1, 3};
  ModelRegistry r(o);
  ASSERT_TRUE(r.LoadInitial().ok());
  EXPECT_EQ(r.Served()->versions.size(), 2u);
  EXPECT_EQ(r.Current()->info.version(), 3);
  EXPECT_EQ(r.Reload(2).error.code, absl::StatusCode::kNotFound);
  auto ok = r.Reload(1);
  ASSERT_TRUE(ok.error.ok()) << ok.error.message;
  EXPECT_EQ(r.Served()->versions.size(), 2u);  // Still both listed versions.

  // A label on a version the policy does not serve fails the start.
  ModelRegistry::Options bad = o;
  bad.labels = {{"stable", 2}};
  ModelRegistry b(bad);
  const absl::Status s = b.LoadInitial();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("'stable'"), std::string::npos);
}

TEST(ModelRegistry, TheShippedServingConfigServesBothModelsTheAllSourcesOneOnEveryMap) {
  ServerConfig config;
  ASSERT_TRUE(LoadConfigFile(testing::SourcePath("models/serving.json").string(), config).ok());
  ASSERT_TRUE(ValidateConfig(config).ok());
  ModelRegistry::Options o = Opts("", testing::SourcePath(config.model_repository).string());
  o.policy = config.model_version_policy;
  o.labels = config.model_labels;
  ModelRegistry r(o);
  ASSERT_TRUE(r.LoadInitial().ok());
  const ModelSetPtr set = r.Served();
  ASSERT_EQ(set->versions.size(), 2u);

  // The repository's versions are the shipped files.
  auto sha_of = [](const char* file) {
    ModelRegistry one(Opts(testing::SourcePath(file).string(), ""));
    EXPECT_TRUE(one.LoadInitial().ok()) << file;
    return one.Current() ? one.Current()->info.weights_sha256() : "";
  };
  const std::string interaction = sha_of("models/lanercnn_interaction.safetensors");
  const std::string all_sources = sha_of("models/lanercnn_all_sources.safetensors");
  EXPECT_NE(interaction, all_sources);

  auto answering = [&](const std::string& map_id) {
    const MapModelRule* rule = MatchMapModel(config.map_models, map_id);
    ModelPtr m;
    EXPECT_TRUE(r.Select(0, rule ? rule->label : "", m).ok()) << map_id;
    return m ? m->info.weights_sha256() : "";
  };
  // The all-sources file ("stable", the default) answers every map, the
  // INTERACTION ones too; the INTERACTION weights answer a pin to their label.
  EXPECT_EQ(answering("DR_USA_Roundabout_FT"), all_sources);
  EXPECT_EQ(answering("demo_intersection"), all_sources);
  EXPECT_EQ(answering("DEU_LocationALower-11_1_T-1"), all_sources);
  ModelPtr pinned;
  ASSERT_TRUE(r.Select(0, "interaction", pinned).ok());
  EXPECT_EQ(pinned->info.weights_sha256(), interaction);
}

}  // namespace
}  // namespace lanercnn::server
