// End-to-end: a data folder made by the test (the demo map plus generated
// INTERACTION-style tracks) -> lanercnn-eval -> metrics and a predictions
// file whose metrics we recompute independently here.
#include "lanercnn/eval/harness.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "baselines.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/importer.h"
#include "test_support.h"

namespace lanercnn::eval {
namespace {

namespace fs = std::filesystem;

// Cars on straight lines at constant speed, one swerving (so constant
// velocity is exact for some targets and not for others), 8 s at 10 Hz.
std::string MakeTracks() {
  std::string csv = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n";
  for (int id = 1; id <= 3; ++id) {
    for (int f = 0; f < 80; ++f) {
      const double t = 0.1 * f;
      double x = -40 + 8.0 * t + id, y = -1.75 - 3.0 * (id - 1);
      double vy = 0;
      if (id == 3 && t > 4.0) {  // swerve: quadratic drift after 4 s
        y += 0.5 * (t - 4.0) * (t - 4.0);
        vy = t - 4.0;
      }
      csv += absl::StrFormat("%d,%d,%d,car,%.6f,%.6f,8,%.6f,%.6f,4.5,1.8\n", id, f + 1,
                             static_cast<int>(std::lround(t * 1000)), x, y, vy, std::atan2(vy, 8.0));
    }
  }
  return csv;
}

class HarnessTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = lanercnn::testing::MakeTempDir("harness_test");
    data_ = root_ / "data";
    fs::create_directories(data_ / "interaction/maps");
    fs::create_directories(data_ / "interaction/recorded_trackfiles/DR_DEMO");
    fs::copy_file(lanercnn::testing::SourcePath("data/demo_intersection.osm"),
                  data_ / "interaction/maps/DR_DEMO.osm");
    std::ofstream(data_ / "interaction/recorded_trackfiles/DR_DEMO/vehicle_tracks_000.csv")
        << MakeTracks();
    fs::create_directories(root_ / "splits");
    std::ofstream(root_ / "splits/interaction.txt") << "val DR_DEMO/vehicle_tracks_000\n";
  }
  EvaluationOptions Options() const {
    EvaluationOptions o;
    o.data_dir = data_;
    o.sources = {scenes::Source::kInteraction};
    o.split = scenes::Split::kVal;
    o.splits_dir = root_ / "splits";
    o.map_store = root_ / "maps.db";
    return o;
  }
  fs::path root_, data_;
};

TEST_F(HarnessTest, ConstantVelocityIsExactOnStraightTracksAndPredictionsRecompute) {
  auto cv = MakeBaseline("constant_velocity");
  ASSERT_TRUE(cv.ok()) << cv.status();
  std::ostringstream predictions;
  EvaluationOptions options = Options();
  options.predictions_out = &predictions;
  auto result = Evaluate(**cv, options);
  ASSERT_TRUE(result.ok()) << result.status();
  // Presents 19, 29, 39, 49 (49 + 30 = 79 is the last frame), 3 targets each.
  EXPECT_EQ(result->windows, 4);
  EXPECT_EQ(result->targets, 12);
  EXPECT_EQ(result->recordings, 1);
  EXPECT_FALSE(fs::exists(root_ / "maps.db")) << "a map-free predictor opens no map store";

  // Recompute minFDE1 from the predictions file alone.
  std::istringstream lines(predictions.str());
  std::string line;
  double fde_sum = 0;
  int n = 0;
  int swerve_rows = 0;  // The window ids are the present times: 4.9 s is frame 50.
  while (std::getline(lines, line)) {
    const auto j = nlohmann::json::parse(line);
    ASSERT_TRUE(j.contains("window") && j.contains("source") && j.contains("actor"));
    ASSERT_EQ(j["gt"].size(), 30u);
    ASSERT_EQ(j["modes"].size(), j["probs"].size());
    const auto& best = j["modes"][0];
    ASSERT_EQ(best.size(), 30u);
    const double dx = best[29][0].get<double>() - j["gt"][29][0].get<double>();
    const double dy = best[29][1].get<double>() - j["gt"][29][1].get<double>();
    const double fde = std::hypot(dx, dy);
    if (j["actor"] != "3") {
      EXPECT_NEAR(fde, 0.0, 1e-6) << line.substr(0, 80);
    }
    if (j["actor"] == "3" && j["window"] == "DR_DEMO/vehicle_tracks_000@4.9") {
      ++swerve_rows;
      // After 4 s, y = 0.5 (t - 4)^2. From the present at 4.9 s the velocity
      // extrapolation misses the curvature: 0.5 * 3^2 = 4.5 m with the tangent
      // velocity, 4.65 m with the last displacement.
      EXPECT_GE(fde, 4.4);
      EXPECT_LE(fde, 4.7);
    }
    fde_sum += fde;
    ++n;
  }
  ASSERT_EQ(n, 12);
  EXPECT_EQ(swerve_rows, 1);
  const auto rows = result->metrics.Rows();
  ASSERT_EQ(rows.back().name, "all");
  EXPECT_NEAR(rows.back().by_k[0].min_fde, fde_sum / n, 1e-9);
  const auto json = nlohmann::json::parse(result->metrics.ToJson());
  EXPECT_EQ(json["rows"].back()["targets"], 12);

  // The manoeuvre breakdown splits the same targets.
  const auto by_manoeuvre = result->by_manoeuvre.Rows();
  ASSERT_EQ(by_manoeuvre.back().name, "all");
  EXPECT_EQ(by_manoeuvre.back().targets, 12);
  EXPECT_NEAR(by_manoeuvre.back().by_k[0].min_fde, rows.back().by_k[0].min_fde, 1e-12);
  int64_t split_targets = 0;
  for (size_t i = 0; i + 1 < by_manoeuvre.size(); ++i) {
    EXPECT_THAT(by_manoeuvre[i].name,
                ::testing::AnyOf("stationary", "straight", "left turn", "right turn"));
    split_targets += by_manoeuvre[i].targets;
  }
  EXPECT_EQ(split_targets, 12);
}

TEST_F(HarnessTest, WindowCapAndListAreDeterministic) {
  auto cv = MakeBaseline("constant_velocity");
  ASSERT_TRUE(cv.ok());
  EvaluationOptions options = Options();
  options.max_windows = 2;
  options.seed = 3;
  std::ostringstream a, b;
  options.predictions_out = &a;
  auto first = Evaluate(**cv, options);
  options.predictions_out = &b;
  auto second = Evaluate(**cv, options);
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ(first->windows, 2);
  EXPECT_EQ(a.str(), b.str());
  options.max_windows = 0;
  options.window_ids = std::set<std::string>{"DR_DEMO/vehicle_tracks_000@2.9"};
  options.predictions_out = nullptr;
  auto listed = Evaluate(**cv, options);
  ASSERT_TRUE(listed.ok());
  EXPECT_EQ(listed->windows, 1);
}

TEST_F(HarnessTest, SplitFilesSelectRecordings) {
  auto cv = MakeBaseline("constant_velocity");
  ASSERT_TRUE(cv.ok());
  EvaluationOptions options = Options();
  options.split = scenes::Split::kTrain;
  auto train = Evaluate(**cv, options);
  ASSERT_TRUE(train.ok());
  EXPECT_EQ(train->windows, 0) << "the only recording is in val";
  options.split = scenes::Split::kAll;
  auto all = Evaluate(**cv, options);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->windows, 4);
}

TEST_F(HarnessTest, LaneFollowingIngestsTheMapOnDemand) {
  auto lf = MakeBaseline("lane_following");
  ASSERT_TRUE(lf.ok());
  auto result = Evaluate(**lf, Options());
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->targets, 12);
  auto store = mapdb::MapStore::Open((root_ / "maps.db").string());
  ASSERT_TRUE(store.ok());
  auto info = (*store)->GetMap("DR_DEMO");
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->version, 1);
  // A second run finds the same map (same SHA-256) and does not re-ingest.
  ASSERT_TRUE(Evaluate(**lf, Options()).ok());
  EXPECT_EQ((*store)->GetMap("DR_DEMO")->version, 1);
}

TEST_F(HarnessTest, MissingDataFolderIsAClearError) {
  auto cv = MakeBaseline("constant_velocity");
  ASSERT_TRUE(cv.ok());
  EvaluationOptions options = Options();
  options.data_dir = root_ / "nowhere";
  auto result = Evaluate(**cv, options);
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.status().message(), ::testing::HasSubstr("nowhere"));
}

}  // namespace
}  // namespace lanercnn::eval
