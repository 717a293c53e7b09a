// Dataset enumeration: source names, the layout rules on a folder built from
// the fixtures, and on the real data the expected recording counts, existing
// map files, and recording ids that match what the readers produce.
#include "lanercnn/scenes/dataset.h"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>

#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_io.h"
#include "test_support.h"

namespace lanercnn::scenes {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

TEST(DatasetTest, SourceNamesRoundTrip) {
  std::set<std::string_view> names;
  for (Source s : kAllSources) {
    names.insert(SourceName(s));
    auto parsed = ParseSource(SourceName(s));
    ASSERT_TRUE(parsed.ok()) << parsed.status();
    EXPECT_EQ(*parsed, s);
  }
  EXPECT_EQ(names, (std::set<std::string_view>{"interaction", "sind", "ngsim", "highd", "exid",
                                               "argoverse1", "argoverse2", "argoverse2_sensor"}));
  auto bad = ParseSource("waymo");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("unknown source 'waymo' (known: interaction, sind"));
}

void Copy(const std::string& fixture, const fs::path& to) {
  fs::create_directories(to.parent_path());
  fs::copy_file(lanercnn::testing::FixturePath(fixture), to, fs::copy_options::overwrite_existing);
}

void Touch(const fs::path& p) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << "placeholder\n";
}

// A data folder with one recording per source of ours, built from fixtures.
fs::path MakeFixtureDataDir() {
  const fs::path d = lanercnn::testing::MakeTempDir("dataset_test");
  Copy("scenes/interaction/DR_FAKE_Roundabout/vehicle_tracks_900.csv",
       d / "interaction/recorded_trackfiles/DR_FAKE_Roundabout/vehicle_tracks_900.csv");
  Touch(d / "interaction/maps/DR_FAKE_Roundabout.osm");
  Touch(d / "interaction/maps/DR_NO_Tracks.osm");  // A map without tracks lists nothing.
  Copy("scenes/argoverse1/900.csv", d / "argoverse1/forecasting/900.csv");
  Touch(d / "argoverse1/map_centerlines/PIT_lane_centerlines.csv");
  const std::string sc = "fake-scenario-0001";
  Copy("scenes/argoverse2/" + sc + "/scenario_" + sc + ".csv",
       d / "argoverse2/forecasting" / sc / ("scenario_" + sc + ".csv"));
  Touch(d / "argoverse2/forecasting" / sc / ("scenario_" + sc + ".parquet"));
  Touch(d / "argoverse2/forecasting" / sc / ("log_map_archive_" + sc + ".json"));
  Touch(d / "argoverse2/forecasting/parquet-only/scenario_parquet-only.parquet");
  Copy("scenes/argoverse2_sensor/fake-log-0001/tracks_city_DERIVED.csv",
       d / "argoverse2/sensor_logs/fake-log-0001/tracks_city_DERIVED.csv");
  Touch(d / "argoverse2/sensor_logs/fake-log-0001/map/fake-log-0001___img_Sim2_city.json");
  Touch(d / "argoverse2/sensor_logs/fake-log-0001/map/log_map_archive_fake-log-0001____PIT_city_1.json");
  Touch(d / "commonroad_exid/DEU_Fake-1_1_T-1.cr.xml");
  return d;
}

TEST(DatasetTest, ListsAndLoadsAFixtureFolder) {
  const fs::path d = MakeFixtureDataDir();
  struct Expected {
    Source source;
    std::string recording_id;
    std::string map_id;
    fs::path map_path;
  };
  const Expected expected[] = {
      {Source::kInteraction, "DR_FAKE_Roundabout/vehicle_tracks_900", "DR_FAKE_Roundabout",
       d / "interaction/maps/DR_FAKE_Roundabout.osm"},
      {Source::kArgoverse1, "argoverse1/900", "PIT_lane_centerlines",
       d / "argoverse1/map_centerlines/PIT_lane_centerlines.csv"},
      {Source::kArgoverse2Scenario, "argoverse2/fake-scenario-0001",
       "log_map_archive_fake-scenario-0001",
       d / "argoverse2/forecasting/fake-scenario-0001/log_map_archive_fake-scenario-0001.json"},
      {Source::kArgoverse2SensorLog, "argoverse2_sensor/fake-log-0001",
       "log_map_archive_fake-log-0001____PIT_city_1",
       d / "argoverse2/sensor_logs/fake-log-0001/map/log_map_archive_fake-log-0001____PIT_city_1.json"},
      {Source::kCommonRoadExid, "DEU_Fake-1_1_T-1", "DEU_Fake-1_1_T-1",
       d / "commonroad_exid/DEU_Fake-1_1_T-1.cr.xml"},
  };
  for (const Expected& e : expected) {
    auto list = ListRecordings(d, e.source);
    ASSERT_TRUE(list.ok()) << list.status();
    ASSERT_EQ(list->size(), 1u) << SourceName(e.source);
    const Recording& r = (*list)[0];
    EXPECT_EQ(r.source, e.source);
    EXPECT_EQ(r.recording_id, e.recording_id);
    EXPECT_EQ(r.map_id, e.map_id);
    EXPECT_EQ(r.map_path, e.map_path);
    if (e.source == Source::kCommonRoadExid) continue;  // Its reader is not ours to test.
    auto loaded = LoadRecording(r);
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    EXPECT_EQ(loaded->scene.recording_id, r.recording_id);
    EXPECT_EQ(loaded->scene.map_id, r.map_id);
    EXPECT_EQ(loaded->scene.source, SourceName(e.source));
    EXPECT_GT(loaded->report.rows_kept, 0);
  }
  for (Source s : {Source::kCommonRoadSind, Source::kCommonRoadNgsim, Source::kCommonRoadHighd}) {
    auto list = ListRecordings(d, s);
    ASSERT_TRUE(list.ok()) << list.status();
    EXPECT_TRUE(list->empty()) << SourceName(s);  // No such folder.
  }
}

TEST(DatasetTest, InteractionLocationWithoutMapHasNoMapPath) {
  const fs::path d = lanercnn::testing::MakeTempDir("dataset_test_nomap");
  Copy("scenes/interaction/DR_FAKE_Roundabout/vehicle_tracks_900.csv",
       d / "interaction/recorded_trackfiles/DR_FAKE_Roundabout/vehicle_tracks_900.csv.gz");
  auto list = ListRecordings(d, Source::kInteraction);
  ASSERT_TRUE(list.ok()) << list.status();
  ASSERT_EQ(list->size(), 1u);
  EXPECT_EQ((*list)[0].recording_id, "DR_FAKE_Roundabout/vehicle_tracks_900");
  EXPECT_EQ((*list)[0].map_id, "DR_FAKE_Roundabout");
  EXPECT_TRUE((*list)[0].map_path.empty());
}

TEST(DatasetTest, MissingDataFolderIsNotFound) {
  auto list = ListRecordings("/nonexistent/lanercnn-data", Source::kInteraction);
  ASSERT_FALSE(list.ok());
  EXPECT_EQ(list.status().code(), absl::StatusCode::kNotFound);
  Recording r;
  r.path = "/nonexistent/lanercnn-data/x.csv";
  EXPECT_EQ(LoadRecording(r).status().code(), absl::StatusCode::kNotFound);
}

TEST(DatasetTest, RealDataHasTheExpectedRecordingsAndMaps) {
  LANERCNN_REQUIRE_DATA("interaction");
  const fs::path data = lanercnn::testing::DataDir();
  const std::pair<Source, size_t> expected[] = {
      {Source::kInteraction, 110},        {Source::kCommonRoadSind, 224},
      {Source::kCommonRoadNgsim, 35},     {Source::kCommonRoadHighd, 698},
      {Source::kCommonRoadExid, 16},      {Source::kArgoverse1, 46},
      {Source::kArgoverse2Scenario, 1},   {Source::kArgoverse2SensorLog, 3},
  };
  for (const auto& [source, count] : expected) {
    auto list = ListRecordings(data, source);
    ASSERT_TRUE(list.ok()) << list.status();
    EXPECT_EQ(list->size(), count) << SourceName(source);
    std::set<std::string> ids;
    std::set<std::string> maps;
    for (size_t i = 0; i < list->size(); ++i) {
      const Recording& r = (*list)[i];
      EXPECT_TRUE(ids.insert(r.recording_id).second) << r.recording_id;
      if (i > 0) {
        EXPECT_LT((*list)[i - 1].recording_id, r.recording_id);
      }
      EXPECT_TRUE(fs::is_regular_file(r.path)) << r.path;
      EXPECT_TRUE(fs::is_regular_file(r.map_path)) << r.recording_id << ": " << r.map_path;
      EXPECT_EQ(r.map_id, mapdb::FileStem(r.map_path.string())) << r.recording_id;
      maps.insert(r.map_id);
    }
    std::cout << absl::StrFormat("%-17s %4d recordings on %3d maps\n", SourceName(source),
                                 list->size(), maps.size());
    if (source == Source::kInteraction) {
      EXPECT_EQ(maps.size(), 8u);
    }
    if (source == Source::kArgoverse1) {
      EXPECT_EQ(maps, (std::set<std::string>{"MIA_lane_centerlines", "PIT_lane_centerlines"}));
    }
    // The first recording of each source loads with the ids the listing
    // promised (CommonRoad only once its reader exists).
    if (!list->empty()) {
      auto loaded = LoadRecording(list->front());
      if (loaded.status().code() == absl::StatusCode::kUnimplemented) continue;
      ASSERT_TRUE(loaded.ok()) << loaded.status();
      EXPECT_EQ(loaded->scene.recording_id, list->front().recording_id);
      EXPECT_EQ(loaded->scene.map_id, list->front().map_id);
      EXPECT_EQ(loaded->report.malformed, 0);
    }
  }
}

}  // namespace
}  // namespace lanercnn::scenes
