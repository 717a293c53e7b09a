// ServerConfig: defaults are valid, JSON keys (nested too) apply, unknown
// keys and wrong types are named, ranges are checked, thread planning.
#include "config.h"

#include <algorithm>
#include <map>
#include <filesystem>
#include <thread>

#include <fstream>

#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::server {
namespace {

TEST(Config, DefaultsAreValidAndLoopbackOnly) {
  ServerConfig c;
  EXPECT_TRUE(ValidateConfig(c).ok());
  EXPECT_EQ(c.listen, "127.0.0.1:50051");
  EXPECT_EQ(c.weights, "models/lanercnn_interaction.safetensors");
  EXPECT_EQ(c.limits.max_actors_per_request, 512);
  EXPECT_EQ(c.limits.max_receive_message_bytes, 8 << 20);
}

TEST(Config, JsonKeysApplyNestedAndFlat) {
  ServerConfig c;
  ASSERT_TRUE(ParseConfigJson(R"({
    "listen": "0.0.0.0:6000", "store": "/data/maps.db", "workers": 3, "read_only": true,
    "limits": {"max_actors_per_request": 64, "max_query_radius": 500.5},
    "forecast_policy": {"forecast_actor_types": ["vehicle", "ACTOR_TYPE_CYCLIST"],
                        "skip_stationary": true},
    "tls": {"cert_file": "c.pem", "key_file": "k.pem"}
  })",
                              c)
                  .ok());
  EXPECT_EQ(c.listen, "0.0.0.0:6000");
  EXPECT_EQ(c.store, "/data/maps.db");
  EXPECT_EQ(c.workers, 3);
  EXPECT_TRUE(c.read_only);
  EXPECT_EQ(c.limits.max_actors_per_request, 64);
  EXPECT_DOUBLE_EQ(c.limits.max_query_radius, 500.5);
  EXPECT_EQ(c.limits.max_states_per_actor, 100);  // Untouched.
  ASSERT_EQ(c.forecast_policy.forecast_actor_types.size(), 2u);
  EXPECT_EQ(c.forecast_policy.forecast_actor_types[1], v1::ACTOR_TYPE_CYCLIST);
  EXPECT_TRUE(c.forecast_policy.skip_stationary);
  EXPECT_EQ(c.tls.key_file, "k.pem");
  EXPECT_TRUE(ValidateConfig(c).ok());
}

TEST(Config, KinematicForecastsReplaceTheDefaultTable) {
  ServerConfig c;
  std::map<v1::ActorType, v1::ForecastMethod> defaults;
  for (const KinematicForecast& f : c.forecast_policy.kinematic_forecasts) defaults[f.type] = f.method;
  // What measured best per type on val (docs/server.md, "Forecast policy").
  EXPECT_EQ(defaults, (std::map<v1::ActorType, v1::ForecastMethod>{
                          {v1::ACTOR_TYPE_PEDESTRIAN, v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL},
                          {v1::ACTOR_TYPE_CYCLIST, v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL},
                          {v1::ACTOR_TYPE_MOTORCYCLIST, v1::FORECAST_METHOD_CTRV}}));
  EXPECT_EQ(c.forecast_policy.kinematic_forecasts.size(), 3u);
  ASSERT_TRUE(ParseConfigJson(
                  R"({"forecast_policy": {"kinematic_forecasts": {"pedestrian": "ctrv",
                                                                  "unknown": "CONSTANT_VELOCITY"}}})",
                  c)
                  .ok());
  ASSERT_EQ(c.forecast_policy.kinematic_forecasts.size(), 2u);
  std::map<v1::ActorType, v1::ForecastMethod> by_type;
  for (const KinematicForecast& f : c.forecast_policy.kinematic_forecasts) by_type[f.type] = f.method;
  EXPECT_EQ(by_type.at(v1::ACTOR_TYPE_PEDESTRIAN), v1::FORECAST_METHOD_CTRV);
  EXPECT_EQ(by_type.at(v1::ACTOR_TYPE_UNKNOWN), v1::FORECAST_METHOD_CONSTANT_VELOCITY);
  const v1::ForecastPolicy p = ToProto(c.forecast_policy);
  ASSERT_EQ(p.kinematic_forecasts_size(), 2);
  for (const std::string name : {"kinematic_multimodal", "FORECAST_METHOD_KINEMATIC_MULTIMODAL"}) {
    ASSERT_TRUE(ParseConfigJson(R"({"forecast_policy": {"kinematic_forecasts": {"motorcyclist": ")" +
                                    name + R"("}}})",
                                c)
                    .ok())
        << name;
    ASSERT_EQ(c.forecast_policy.kinematic_forecasts.size(), 1u);
    EXPECT_EQ(c.forecast_policy.kinematic_forecasts[0].method,
              v1::FORECAST_METHOD_KINEMATIC_MULTIMODAL);
  }
  auto message = [&](const char* json) { return std::string(ParseConfigJson(json, c).message()); };
  EXPECT_NE(message(R"({"forecast_policy": {"kinematic_forecasts": {"pedestrian": "lanercnn"}}})")
                .find(R"("forecast_policy.kinematic_forecasts.pedestrian" is not valid: unknown )"
                      R"(kinematic forecaster 'lanercnn')"),
            std::string::npos);
  EXPECT_NE(message(R"({"forecast_policy": {"kinematic_forecasts": {"horse": "ctrv"}}})").find("horse"),
            std::string::npos);
  EXPECT_NE(message(R"({"forecast_policy": {"kinematic_forecasts": ["pedestrian"]}})")
                .find("kinematic_forecasts"),
            std::string::npos);
}

TEST(Config, MistakesAreNamed) {
  ServerConfig c;
  auto message = [&](const char* json) { return std::string(ParseConfigJson(json, c).message()); };
  EXPECT_NE(message(R"({"wokers": 2})").find(R"(server config: unknown key "wokers")"),
            std::string::npos);
  EXPECT_NE(message(R"({"limits": {"max_actors": 2}})").find("limits.max_actors"),
            std::string::npos);
  EXPECT_NE(message(R"({"workers": "two"})").find(R"("workers" must be an integer)"),
            std::string::npos);
  EXPECT_NE(message(R"({"forecast_policy": {"forecast_actor_types": ["vehicle", "tank"]}})")
                .find(R"("forecast_policy.forecast_actor_types[1]" is not valid: unknown actor )"
                      R"(type 'tank')"),
            std::string::npos);
  EXPECT_NE(message(R"({"auth_token": "x"})").find("auth_token_file"), std::string::npos);
  EXPECT_NE(message(R"({"forecast_policy": {"forecast_actor_types": ["tank"]}})").find("tank"),
            std::string::npos);
  EXPECT_FALSE(ParseConfigJson("{not json", c).ok());
  EXPECT_FALSE(ParseConfigJson("[]", c).ok());
}

TEST(Config, RangesAreChecked) {
  auto invalid = [](auto mutate) {
    ServerConfig c;
    mutate(c);
    return std::string(ValidateConfig(c).message());
  };
  EXPECT_NE(invalid([](ServerConfig& c) { c.listen = "nowhere"; }).find("listen"),
            std::string::npos);
  EXPECT_NE(
      invalid([](ServerConfig& c) { c.limits.default_num_modes = 7; }).find("default_num_modes"),
      std::string::npos);
  EXPECT_NE(invalid([](ServerConfig& c) { c.tls.cert_file = "c"; }).find("tls.key_file"),
            std::string::npos);
  EXPECT_NE(invalid([](ServerConfig& c) { c.log_format = "xml"; }).find("log_format"),
            std::string::npos);
  EXPECT_NE(invalid([](ServerConfig& c) {
              c.limits.max_pending_stream_ticks = 0;
            }).find("max_pending_stream_ticks"),
            std::string::npos);
  EXPECT_NE(invalid([](ServerConfig& c) { c.keep_map_versions = 0; }).find("keep_map_versions"),
            std::string::npos);
  ServerConfig kept;
  EXPECT_EQ(kept.keep_map_versions, 3);
  ASSERT_TRUE(ParseConfigJson(R"({"keep_map_versions": 5})", kept).ok());
  EXPECT_EQ(kept.keep_map_versions, 5);
  EXPECT_TRUE(ValidateConfig(kept).ok());
  EXPECT_FALSE(ParseConfigJson(R"({"keep_map_versions": "five"})", kept).ok());
}

TEST(Config, FileAndTokenFile) {
  const auto dir = testing::MakeTempDir("config_test");
  {
    std::ofstream f(dir / "server.json");
    f << R"({"store": "x.db", "auth_token_file": ")" << (dir / "token").string() << "\"}";
    std::ofstream t(dir / "token");
    t << "  abc123 \n";
  }
  ServerConfig c;
  ASSERT_TRUE(LoadConfigFile((dir / "server.json").string(), c).ok());
  EXPECT_EQ(c.store, "x.db");
  ASSERT_TRUE(ResolveAuthToken(c).ok());
  EXPECT_EQ(c.auth_token, "abc123");
  EXPECT_TRUE(absl::IsNotFound(LoadConfigFile((dir / "missing.json").string(), c)));
  c.auth_token_file = (dir / "missing").string();
  EXPECT_FALSE(ResolveAuthToken(c).ok());
}

TEST(Config, ThreadPlanDividesTheCores) {
  ServerConfig c;
  EXPECT_EQ(PlanThreads(c, 16).workers, 16);
  EXPECT_EQ(PlanThreads(c, 16).engine_threads, 1);
  c.workers = 4;
  EXPECT_EQ(PlanThreads(c, 16).engine_threads, 4);
  c.workers = 32;
  EXPECT_EQ(PlanThreads(c, 16).engine_threads, 1);
  c.engine_threads = 3;
  EXPECT_EQ(PlanThreads(c, 16).engine_threads, 3);
  EXPECT_EQ(PlanThreads(ServerConfig{}, 0).workers, 1);
}

TEST(Config, ProtoViewsMatch) {
  ServerConfig c;
  const v1::ServerLimits l = ToProto(c.limits);
  EXPECT_EQ(l.max_queue_depth(), 64);
  EXPECT_EQ(l.max_map_bytes(), int64_t{512} << 20);
  const v1::ForecastPolicy p = ToProto(c.forecast_policy);
  EXPECT_EQ(p.forecast_actor_types_size(), 3);
  EXPECT_EQ(p.max_state_age_ms(), 150);
  v1::ActorType t;
  EXPECT_TRUE(ParseActorType("Truck", t).ok());
  EXPECT_EQ(t, v1::ACTOR_TYPE_TRUCK);
  EXPECT_FALSE(ParseActorType("unspecified", t).ok());
}

TEST(Config, AShortTokenIsWarnedAbout) {
  EXPECT_NE(WeakTokenWarning("t").find("1 bytes long"), std::string::npos);
  EXPECT_NE(WeakTokenWarning(std::string(kMinStrongTokenBytes - 1, 'a')), "");
  EXPECT_EQ(WeakTokenWarning(std::string(kMinStrongTokenBytes, 'a')), "");
  EXPECT_EQ(WeakTokenWarning(""), "");  // No token: nothing to guess.
}

TEST(Config, TheCgroupCpuQuotaBoundsTheCores) {
  // cgroup v2.
  EXPECT_EQ(CgroupCpuQuota("max 100000", std::nullopt, std::nullopt), std::nullopt);
  EXPECT_DOUBLE_EQ(*CgroupCpuQuota("200000 100000", std::nullopt, std::nullopt), 2.0);
  EXPECT_DOUBLE_EQ(*CgroupCpuQuota("150000 100000\n", std::nullopt, std::nullopt), 1.5);
  EXPECT_EQ(CgroupCpuQuota("garbage", std::nullopt, std::nullopt), std::nullopt);
  // cgroup v1 (read only when there is no cpu.max).
  EXPECT_DOUBLE_EQ(*CgroupCpuQuota(std::nullopt, "50000", "100000"), 0.5);
  EXPECT_EQ(CgroupCpuQuota(std::nullopt, "-1", "100000"), std::nullopt);
  EXPECT_EQ(CgroupCpuQuota(std::nullopt, std::nullopt, std::nullopt), std::nullopt);
  // A fixture cgroup tree: 1.5 CPUs -> 2 cores (never more than the machine's).
  const auto dir = testing::MakeTempDir("cgroup_test");
  {
    std::ofstream f(dir / "cpu.max");
    f << "150000 100000\n";
  }
  const int machine = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  EXPECT_EQ(UsableCores(dir.string()), std::min(2, machine));
  std::filesystem::create_directories(dir / "v1" / "cpu");
  {
    std::ofstream q(dir / "v1" / "cpu" / "cpu.cfs_quota_us");
    q << "25000\n";
    std::ofstream p(dir / "v1" / "cpu" / "cpu.cfs_period_us");
    p << "100000\n";
  }
  EXPECT_EQ(UsableCores((dir / "v1").string()), 1);
  EXPECT_EQ(UsableCores((dir / "none").string()), machine);
}

TEST(Config, ModelVersionPolicyLabelsAndBatchLimits) {
  ServerConfig c;
  ASSERT_TRUE(ParseConfigJson(R"({"model_repository": "/m",
                                  "model_version_policy": {"latest": 2},
                                  "model_labels": {"stable": 3, "canary": 4},
                                  "limits": {"max_batch_items": 16, "max_batch_actors": 99}})",
                              c)
                  .ok());
  EXPECT_EQ(c.model_version_policy.latest, 2);
  EXPECT_EQ(c.model_labels.at("stable"), 3);
  EXPECT_EQ(c.model_labels.at("canary"), 4);
  EXPECT_EQ(c.limits.max_batch_items, 16);
  EXPECT_EQ(ToProto(c.limits).max_batch_actors(), 99);
  EXPECT_TRUE(ValidateConfig(c).ok());
  ASSERT_TRUE(ParseConfigJson(R"({"model_version_policy": {"specific": [1, 3]}})", c).ok());
  EXPECT_EQ(c.model_version_policy.specific, std::vector<int64_t>({1, 3}));
  EXPECT_NE(ParseConfigJson(R"({"model_version_policy": {"newest": 2}})", c).message().find(
                "model_version_policy.newest"),
            std::string::npos);
  EXPECT_NE(ParseConfigJson(R"({"model_labels": {"stable": "3"}})", c).message().find(
                "model_labels.stable"),
            std::string::npos);

  ServerConfig d;
  EXPECT_EQ(d.limits.max_batch_items, 256);
  d.model_labels = {{"Stable!", 1}};
  EXPECT_NE(ValidateConfig(d).message().find("model_labels"), std::string::npos);
  d.model_labels.clear();
  d.model_version_policy.latest = 2;  // Needs a repository.
  EXPECT_NE(ValidateConfig(d).message().find("model_version_policy.latest"), std::string::npos);
}

TEST(Config, MapModelsPickALabelPerMapFirstMatchWins) {
  ServerConfig c;
  ASSERT_TRUE(ParseConfigJson(R"({"model_repository": "/m",
                                  "model_version_policy": {"latest": 2},
                                  "model_labels": {"intersections": 1, "everywhere": 2},
                                  "map_models": [{"maps": "DR_*", "label": "intersections"},
                                                 {"maps": "*", "label": "everywhere"}]})",
                              c)
                  .ok());
  ASSERT_EQ(c.map_models.size(), 2u);
  EXPECT_TRUE(ValidateConfig(c).ok());
  ASSERT_NE(MatchMapModel(c.map_models, "DR_USA_Roundabout_FT"), nullptr);
  EXPECT_EQ(MatchMapModel(c.map_models, "DR_USA_Roundabout_FT")->label, "intersections");
  EXPECT_EQ(MatchMapModel(c.map_models, "highd_01")->label, "everywhere");
  EXPECT_EQ(ToProto(c.map_models[0]).maps(), "DR_*");
  EXPECT_EQ(ToProto(c.map_models[0]).model_label(), "intersections");

  const std::vector<MapModelRule> narrow = {{"highd_0[1-3]", "a"}, {"exid_?", "b"}};
  EXPECT_EQ(MatchMapModel(narrow, "highd_02")->label, "a");
  EXPECT_EQ(MatchMapModel(narrow, "highd_04"), nullptr);
  EXPECT_EQ(MatchMapModel(narrow, "exid_7")->label, "b");
  EXPECT_EQ(MatchMapModel(narrow, "exid_17"), nullptr);
  EXPECT_EQ(MatchMapModel({}, "demo"), nullptr);

  // A label the server does not have, an empty pattern, a stray key, a
  // missing key: each names its entry.
  ServerConfig d = c;
  d.map_models.push_back({"sind_*", "sind"});
  EXPECT_NE(ValidateConfig(d).message().find("map_models[2].label: 'sind' is not one of "
                                             "model_labels (everywhere, intersections)"),
            std::string::npos);
  d.map_models.back() = {"", "everywhere"};
  EXPECT_NE(ValidateConfig(d).message().find("map_models[2].maps"), std::string::npos);
  EXPECT_NE(ParseConfigJson(R"({"map_models": [{"maps": "*", "model": "x"}]})", d)
                .message()
                .find("map_models[0].model"),
            std::string::npos);
  EXPECT_NE(ParseConfigJson(R"({"map_models": [{"maps": "*"}]})", d).message().find(
                "map_models[0]\" needs both"),
            std::string::npos);
  EXPECT_NE(ParseConfigJson(R"({"map_models": {"DR_*": "x"}})", d).message().find("map_models"),
            std::string::npos);
  EXPECT_NE(ParseConfigJson(R"({"map_models": [{"maps": 3, "label": "x"}]})", d)
                .message()
                .find("map_models[0].maps"),
            std::string::npos);
}

}  // namespace
}  // namespace lanercnn::server
