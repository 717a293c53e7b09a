// Tests of the CommonRoad scenario reader: exact values on the hand-written
// fixtures (tests/fixtures/scenes/commonroad/), and every shared CommonRoad
// scenario when the real data is present.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/scenes/readers.h"
#include "lanercnn/scenes/scene.h"
#include "test_support.h"

namespace lanercnn::scenes {
namespace {

using ::testing::AllOf;
using ::testing::Contains;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr double kEps = 1e-9;

std::string Fixture(const std::string& name) {
  return lanercnn::testing::ReadTextFile(
      lanercnn::testing::FixturePath("scenes/commonroad/" + name));
}

ReadResult ReadOk(const std::string& bytes, const std::string& name) {
  absl::StatusOr<ReadResult> r = ReadCommonRoadScenario(bytes, name, "commonroad_test");
  EXPECT_TRUE(r.ok()) << r.status();
  if (!r.ok()) return {};
  EXPECT_TRUE(ValidateScene(r->scene).ok()) << ValidateScene(r->scene);
  return *std::move(r);
}

const Actor* FindActor(const Scene& scene, const std::string& id) {
  for (const Actor& a : scene.actors) {
    if (a.id == id) return &a;
  }
  return nullptr;
}

std::vector<double> Times(const Actor& a) {
  std::vector<double> t;
  for (const ActorState& s : a.states) t.push_back(std::round(s.t * 1000.0) / 1000.0);
  return t;
}

// The smallest angle between two headings.
double AngleDiff(double a, double b) { return std::abs(std::remainder(a - b, 2 * std::numbers::pi)); }

TEST(CommonRoadReaderTest, Mixed2020aCountsEveryKindOfBadRow) {
  const ReadResult r = ReadOk(Fixture("mixed_2020a.cr.xml"), "fixtures/mixed_2020a.cr.xml");
  const Scene& scene = r.scene;
  EXPECT_EQ(scene.source, "commonroad_test");
  EXPECT_EQ(scene.recording_id, "mixed_2020a");
  EXPECT_EQ(scene.map_id, "mixed_2020a");
  EXPECT_DOUBLE_EQ(scene.dt, 0.1);
  ASSERT_EQ(scene.actors.size(), 3u);  // No static obstacle, no planning problem.
  EXPECT_EQ(scene.actors[0].id, "10");
  EXPECT_EQ(scene.actors[1].id, "11");
  EXPECT_EQ(scene.actors[2].id, "12");

  const ReadReport& rep = r.report;
  EXPECT_EQ(rep.rows, 12);
  EXPECT_EQ(rep.rows_kept, 9);
  EXPECT_EQ(rep.out_of_order, 1);
  EXPECT_EQ(rep.non_finite, 1);
  EXPECT_EQ(rep.unknown_types, 1);
  EXPECT_EQ(rep.malformed, 2);
  EXPECT_EQ(rep.duplicate_timestamps, 0);
  EXPECT_EQ(rep.gaps, 2);  // 11 and 12 each lost a middle state.
  EXPECT_EQ(rep.resampled_states, 0);
  EXPECT_THAT(rep.examples,
              Contains(AllOf(HasSubstr("fixtures/mixed_2020a.cr.xml:70: obstacle 12"),
                             HasSubstr("unknown type 'hovercraft'"))));
  EXPECT_THAT(rep.examples, Contains("fixtures/mixed_2020a.cr.xml:82: obstacle 12: state x is not "
                                     "a number ('19.5abc') (state dropped)"));
  EXPECT_THAT(rep.examples, Contains("fixtures/mixed_2020a.cr.xml:86: obstacle 12: state has no "
                                     "<position> (state dropped)"));
  EXPECT_THAT(rep.examples, Contains("fixtures/mixed_2020a.cr.xml: 1 static obstacle(s) skipped "
                                     "(not actors), e.g. staticObstacle 20 (parkedVehicle)"));
  EXPECT_THAT(rep.examples, Contains(AllOf(HasSubstr("actor 10"), HasSubstr("t=0.200 after t=0.300"))));
  EXPECT_THAT(rep.examples, Contains(AllOf(HasSubstr("actor 11"), HasSubstr("non-finite"))));
}

TEST(CommonRoadReaderTest, Mixed2020aValues) {
  const ReadResult r = ReadOk(Fixture("mixed_2020a.cr.xml"), "mixed_2020a.cr.xml");
  const Actor* car = FindActor(r.scene, "10");
  ASSERT_NE(car, nullptr);
  EXPECT_EQ(car->type, input::ActorType::kVehicle);
  EXPECT_DOUBLE_EQ(*car->length, 4.5);
  EXPECT_DOUBLE_EQ(*car->width, 1.8);
  EXPECT_THAT(Times(*car), ElementsAre(0.0, 0.1, 0.2, 0.3, 0.4));  // Sorted.
  const ActorState& s0 = car->states[0];
  EXPECT_DOUBLE_EQ(s0.x, 1.0);
  EXPECT_DOUBLE_EQ(s0.y, 0.5);
  EXPECT_DOUBLE_EQ(*s0.heading, 0.5);
  // <velocity> is the speed along <orientation>.
  EXPECT_NEAR(*s0.vx, 2.0 * std::cos(0.5), kEps);
  EXPECT_NEAR(*s0.vy, 2.0 * std::sin(0.5), kEps);
  EXPECT_DOUBLE_EQ(car->states[2].x, 1.4);  // The out-of-order state, now in place.
  // Interval values are read as their midpoints; a negative speed points
  // backwards along the heading.
  const ActorState& s4 = car->states[4];
  EXPECT_NEAR(*s4.heading, 0.6, kEps);
  EXPECT_NEAR(*s4.vx, -1.5 * std::cos(0.6), kEps);
  EXPECT_NEAR(*s4.vy, -1.5 * std::sin(0.6), kEps);

  const Actor* ped = FindActor(r.scene, "11");
  ASSERT_NE(ped, nullptr);
  EXPECT_EQ(ped->type, input::ActorType::kPedestrian);
  EXPECT_FALSE(ped->length.has_value());  // Circle: no rectangle size.
  EXPECT_FALSE(ped->width.has_value());
  EXPECT_THAT(Times(*ped), ElementsAre(0.0, 0.2));  // The NaN state is gone.
  EXPECT_NEAR(*ped->states[0].vx, 0.0, kEps);
  EXPECT_NEAR(*ped->states[0].vy, 1.2, kEps);
  EXPECT_TRUE(ped->states[1].heading.has_value());
  EXPECT_FALSE(ped->states[1].vx.has_value());  // No <velocity>.
  EXPECT_FALSE(ped->states[1].vy.has_value());

  const Actor* odd = FindActor(r.scene, "12");
  ASSERT_NE(odd, nullptr);
  EXPECT_EQ(odd->type, input::ActorType::kUnknown);
  EXPECT_DOUBLE_EQ(*odd->length, 6.0);
  EXPECT_THAT(Times(*odd), ElementsAre(0.0, 0.3));
  EXPECT_NEAR(*odd->states[1].vx, -5.0, kEps);
  EXPECT_NEAR(*odd->states[1].vy, 0.0, 1e-12);
}

TEST(CommonRoadReaderTest, Legacy2018bObstacleWithRole) {
  const ReadResult r = ReadOk(Fixture("legacy_2018b.xml"), "legacy_2018b.xml");
  EXPECT_EQ(r.scene.recording_id, "legacy_2018b");
  EXPECT_EQ(r.scene.map_id, "legacy_2018b");
  ASSERT_EQ(r.scene.actors.size(), 2u);
  EXPECT_EQ(r.report.rows, 5);
  EXPECT_EQ(r.report.rows_kept, 5);
  EXPECT_EQ(r.report.malformed + r.report.non_finite + r.report.gaps + r.report.out_of_order +
                r.report.unknown_types + r.report.duplicate_timestamps,
            0);
  EXPECT_THAT(r.report.examples,
              ElementsAre("legacy_2018b.xml: 1 static obstacle(s) skipped (not actors), e.g. "
                          "obstacle 32 (role static, constructionZone)"));

  const Actor& truck = r.scene.actors[0];
  EXPECT_EQ(truck.id, "30");
  EXPECT_EQ(truck.type, input::ActorType::kTruck);
  EXPECT_DOUBLE_EQ(*truck.length, 12.0);
  EXPECT_DOUBLE_EQ(*truck.width, 2.5);
  EXPECT_THAT(Times(truck), ElementsAre(0.0, 0.1, 0.2));
  EXPECT_DOUBLE_EQ(truck.states[1].x, 5.97);
  EXPECT_DOUBLE_EQ(truck.states[1].y, -1.25);
  EXPECT_NEAR(*truck.states[1].vx, 10.0 * std::cos(-0.25), kEps);
  EXPECT_NEAR(*truck.states[1].vy, 10.0 * std::sin(-0.25), kEps);

  const Actor& bus = r.scene.actors[1];
  EXPECT_EQ(bus.id, "31");
  EXPECT_EQ(bus.type, input::ActorType::kBus);
  EXPECT_THAT(Times(bus), ElementsAre(0.5, 0.6));  // <time> is a step index.
}

TEST(CommonRoadReaderTest, ResamplesFiveHertzToTenHertz) {
  const ReadResult r = ReadOk(Fixture("coarse_0p2s.cr.xml"), "coarse_0p2s.cr.xml");
  EXPECT_DOUBLE_EQ(r.scene.dt, 0.1);
  EXPECT_EQ(r.report.rows, 9);
  EXPECT_EQ(r.report.rows_kept, 9);
  EXPECT_EQ(r.report.resampled_states, 5);
  EXPECT_EQ(r.report.gaps, 1);  // 41's missing step, counted at the file's 0.2 s.
  ASSERT_EQ(r.scene.actors.size(), 3u);

  const Actor& car = r.scene.actors[0];
  EXPECT_THAT(Times(car), ElementsAre(0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6));
  // File states are untouched.
  EXPECT_DOUBLE_EQ(car.states[2].x, -2.0);
  EXPECT_DOUBLE_EQ(*car.states[2].heading, -2.9);
  // Midpoint of 3.0 and -2.9 the short way round (through pi), not 0.05.
  const ActorState& m = car.states[1];
  EXPECT_NEAR(m.t, 0.1, kEps);
  EXPECT_NEAR(m.x, -1.0, kEps);
  EXPECT_NEAR(m.y, 0.05, kEps);
  const double mid_heading = 3.0 + 0.5 * (2 * std::numbers::pi - 5.9) - 2 * std::numbers::pi;
  EXPECT_NEAR(*m.heading, mid_heading, kEps);
  EXPECT_NEAR(mid_heading, -3.0915927, 1e-7);
  EXPECT_GT(*m.heading, -std::numbers::pi);
  EXPECT_LE(*m.heading, std::numbers::pi);
  // Speed 11 (between 10 and 12) along the interpolated heading.
  EXPECT_NEAR(*m.vx, 11.0 * std::cos(mid_heading), kEps);
  EXPECT_NEAR(*m.vy, 11.0 * std::sin(mid_heading), kEps);
  const ActorState& m2 = car.states[3];
  EXPECT_NEAR(m2.x, -3.2, kEps);
  EXPECT_NEAR(m2.y, -0.1, kEps);
  EXPECT_NEAR(AngleDiff(*m2.heading, -2.85), 0.0, kEps);
  EXPECT_NEAR(std::hypot(*m2.vx, *m2.vy), 12.0, kEps);

  const Actor& truck = r.scene.actors[1];
  // Nothing is invented across the gap 0.4 -> 0.8.
  EXPECT_THAT(Times(truck), ElementsAre(0.0, 0.1, 0.2, 0.3, 0.4, 0.8));
  EXPECT_NEAR(*truck.states[3].heading, 0.05, kEps);

  const Actor& moto = r.scene.actors[2];
  EXPECT_THAT(Times(moto), ElementsAre(1.4));  // One state: never extrapolated.
}

TEST(CommonRoadReaderTest, ResamplesAnyMultipleOfATenth) {
  std::string bytes = Fixture("coarse_0p2s.cr.xml");
  const size_t at = bytes.find("timeStepSize=\"0.2\"");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, 18, "timeStepSize=\"0.3\"");
  const ReadResult r = ReadOk(bytes, "coarse_0p3s.cr.xml");
  EXPECT_DOUBLE_EQ(r.scene.dt, 0.1);
  EXPECT_EQ(r.report.resampled_states, 2 * 3 + 2 * 2);
  const Actor& car = r.scene.actors[0];
  ASSERT_EQ(car.states.size(), 10u);
  EXPECT_NEAR(car.states[1].t, 0.1, kEps);
  EXPECT_NEAR(car.states[2].t, 0.2, kEps);
  EXPECT_NEAR(car.states[1].x, -2.0 / 3.0, kEps);
  EXPECT_NEAR(car.states[2].x, -4.0 / 3.0, kEps);
  EXPECT_NEAR(car.states[3].t, 0.3, kEps);
}

TEST(CommonRoadReaderTest, RefusesTimeStepsOffTheTenHertzGrid) {
  const std::string good = Fixture("coarse_0p2s.cr.xml");
  for (const std::string dt : {"0.15", "0.04", "0", "-0.1", "abc"}) {
    std::string bytes = good;
    bytes.replace(bytes.find("\"0.2\""), 5, "\"" + dt + "\"");
    absl::StatusOr<ReadResult> r = ReadCommonRoadScenario(bytes, "odd_step.cr.xml", "x");
    ASSERT_FALSE(r.ok()) << dt;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(r.status().message(), AllOf(HasSubstr("odd_step.cr.xml:5:"), HasSubstr(dt)));
  }
  std::string bytes = good;
  bytes.replace(bytes.find("timeStepSize=\"0.2\""), 18, "");
  absl::StatusOr<ReadResult> r = ReadCommonRoadScenario(bytes, "no_step.cr.xml", "x");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("no_step.cr.xml:5:"), HasSubstr("timeStepSize")));
}

TEST(CommonRoadReaderTest, TruncatedFileNamesFileAndLine) {
  absl::StatusOr<ReadResult> r = ReadCommonRoadScenario(
      Fixture("truncated_2020a.cr.xml"), "data/truncated_2020a.cr.xml", "commonroad_test");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("data/truncated_2020a.cr.xml:17: XML parse error"));
}

TEST(CommonRoadReaderTest, RejectsFilesThatAreNotCommonRoad) {
  absl::StatusOr<ReadResult> r = ReadCommonRoadScenario(
      "<?xml version=\"1.0\"?>\n<osm version=\"0.6\">\n</osm>\n", "map.osm", "x");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("map.osm:2"), HasSubstr("not a CommonRoad")));

  r = ReadCommonRoadScenario("track_id,frame_id\n1,2\n", "tracks.csv", "x");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("tracks.csv:"));

  r = ReadCommonRoadScenario(" \n", "empty.xml", "x");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("empty.xml: the file is empty"));
}

TEST(CommonRoadReaderTest, DuplicateObstacleIdDropsTheSecond) {
  const std::string bytes = R"(<commonRoad timeStepSize="0.1" commonRoadVersion="2020a">
  <dynamicObstacle id="7"><type>car</type>
    <initialState><time><exact>0</exact></time><position><point><x>1</x><y>2</y></point></position></initialState>
  </dynamicObstacle>
  <dynamicObstacle id="7"><type>bus</type>
    <initialState><time><exact>0</exact></time><position><point><x>5</x><y>6</y></point></position></initialState>
    <trajectory><state><time><exact>1</exact></time><position><point><x>5</x><y>6</y></point></position></state></trajectory>
  </dynamicObstacle>
</commonRoad>)";
  const ReadResult r = ReadOk(bytes, "dup.cr.xml");
  ASSERT_EQ(r.scene.actors.size(), 1u);
  EXPECT_EQ(r.scene.actors[0].type, input::ActorType::kVehicle);
  EXPECT_FALSE(r.scene.actors[0].states[0].heading.has_value());
  EXPECT_FALSE(r.scene.actors[0].states[0].vx.has_value());
  EXPECT_EQ(r.report.rows, 3);
  EXPECT_EQ(r.report.malformed, 2);
  EXPECT_THAT(r.report.examples,
              ElementsAre("dup.cr.xml:5: obstacle '7': duplicate obstacle id (2 states dropped)"));
}

TEST(CommonRoadReaderTest, VelocityVectorForm) {
  // Point-mass states: <velocity> is vx and <velocityY> is vy, global frame.
  const std::string bytes = R"(<commonRoad timeStepSize="0.1" commonRoadVersion="2020a">
  <dynamicObstacle id="8"><type>bicycle</type>
    <initialState><time><exact>0</exact></time><position><point><x>0</x><y>0</y></point></position>
      <orientation><exact>1.0</exact></orientation>
      <velocity><exact>3.0</exact></velocity><velocityY><exact>-4.0</exact></velocityY></initialState>
  </dynamicObstacle>
</commonRoad>)";
  const ReadResult r = ReadOk(bytes, "pm.cr.xml");
  ASSERT_EQ(r.scene.actors.size(), 1u);
  EXPECT_EQ(r.scene.actors[0].type, input::ActorType::kCyclist);
  EXPECT_DOUBLE_EQ(*r.scene.actors[0].states[0].vx, 3.0);
  EXPECT_DOUBLE_EQ(*r.scene.actors[0].states[0].vy, -4.0);
}

TEST(CommonRoadReaderTest, MalformedValuesAreCountedNotFatal) {
  const std::string bytes = R"(<commonRoad timeStepSize="0.1" commonRoadVersion="2020a">
  <dynamicObstacle id="9"><type>car</type>
    <initialState><time><exact>0</exact></time><position><point><x>0</x><y>0</y></point></position></initialState>
    <trajectory>
      <state><time><exact>one</exact></time><position><point><x>1</x><y>0</y></point></position></state>
      <state><time><exact>2</exact></time><position><point><x>2</x><y>0</y></point></position>
        <orientation><intervalStart>0</intervalStart></orientation></state>
      <state><time><exact>3</exact></time><position><point><x>3</x><y>0</y></point></position>
        <velocity><exact>fast</exact></velocity></state>
      <state><position><point><x>4</x><y>0</y></point></position></state>
      <state><time><exact>5</exact></time><position><point><x>5</x></point></position></state>
      <state><time><exact>6</exact></time><position><rectangle><length>1</length></rectangle></position></state>
    </trajectory>
  </dynamicObstacle>
</commonRoad>)";
  const ReadResult r = ReadOk(bytes, "bad.cr.xml");
  EXPECT_EQ(r.report.rows, 7);
  EXPECT_EQ(r.report.malformed, 6);
  EXPECT_EQ(r.report.rows_kept, 1);
  EXPECT_THAT(r.report.examples,
              ElementsAre("bad.cr.xml:5: obstacle 9: state time is not a number ('one') (state "
                          "dropped)",
                          "bad.cr.xml:7: obstacle 9: state orientation has neither <exact> nor "
                          "<intervalStart>/<intervalEnd> (state dropped)",
                          "bad.cr.xml:9: obstacle 9: state velocity is not a number ('fast') "
                          "(state dropped)",
                          "bad.cr.xml:10: obstacle 9: state has no <time> (state dropped)",
                          "bad.cr.xml:11: obstacle 9: state position lacks <x> or <y> (state "
                          "dropped)",
                          "bad.cr.xml:12: obstacle 9: state position is not a <point> (state "
                          "dropped)"));
}

// ---- Real data --------------------------------------------------------------

struct FolderTotals {
  int files = 0;
  int failed = 0;
  std::map<std::string, int64_t> actors_by_type;
  int64_t actors = 0;
  int64_t states = 0;
  int time_base_notes = 0;
  ReadReport report;
  std::vector<double> implied_step;  // Seconds per step implied by speeds, sampled.
  double seconds = 0;
};

FolderTotals ReadFolder(const std::string& folder) {
  FolderTotals totals;
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(lanercnn::testing::DataDir() / folder)) {
    const std::string name = e.path().filename().string();
    if (name.ends_with(".xml") || name.ends_with(".xml.gz")) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  for (const auto& path : files) {
    ++totals.files;
    const auto start = std::chrono::steady_clock::now();
    absl::StatusOr<std::string> bytes = mapdb::ReadFile(path.string());
    if (!bytes.ok()) {
      ++totals.failed;
      ADD_FAILURE() << bytes.status();
      continue;
    }
    absl::StatusOr<ReadResult> r = ReadCommonRoadScenario(*bytes, path.string(), folder);
    totals.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!r.ok()) {
      ++totals.failed;
      ADD_FAILURE() << r.status();
      continue;
    }
    const Scene& scene = r->scene;
    EXPECT_TRUE(ValidateScene(scene).ok()) << path << ": " << ValidateScene(scene);
    EXPECT_EQ(r->report.malformed, 0) << path << ": " << r->report.Summary();
    EXPECT_EQ(scene.source, folder);
    EXPECT_EQ(scene.map_id, mapdb::FileStem(path.string()));
    EXPECT_EQ(scene.recording_id, scene.map_id);
    EXPECT_DOUBLE_EQ(scene.dt, 0.1) << path;
    int64_t states = 0;
    for (const Actor& a : scene.actors) {
      ++totals.actors_by_type[std::string(input::ActorTypeName(a.type))];
      states += static_cast<int64_t>(a.states.size());
      for (size_t i = 1; i < a.states.size(); i += 7) {  // A sample is plenty for a median.
        const ActorState& p = a.states[i - 1];
        const ActorState& q = a.states[i];
        if (!p.vx || std::abs(q.t - p.t - scene.dt) > 1e-3) continue;
        const double speed = std::hypot(*p.vx, *p.vy);
        if (speed > 2.0) totals.implied_step.push_back(std::hypot(q.x - p.x, q.y - p.y) / speed);
      }
    }
    // Resampled states are added, never replace file states.
    EXPECT_EQ(states, r->report.rows_kept + r->report.resampled_states) << path;
    for (const std::string& e : r->report.examples) {
      if (e.find("time base:") != std::string::npos) ++totals.time_base_notes;
    }
    totals.actors += static_cast<int64_t>(scene.actors.size());
    totals.states += states;
    totals.report.Merge(r->report);
  }
  return totals;
}

void Print(const std::string& folder, FolderTotals& t) {
  std::string types;
  for (const auto& [name, n] : t.actors_by_type) types += " " + name + "=" + std::to_string(n);
  double median = NAN;
  if (!t.implied_step.empty()) {
    auto mid = t.implied_step.begin() + static_cast<ptrdiff_t>(t.implied_step.size() / 2);
    std::nth_element(t.implied_step.begin(), mid, t.implied_step.end());
    median = *mid;
  }
  std::printf(
      "[%s] files %d (failed %d), actors %lld:%s\n"
      "[%s] states %lld (file rows %lld, kept %lld, resampled %lld)\n"
      "[%s] bad rows: malformed %lld, non-finite %lld, out-of-order %lld, duplicate %lld, "
      "unknown types %lld, gaps %lld\n"
      "[%s] time base: median %.3f s per 0.1 s step implied by positions vs speeds; %d file(s) "
      "noted; read in %.2f s\n",
      folder.c_str(), t.files, t.failed, static_cast<long long>(t.actors), types.c_str(),
      folder.c_str(), static_cast<long long>(t.states), static_cast<long long>(t.report.rows),
      static_cast<long long>(t.report.rows_kept),
      static_cast<long long>(t.report.resampled_states), folder.c_str(),
      static_cast<long long>(t.report.malformed), static_cast<long long>(t.report.non_finite),
      static_cast<long long>(t.report.out_of_order),
      static_cast<long long>(t.report.duplicate_timestamps),
      static_cast<long long>(t.report.unknown_types), static_cast<long long>(t.report.gaps),
      folder.c_str(), median, t.time_base_notes, t.seconds);
  for (const std::string& e : t.report.examples) std::printf("[%s]   e.g. %s\n", folder.c_str(), e.c_str());
  std::fflush(stdout);
}

TEST(CommonRoadRealDataTest, Sind) {
  LANERCNN_REQUIRE_DATA("commonroad_sind");
  FolderTotals t = ReadFolder("commonroad_sind");
  Print("commonroad_sind", t);
  EXPECT_GT(t.files, 0);
  EXPECT_EQ(t.report.malformed, 0);
}

TEST(CommonRoadRealDataTest, Ngsim) {
  LANERCNN_REQUIRE_DATA("commonroad_ngsim");
  FolderTotals t = ReadFolder("commonroad_ngsim");
  Print("commonroad_ngsim", t);
  EXPECT_GT(t.files, 0);
  EXPECT_EQ(t.report.malformed, 0);
}

TEST(CommonRoadRealDataTest, HighD) {
  LANERCNN_REQUIRE_DATA("commonroad_highd");
  FolderTotals t = ReadFolder("commonroad_highd");
  Print("commonroad_highd", t);
  EXPECT_GT(t.files, 0);
  EXPECT_EQ(t.report.malformed, 0);
}

TEST(CommonRoadRealDataTest, ExiDComesOutAtTenHertz) {
  LANERCNN_REQUIRE_DATA("commonroad_exid");
  FolderTotals t = ReadFolder("commonroad_exid");
  Print("commonroad_exid", t);
  EXPECT_GT(t.files, 0);
  EXPECT_EQ(t.report.malformed, 0);
  // Every pair of neighbouring 0.2 s states gets one midpoint, so the
  // midpoints number the kept states less one per actor and one per gap.
  EXPECT_GT(t.report.resampled_states, 0);
  EXPECT_EQ(t.report.resampled_states, t.report.rows_kept - t.actors - t.report.gaps);
}

}  // namespace
}  // namespace lanercnn::scenes
