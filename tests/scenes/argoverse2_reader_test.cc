// Argoverse 2 readers: the scenario CSV and the sensor-log
// tracks_city_DERIVED.csv, with their fixtures' bad rows counted exactly, and
// the real scenario and three sensor logs read without malformed rows.
#include <algorithm>
#include <filesystem>
#include <iostream>

#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/scenes/readers.h"
#include "scenes/scene_test_util.h"
#include "test_support.h"

namespace lanercnn::scenes {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::Contains;
using ::testing::ElementsAre;
using ::testing::HasSubstr;



ReadResult Read(const std::string& fixture, bool sensor, const std::string& map_id) {
  const std::string path = lanercnn::testing::FixturePath(fixture).string();
  auto bytes = mapdb::ReadFile(path);
  EXPECT_TRUE(bytes.ok()) << bytes.status();
  auto r = sensor ? ReadArgoverse2SensorTracksCsv(*bytes, path, map_id)
                  : ReadArgoverse2ScenarioCsv(*bytes, path, map_id);
  EXPECT_TRUE(r.ok()) << r.status();
  return *std::move(r);
}

constexpr char kScenario[] =
    "scenes/argoverse2/fake-scenario-0001/scenario_fake-scenario-0001.csv";
constexpr char kSensor[] = "scenes/argoverse2_sensor/fake-log-0001/tracks_city_DERIVED.csv";

TEST(Argoverse2ScenarioReaderTest, CountsTheFixturesBadRows) {
  const ReadReport rep = Read(kScenario, false, "log_map_archive_fake").report;
  EXPECT_EQ(rep.rows, 20);
  EXPECT_EQ(rep.rows_kept, 19);
  EXPECT_EQ(rep.malformed, 1);      // Line 21: position_x "?".
  EXPECT_EQ(rep.non_finite, 1);     // Line 13: heading NaN (cleared, state kept).
  EXPECT_EQ(rep.unknown_types, 1);  // Line 17: "hoverboard"; "static" is a known label.
  EXPECT_EQ(rep.gaps, 1);           // Track 500: timestep 1 -> 3.
  EXPECT_EQ(rep.duplicate_timestamps, 0);
  EXPECT_EQ(rep.out_of_order, 0);
  EXPECT_EQ(rep.examples.size(), 4u);
  EXPECT_THAT(rep.examples, Contains(HasSubstr(
                                "scenario_fake-scenario-0001.csv:21: actor 600: position_x '?' "
                                "is not a number")));
  EXPECT_THAT(rep.examples, Contains(HasSubstr(
                                "scenario_fake-scenario-0001.csv:17: actor 400: unknown "
                                "object_type 'hoverboard'")));
  EXPECT_THAT(rep.examples, Contains(AllOf(HasSubstr("actor 200: non-finite heading"),
                                           HasSubstr("t=0.100"))));
  EXPECT_THAT(rep.examples, Contains(HasSubstr("actor 500: gap of 0.20 s after t=0.100")));
}

TEST(Argoverse2ScenarioReaderTest, MapsColumnsTypesFocalAndTime) {
  const Scene s = Read(kScenario, false, "log_map_archive_fake").scene;
  EXPECT_EQ(s.source, "argoverse2");
  EXPECT_EQ(s.recording_id, "argoverse2/fake-scenario-0001");
  EXPECT_EQ(s.map_id, "log_map_archive_fake");
  EXPECT_THAT(s.focal_actor_ids, ElementsAre("100"));
  ASSERT_TRUE(ValidateScene(s).ok()) << ValidateScene(s);
  std::vector<std::string> ids;
  for (const Actor& a : s.actors) ids.push_back(a.id);
  EXPECT_THAT(ids, ElementsAre("100", "AV", "200", "300", "400", "500"));
  const Actor* focal = FindActor(s, "100");
  EXPECT_EQ(focal->type, input::ActorType::kVehicle);
  EXPECT_THAT(Times(*focal), ElementsAre(0.0, 0.1, 0.2, 0.3, 0.4));
  EXPECT_EQ(focal->states[1].x, 1.2);
  EXPECT_EQ(focal->states[1].y, 5.0);
  EXPECT_EQ(focal->states[1].heading, 0.0);
  EXPECT_EQ(focal->states[1].vx, 2.0);
  EXPECT_EQ(focal->states[1].vy, 0.0);
  EXPECT_FALSE(focal->length.has_value());  // AV2 scenarios carry no sizes.
  EXPECT_EQ(FindActor(s, "AV")->type, input::ActorType::kVehicle);
  const Actor* ped = FindActor(s, "200");
  EXPECT_EQ(ped->type, input::ActorType::kPedestrian);
  ASSERT_EQ(ped->states.size(), 3u);
  EXPECT_FALSE(ped->states[1].heading.has_value());
  EXPECT_EQ(ped->states[1].vy, 1.0);
  EXPECT_EQ(FindActor(s, "300")->type, input::ActorType::kUnknown);
  EXPECT_EQ(FindActor(s, "400")->type, input::ActorType::kUnknown);
  EXPECT_EQ(FindActor(s, "500")->type, input::ActorType::kCyclist);
  EXPECT_EQ(FindActor(s, "600"), nullptr);
}

TEST(Argoverse2ScenarioReaderTest, MissingColumnNamesFileAndColumn) {
  auto r = ReadArgoverse2ScenarioCsv("track_id,object_type,position_x,position_y\n", "sc.csv", "m");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("sc.csv"), HasSubstr("'timestep'")));
}

TEST(Argoverse2SensorReaderTest, CountsTheFixturesBadRows) {
  const ReadReport rep = Read(kSensor, true, "log_map_archive_fake").report;
  EXPECT_EQ(rep.rows, 16);
  EXPECT_EQ(rep.rows_kept, 14);
  EXPECT_EQ(rep.malformed, 1);             // Line 10: 6 of 10 fields.
  EXPECT_EQ(rep.duplicate_timestamps, 1);  // Line 13: vehicle aaaa twice at one sweep.
  EXPECT_EQ(rep.unknown_types, 1);         // Line 5: FLYING_SAUCER; BOLLARD is known.
  EXPECT_EQ(rep.non_finite, 0);
  EXPECT_EQ(rep.out_of_order, 0);
  EXPECT_EQ(rep.gaps, 0);
  EXPECT_THAT(rep.examples, Contains(HasSubstr("tracks_city_DERIVED.csv:10: expected 10 fields, "
                                               "got 6")));
  EXPECT_THAT(rep.examples,
              Contains(HasSubstr("tracks_city_DERIVED.csv:5: actor dddddddd-0000-4000-8000-"
                                 "000000000004: unknown category 'FLYING_SAUCER'")));
  EXPECT_THAT(rep.examples,
              Contains(AllOf(HasSubstr("actor aaaaaaaa-0000-4000-8000-000000000001"),
                             HasSubstr("duplicate timestamp t=0.200"))));
}

TEST(Argoverse2SensorReaderTest, CityFrameCuboidsWithExactRelativeTime) {
  const Scene s = Read(kSensor, true, "log_map_archive_fake____PIT_city_1").scene;
  EXPECT_EQ(s.source, "argoverse2_sensor");
  EXPECT_EQ(s.recording_id, "argoverse2_sensor/fake-log-0001");
  EXPECT_EQ(s.map_id, "log_map_archive_fake____PIT_city_1");
  EXPECT_TRUE(s.focal_actor_ids.empty());
  ASSERT_TRUE(ValidateScene(s).ok()) << ValidateScene(s);
  const Actor* car = FindActor(s, "aaaaaaaa-0000-4000-8000-000000000001");
  ASSERT_NE(car, nullptr);
  EXPECT_EQ(car->type, input::ActorType::kVehicle);
  // Nanoseconds since the first sweep, subtracted in integers.
  EXPECT_THAT(Times(*car), ElementsAre(0.0, 0.099999, 0.200001, 0.3));
  EXPECT_EQ(car->states[2].x, 502.0);  // The first of the two rows at that sweep.
  EXPECT_EQ(car->states[2].y, 1000.0);
  EXPECT_EQ(car->states[2].heading, 0.1);
  EXPECT_FALSE(car->states[2].vx.has_value());  // Cuboids have no velocity.
  EXPECT_EQ(car->length, 4.5);
  EXPECT_EQ(car->width, 1.9);
  EXPECT_EQ(FindActor(s, "bbbbbbbb-0000-4000-8000-000000000002")->type, input::ActorType::kPedestrian);
  EXPECT_EQ(FindActor(s, "cccccccc-0000-4000-8000-000000000003")->type, input::ActorType::kUnknown);
  const Actor* saucer = FindActor(s, "dddddddd-0000-4000-8000-000000000004");
  EXPECT_EQ(saucer->type, input::ActorType::kUnknown);
  EXPECT_EQ(saucer->states.size(), 1u);
  EXPECT_EQ(FindActor(s, "eeeeeeee-0000-4000-8000-000000000005")->type, input::ActorType::kVehicle);
}

std::string Av2MapId(const fs::path& dir) {
  for (const fs::path& d : {dir, dir / "map"}) {
    if (!fs::is_directory(d)) continue;
    for (const auto& f : fs::directory_iterator(d)) {
      if (f.path().filename().string().starts_with("log_map_archive_")) {
        return mapdb::FileStem(f.path().string());
      }
    }
  }
  return {};
}

TEST(Argoverse2ScenarioReaderTest, ReadsTheRealScenario) {
  LANERCNN_REQUIRE_DATA("argoverse2/forecasting");
  const fs::path dir = lanercnn::testing::DataDir() /
                       "argoverse2/forecasting/0a1e6f0a-1817-4a98-b02e-db8c9327d151";
  const fs::path csv = dir / "scenario_0a1e6f0a-1817-4a98-b02e-db8c9327d151.csv";
  auto bytes = mapdb::ReadFile(csv.string());
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  auto r = ReadArgoverse2ScenarioCsv(*bytes, csv.string(), Av2MapId(dir));
  ASSERT_TRUE(r.ok()) << r.status();
  const Scene& s = r->scene;
  EXPECT_EQ(r->report.malformed, 0) << r->report.Summary();
  EXPECT_EQ(r->report.unknown_types, 0);
  EXPECT_EQ(r->report.rows, 2434);
  EXPECT_TRUE(ValidateScene(s).ok());
  EXPECT_EQ(s.recording_id, "argoverse2/0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  EXPECT_EQ(s.map_id, "log_map_archive_0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  EXPECT_EQ(s.actors.size(), 58u);
  EXPECT_THAT(s.focal_actor_ids, ElementsAre("138951"));
  const Actor* focal = FindActor(s, "138951");
  ASSERT_NE(focal, nullptr);
  EXPECT_EQ(focal->type, input::ActorType::kVehicle);
  ASSERT_EQ(focal->states.size(), 110u);  // 11 s at 10 Hz.
  EXPECT_DOUBLE_EQ(focal->states.back().t, 10.9);
  std::cout << absl::StrFormat("argoverse2: 1 recording, %d actors, %d states; %s\n",
                               s.actors.size(), r->report.rows_kept, r->report.Summary());
  for (const std::string& e : r->report.examples) std::cout << "  e.g. " << e << "\n";
}

TEST(Argoverse2SensorReaderTest, ReadsTheThreeRealSensorLogs) {
  LANERCNN_REQUIRE_DATA("argoverse2/sensor_logs");
  std::vector<fs::path> logs;
  for (const auto& d : fs::directory_iterator(lanercnn::testing::DataDir() / "argoverse2/sensor_logs")) {
    logs.push_back(d.path());
  }
  std::sort(logs.begin(), logs.end());
  EXPECT_EQ(logs.size(), 3u);
  ReadReport total;
  int64_t actors = 0;
  int64_t vehicles = 0;
  for (const fs::path& log : logs) {
    const fs::path csv = log / "tracks_city_DERIVED.csv";
    auto bytes = mapdb::ReadFile(csv.string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    const std::string map_id = Av2MapId(log);
    EXPECT_THAT(map_id, HasSubstr("_city_")) << log;
    auto r = ReadArgoverse2SensorTracksCsv(*bytes, csv.string(), map_id);
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->report.malformed, 0) << csv << ": " << r->report.Summary();
    EXPECT_EQ(r->report.unknown_types, 0) << csv << ": " << r->report.Summary();
    EXPECT_TRUE(ValidateScene(r->scene).ok()) << csv;
    EXPECT_EQ(r->scene.recording_id, "argoverse2_sensor/" + log.filename().string());
    // About 15.5 s of sweeps from t = 0.
    double last = 0;
    for (const Actor& a : r->scene.actors) {
      last = std::max(last, a.states.back().t);
      vehicles += input::IsVehicleType(a.type) ? 1 : 0;
    }
    EXPECT_NEAR(last, 15.5, 0.3) << csv;
    actors += static_cast<int64_t>(r->scene.actors.size());
    total.Merge(r->report);
  }
  EXPECT_EQ(actors, 380);
  std::cout << absl::StrFormat(
      "argoverse2_sensor: %d recordings, %d actors (%d vehicles), %d states; %s\n", logs.size(),
      actors, vehicles, total.rows_kept, total.Summary());
  for (const std::string& e : total.examples) std::cout << "  e.g. " << e << "\n";
}

}  // namespace
}  // namespace lanercnn::scenes
