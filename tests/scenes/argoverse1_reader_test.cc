// Argoverse 1 forecasting CSV reader: the fixture's bad rows counted exactly,
// the time base, focal AGENT and map id, and all real sequences read cleanly.
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <set>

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



constexpr char kAv[] = "00000000-0000-0000-0000-000000000000";
constexpr char kAgent[] = "00000000-0000-0000-0000-000000000001";
constexpr char kOther[] = "00000000-0000-0000-0000-000000000002";
constexpr char kRobot[] = "00000000-0000-0000-0000-000000000003";

ReadResult ReadFixture() {
  const std::string path = lanercnn::testing::FixturePath("scenes/argoverse1/900.csv").string();
  auto bytes = mapdb::ReadFile(path);
  EXPECT_TRUE(bytes.ok()) << bytes.status();
  auto result = ReadArgoverse1Csv(*bytes, path);
  EXPECT_TRUE(result.ok()) << result.status();
  return *std::move(result);
}

TEST(Argoverse1ReaderTest, CountsTheFixturesBadRows) {
  const ReadReport rep = ReadFixture().report;
  EXPECT_EQ(rep.rows, 14);
  EXPECT_EQ(rep.rows_kept, 12);
  EXPECT_EQ(rep.malformed, 2);      // Line 14 (city MIA in a PIT file), line 15 (X "abc").
  EXPECT_EQ(rep.unknown_types, 2);  // Lines 11-12 ("ROBOT").
  EXPECT_EQ(rep.non_finite, 0);
  EXPECT_EQ(rep.duplicate_timestamps, 0);
  EXPECT_EQ(rep.out_of_order, 0);
  EXPECT_EQ(rep.gaps, 0);
  EXPECT_EQ(rep.examples.size(), 4u);
  EXPECT_THAT(rep.examples,
              Contains(AllOf(HasSubstr(absl::StrFormat("900.csv:14: actor %s: CITY_NAME 'MIA'",
                                                       kAgent)),
                             HasSubstr("differs from the file's 'PIT'"))));
  EXPECT_THAT(rep.examples,
              Contains(HasSubstr(absl::StrFormat("900.csv:15: actor %s: X 'abc' is not a number",
                                                 kOther))));
  EXPECT_THAT(rep.examples, Contains(HasSubstr(absl::StrFormat(
                                "900.csv:11: actor %s: unknown OBJECT_TYPE 'ROBOT'", kRobot))));
  EXPECT_THAT(rep.examples, Contains(HasSubstr("900.csv:12:")));
}

TEST(Argoverse1ReaderTest, TimeStartsAtTheFirstTimestampAndAgentIsFocal) {
  const Scene s = ReadFixture().scene;
  EXPECT_EQ(s.source, "argoverse1");
  EXPECT_EQ(s.recording_id, "argoverse1/900");
  EXPECT_EQ(s.map_id, "PIT_lane_centerlines");
  EXPECT_THAT(s.focal_actor_ids, ElementsAre(kAgent));
  ASSERT_TRUE(ValidateScene(s).ok()) << ValidateScene(s);
  ASSERT_EQ(s.actors.size(), 4u);
  const Actor* av = FindActor(s, kAv);
  ASSERT_NE(av, nullptr);
  EXPECT_EQ(av->type, input::ActorType::kVehicle);
  ASSERT_EQ(av->states.size(), 4u);
  EXPECT_THAT(Times(*av), ElementsAre(0.0, 0.1, 0.2, 0.3));  // Sweep index / 10.
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(av->states[k].x, 100.0 + static_cast<double>(k));
    EXPECT_EQ(av->states[k].y, 200.0);
    EXPECT_FALSE(av->states[k].heading.has_value());
    EXPECT_FALSE(av->states[k].vx.has_value());
  }
  EXPECT_FALSE(av->length.has_value());
  EXPECT_EQ(FindActor(s, kAgent)->type, input::ActorType::kVehicle);
  EXPECT_EQ(FindActor(s, kAgent)->states.size(), 3u);
  EXPECT_EQ(FindActor(s, kOther)->type, input::ActorType::kVehicle);  // AV1 OTHERS: vehicles.
  EXPECT_EQ(FindActor(s, kOther)->states.size(), 3u);
  EXPECT_EQ(FindActor(s, kRobot)->type, input::ActorType::kUnknown);
  EXPECT_THAT(Times(*FindActor(s, kRobot)), ElementsAre(0.2, 0.3));
}

TEST(Argoverse1ReaderTest, TimeIsTheSweepIndexEvenWhenSweepsAreIrregular) {
  // Real AV1 sequences have irregular sweep times; the benchmark counts steps.
  auto r = ReadArgoverse1Csv(
      "TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n"
      "315969000.35,a,AGENT,3,0,PIT\n"
      "315969000.0,a,AGENT,1,0,PIT\n"
      "315969000.3,b,OTHERS,0,0,PIT\n"
      "315969000.3,a,AGENT,2,0,PIT\n"
      "315969000.3,a,AGENT,2.5,0,PIT\n"
      "315969001.0,b,OTHERS,1,0,PIT\n",
      "irregular.csv");
  ASSERT_TRUE(r.ok()) << r.status();
  const Actor* a = FindActor(r->scene, "a");
  const Actor* b = FindActor(r->scene, "b");
  ASSERT_TRUE(a != nullptr && b != nullptr);
  EXPECT_THAT(Times(*a), ElementsAre(0.0, 0.1, 0.2));
  EXPECT_EQ(a->states[1].x, 2.0);
  EXPECT_THAT(Times(*b), ElementsAre(0.1, 0.3));
  // Every row of `a` after the .35 one is earlier than it (NormaliseScene
  // compares with the latest time seen).
  EXPECT_EQ(r->report.out_of_order, 3);
  EXPECT_EQ(r->report.duplicate_timestamps, 1);  // a twice at .3.
  EXPECT_EQ(r->report.gaps, 1);                  // b misses sweep 2.
}

TEST(Argoverse1ReaderTest, MissingColumnNamesFileAndColumn) {
  auto r = ReadArgoverse1Csv("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y\n1,a,AV,1,2\n", "seq/12.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("seq/12.csv"), HasSubstr("'CITY_NAME'")));
}

TEST(Argoverse1ReaderTest, FocalAgentWithOnlyBadRowsIsNotListed) {
  auto r = ReadArgoverse1Csv(
      "TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n"
      "10.0,av,AV,1,2,MIA\n"
      "10.0,agent,AGENT,nan,2,MIA\n",
      "13.csv");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->scene.focal_actor_ids.empty());
  EXPECT_EQ(r->report.non_finite, 1);
  EXPECT_EQ(r->scene.map_id, "MIA_lane_centerlines");
}

TEST(Argoverse1ReaderTest, ReadsEveryRealSequenceWithoutMalformedRows) {
  LANERCNN_REQUIRE_DATA("argoverse1/forecasting");
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  for (const auto& f : fs::directory_iterator(lanercnn::testing::DataDir() / "argoverse1/forecasting")) {
    files.push_back(f.path());
  }
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files.size(), 46u);
  ReadReport total;
  int64_t actors = 0;
  std::map<std::string, int> cities;
  for (const fs::path& f : files) {
    auto bytes = mapdb::ReadFile(f.string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    auto r = ReadArgoverse1Csv(*bytes, f.string());
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->report.malformed, 0) << f << ": " << r->report.Summary();
    EXPECT_EQ(r->report.unknown_types, 0) << f;
    EXPECT_TRUE(ValidateScene(r->scene).ok()) << f;
    ASSERT_EQ(r->scene.focal_actor_ids.size(), 1u) << f;
    const Actor* agent = FindActor(r->scene, r->scene.focal_actor_ids[0]);
    ASSERT_NE(agent, nullptr);
    // 20 observed + 30 future steps at 10 Hz, starting at t = 0.
    EXPECT_EQ(agent->states.size(), 50u) << f;
    EXPECT_EQ(agent->states.front().t, 0.0) << f;
    EXPECT_DOUBLE_EQ(agent->states.back().t, 4.9) << f;
    ++cities[r->scene.map_id];
    actors += static_cast<int64_t>(r->scene.actors.size());
    total.Merge(r->report);
  }
  EXPECT_EQ(cities["PIT_lane_centerlines"], 21);
  EXPECT_EQ(cities["MIA_lane_centerlines"], 25);
  EXPECT_EQ(actors, 1789);
  std::cout << absl::StrFormat("argoverse1: %d recordings, %d actors, %d states; %s\n",
                               files.size(), actors, total.rows_kept, total.Summary());
  for (const std::string& e : total.examples) std::cout << "  e.g. " << e << "\n";
}

}  // namespace
}  // namespace lanercnn::scenes
