// INTERACTION track reader: every bad-row kind counted exactly on a
// hand-written fixture, header handling, and every real track file read with
// no malformed row (skipped without the shared data).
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

using ::testing::AllOf;
using ::testing::Contains;
using ::testing::ElementsAre;
using ::testing::HasSubstr;



ReadResult ReadFixture() {
  const std::string path =
      lanercnn::testing::FixturePath("scenes/interaction/DR_FAKE_Roundabout/vehicle_tracks_900.csv")
          .string();
  auto bytes = mapdb::ReadFile(path);
  EXPECT_TRUE(bytes.ok()) << bytes.status();
  auto result = ReadInteractionTracks(*bytes, path, "DR_FAKE_Roundabout");
  EXPECT_TRUE(result.ok()) << result.status();
  return *std::move(result);
}

TEST(InteractionReaderTest, CountsEveryKindOfBadRowOnTheFixture) {
  const ReadResult r = ReadFixture();
  const ReadReport& rep = r.report;
  EXPECT_EQ(rep.rows, 19);
  EXPECT_EQ(rep.rows_kept, 15);
  EXPECT_EQ(rep.malformed, 2);             // Line 18 (6 fields), line 19 (y "abc").
  EXPECT_EQ(rep.non_finite, 1);            // Line 20 (x NaN).
  EXPECT_EQ(rep.duplicate_timestamps, 1);  // Line 5 (track 1 at 300 ms again).
  EXPECT_EQ(rep.out_of_order, 1);          // Line 9 (track 2: 200 ms after 300 ms).
  EXPECT_EQ(rep.unknown_types, 2);         // Lines 11-12 ("hovercraft").
  EXPECT_EQ(rep.gaps, 1);                  // Track 4: 200 ms -> 500 ms.
  EXPECT_EQ(rep.resampled_states, 0);
  EXPECT_EQ(rep.examples.size(), 8u);
  EXPECT_THAT(rep.examples, Contains(AllOf(HasSubstr("vehicle_tracks_900.csv:18:"),
                                           HasSubstr("expected 11 fields, got 6"))));
  EXPECT_THAT(rep.examples,
              Contains(AllOf(HasSubstr("vehicle_tracks_900.csv:19: actor 2: y 'abc'"),
                             HasSubstr("not a number"))));
  EXPECT_THAT(rep.examples, Contains(HasSubstr(
                                "vehicle_tracks_900.csv:11: actor 3: unknown agent_type "
                                "'hovercraft'")));
  EXPECT_THAT(rep.examples, Contains(HasSubstr(
                                "vehicle_tracks_900.csv:12: actor 3: unknown agent_type")));
  EXPECT_THAT(rep.examples, Contains(AllOf(HasSubstr("vehicle_tracks_900.csv: actor 1:"),
                                           HasSubstr("duplicate timestamp t=0.300"))));
  EXPECT_THAT(rep.examples, Contains(AllOf(HasSubstr("vehicle_tracks_900.csv: actor 2:"),
                                           HasSubstr("t=0.200 after t=0.300"))));
  EXPECT_THAT(rep.examples, Contains(AllOf(HasSubstr("vehicle_tracks_900.csv: actor 4:"),
                                           HasSubstr("gap of 0.30 s after t=0.200"))));
  EXPECT_THAT(rep.examples, Contains(AllOf(HasSubstr("vehicle_tracks_900.csv: actor 1:"),
                                           HasSubstr("non-finite"))));
  EXPECT_THAT(rep.Summary(), HasSubstr("rows 19 kept 15"));
}

TEST(InteractionReaderTest, KeepsTheGoodStatesWithTheirFields) {
  const ReadResult r = ReadFixture();
  const Scene& s = r.scene;
  EXPECT_EQ(s.source, "interaction");
  EXPECT_EQ(s.recording_id, "DR_FAKE_Roundabout/vehicle_tracks_900");
  EXPECT_EQ(s.map_id, "DR_FAKE_Roundabout");
  EXPECT_DOUBLE_EQ(s.dt, 0.1);
  EXPECT_TRUE(s.focal_actor_ids.empty());
  std::vector<std::string> ids;
  for (const Actor& a : s.actors) ids.push_back(a.id);
  EXPECT_THAT(ids, ElementsAre("1", "2", "3", "4", "6"));  // Track 5 had only a malformed row.
  ASSERT_TRUE(ValidateScene(s).ok()) << ValidateScene(s);

  const Actor* car = FindActor(s, "1");
  ASSERT_NE(car, nullptr);
  EXPECT_EQ(car->type, input::ActorType::kVehicle);
  EXPECT_EQ(car->length, 4.5);
  EXPECT_EQ(car->width, 1.8);
  EXPECT_THAT(Times(*car), ElementsAre(0.1, 0.2, 0.3, 0.4));
  EXPECT_EQ(car->states[2].x, 10.2);  // The first of the two 300 ms rows is kept.
  EXPECT_EQ(car->states[0].y, 20.0);
  EXPECT_EQ(car->states[0].heading, 0.0);
  EXPECT_EQ(car->states[0].vx, 1.0);
  EXPECT_EQ(car->states[0].vy, 0.0);

  const Actor* truck = FindActor(s, "2");
  ASSERT_NE(truck, nullptr);
  EXPECT_EQ(truck->type, input::ActorType::kTruck);
  EXPECT_THAT(Times(*truck), ElementsAre(0.1, 0.2, 0.3, 0.4));  // Sorted.
  EXPECT_EQ(truck->states[1].y, 40.2);
  EXPECT_EQ(truck->states[0].heading, 1.5708);

  EXPECT_EQ(FindActor(s, "3")->type, input::ActorType::kUnknown);
  EXPECT_EQ(FindActor(s, "3")->states.size(), 2u);
  EXPECT_THAT(Times(*FindActor(s, "4")), ElementsAre(0.1, 0.2, 0.5, 0.6));  // Gap kept.
  EXPECT_EQ(FindActor(s, "6")->type, input::ActorType::kBus);
  EXPECT_EQ(FindActor(s, "6")->length, 12.0);
}

TEST(InteractionReaderTest, MissingRequiredColumnNamesFileAndColumn) {
  auto r = ReadInteractionTracks("track_id,frame_id,timestamp_ms,agent_type,y\n1,1,100,car,2\n",
                                 "loc/tracks.csv", "loc");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("loc/tracks.csv"), HasSubstr("'x'")));

  auto empty = ReadInteractionTracks("", "empty.csv", "loc");
  ASSERT_FALSE(empty.ok());
  EXPECT_THAT(empty.status().message(), HasSubstr("empty.csv"));

  auto twice = ReadInteractionTracks("track_id,x,x\n", "twice.csv", "loc");
  ASSERT_FALSE(twice.ok());
  EXPECT_THAT(twice.status().message(), HasSubstr("'x' appears twice"));
}

TEST(InteractionReaderTest, FindsColumnsByNameAndTakesPedestrianFiles) {
  // INTERACTION's pedestrian files have no psi_rad/length/width; the column
  // order here is shuffled and the line ends are CRLF.
  const std::string csv =
      "x,y,track_id,agent_type,timestamp_ms,frame_id,vx,vy\r\n"
      "1.5,2.5,P1,pedestrian/bicycle,100,1,0.5,-0.5\r\n"
      "1.55,2.45,P1,pedestrian/bicycle,200,2,0.5,-0.5\r\n";
  auto r = ReadInteractionTracks(csv, "DR_X/pedestrian_tracks_001.csv", "DR_X");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->scene.recording_id, "DR_X/pedestrian_tracks_001");
  ASSERT_EQ(r->scene.actors.size(), 1u);
  const Actor& p = r->scene.actors[0];
  EXPECT_EQ(p.id, "P1");
  EXPECT_EQ(p.type, input::ActorType::kPedestrian);
  EXPECT_FALSE(p.length.has_value());
  ASSERT_EQ(p.states.size(), 2u);
  EXPECT_EQ(p.states[1].x, 1.55);
  EXPECT_EQ(p.states[1].y, 2.45);
  EXPECT_DOUBLE_EQ(p.states[1].t, 0.2);
  EXPECT_FALSE(p.states[1].heading.has_value());
  EXPECT_EQ(p.states[1].vy, -0.5);
  EXPECT_EQ(r->report.rows, 2);
  EXPECT_EQ(r->report.rows_kept, 2);
  EXPECT_EQ(r->report.examples.size(), 0u);
}

TEST(InteractionReaderTest, QuotedFieldsAndSignsParse) {
  auto r = ReadInteractionTracks(
      "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n"
      "\"7,a\", 1 ,\"100\",\"car\",+1.5,-2e1,0,0,0,4,2\n"
      "7b,1,100,car,+-1,2,0,0,0,4,2\n",
      "DR_X/q.csv", "DR_X");
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->scene.actors.size(), 1u);
  EXPECT_EQ(r->scene.actors[0].id, "7,a");
  EXPECT_EQ(r->scene.actors[0].type, input::ActorType::kVehicle);
  EXPECT_EQ(r->scene.actors[0].states[0].x, 1.5);
  EXPECT_EQ(r->scene.actors[0].states[0].y, -20.0);
  EXPECT_EQ(r->report.malformed, 1);
  EXPECT_THAT(r->report.examples, ElementsAre(HasSubstr("q.csv:3: actor 7b: x '+-1' is not a number")));
}

TEST(InteractionReaderTest, RecordingIdUsesTheMapIdWithoutAFolder) {
  auto r = ReadInteractionTracks(
      "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n"
      "1,1,100,car,1,2,0,0,0,4,2\n",
      "vehicle_tracks_007.csv.gz", "DR_USA_Roundabout_FT");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->scene.recording_id, "DR_USA_Roundabout_FT/vehicle_tracks_007");
}

TEST(InteractionReaderTest, ReadsEveryRealTrackFileWithoutMalformedRows) {
  LANERCNN_REQUIRE_DATA("interaction/recorded_trackfiles");
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  for (const auto& location :
       fs::directory_iterator(lanercnn::testing::DataDir() / "interaction/recorded_trackfiles")) {
    if (!location.is_directory()) continue;
    for (const auto& f : fs::directory_iterator(location.path())) files.push_back(f.path());
  }
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files.size(), 110u);
  ReadReport total;
  int64_t actors = 0;
  int64_t vehicles = 0;
  for (const fs::path& f : files) {
    auto bytes = mapdb::ReadFile(f.string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    const std::string location = f.parent_path().filename().string();
    auto r = ReadInteractionTracks(*bytes, f.string(), location);
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->report.malformed, 0) << f << ": " << r->report.Summary();
    EXPECT_EQ(r->report.unknown_types, 0) << f;  // All DR vehicle files say "car".
    EXPECT_EQ(r->scene.recording_id, location + "/" + mapdb::FileStem(f.string()));
    EXPECT_FALSE(r->scene.actors.empty()) << f;
    EXPECT_TRUE(ValidateScene(r->scene).ok()) << f;
    actors += static_cast<int64_t>(r->scene.actors.size());
    for (const Actor& a : r->scene.actors) vehicles += input::IsVehicleType(a.type) ? 1 : 0;
    total.Merge(r->report);
  }
  EXPECT_EQ(vehicles, actors);
  std::cout << absl::StrFormat("interaction: %d recordings, %d actors, %d states; %s\n",
                               files.size(), actors, total.rows_kept, total.Summary());
  for (const std::string& e : total.examples) std::cout << "  e.g. " << e << "\n";
}

}  // namespace
}  // namespace lanercnn::scenes
