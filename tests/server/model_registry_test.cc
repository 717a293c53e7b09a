// ModelRegistry: a missing file is explained, a weights file is version 1,
// a repository serves its highest version, reload swaps, failures keep the
// old model, concurrent reloads are refused.
#include "lanercnn/server/model_registry.h"

#include <filesystem>
#include <fstream>

#include "server/server_test_support.h"

namespace lanercnn::server {
namespace {

namespace fs = std::filesystem;

TEST(ModelRegistry, AMissingWeightsFileSaysWhatToDo) {
  ModelRegistry r({"/nonexistent/w.safetensors", ""});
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
  ModelRegistry r({path, ""});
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
  ModelRegistry r({"", dir.string()});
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

}  // namespace
}  // namespace lanercnn::server
