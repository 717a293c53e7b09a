// Scene JSON ("lanercnn.scene.v1"): reading the hand-written fixture, exact
// write -> read round trips, and errors that name the file and JSON path.
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/scenes/readers.h"
#include "test_support.h"

namespace lanercnn::scenes {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

std::string Fixture(const std::string& name) {
  return lanercnn::testing::ReadTextFile(lanercnn::testing::FixturePath("scenes/json/" + name));
}

// Bitwise-exact equality (so -0.0 vs 0.0 or a last-digit change would show).
bool Same(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool Same(const std::optional<double>& a, const std::optional<double>& b) {
  return a.has_value() == b.has_value() && (!a || Same(*a, *b));
}

void ExpectSameScene(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.source, b.source);
  EXPECT_EQ(a.recording_id, b.recording_id);
  EXPECT_EQ(a.map_id, b.map_id);
  EXPECT_TRUE(Same(a.dt, b.dt));
  EXPECT_EQ(a.focal_actor_ids, b.focal_actor_ids);
  ASSERT_EQ(a.actors.size(), b.actors.size());
  for (size_t i = 0; i < a.actors.size(); ++i) {
    const Actor& x = a.actors[i];
    const Actor& y = b.actors[i];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.type, y.type) << x.id;
    EXPECT_TRUE(Same(x.length, y.length)) << x.id;
    EXPECT_TRUE(Same(x.width, y.width)) << x.id;
    ASSERT_EQ(x.states.size(), y.states.size()) << x.id;
    for (size_t k = 0; k < x.states.size(); ++k) {
      const ActorState& s = x.states[k];
      const ActorState& t = y.states[k];
      EXPECT_TRUE(Same(s.t, t.t) && Same(s.x, t.x) && Same(s.y, t.y) &&
                  Same(s.heading, t.heading) && Same(s.vx, t.vx) && Same(s.vy, t.vy))
          << x.id << " state " << k;
    }
  }
}

TEST(SceneJsonTest, ReadsTheFixture) {
  auto r = ReadSceneJson(Fixture("scene.json"), "scene.json");
  ASSERT_TRUE(r.ok()) << r.status();
  const Scene& s = r->scene;
  EXPECT_EQ(s.map_id, "DR_FAKE_Roundabout");
  EXPECT_EQ(s.source, "interaction");
  EXPECT_EQ(s.recording_id, "DR_FAKE_Roundabout/vehicle_tracks_900");
  EXPECT_EQ(s.dt, 0.1);
  EXPECT_THAT(s.focal_actor_ids, ElementsAre("12"));
  ASSERT_EQ(s.actors.size(), 3u);
  const Actor& car = s.actors[0];
  EXPECT_EQ(car.id, "12");
  EXPECT_EQ(car.type, input::ActorType::kVehicle);
  EXPECT_EQ(car.length, 4.5);
  EXPECT_EQ(car.width, 1.8);
  ASSERT_EQ(car.states.size(), 3u);
  EXPECT_EQ(car.states[2].t, 0.2);
  EXPECT_EQ(car.states[2].x, 1.2);
  EXPECT_EQ(car.states[2].heading, 0.1);
  EXPECT_EQ(car.states[2].vx, 1.0);
  const Actor& walker = s.actors[1];
  EXPECT_EQ(walker.type, input::ActorType::kPedestrian);
  EXPECT_FALSE(walker.length.has_value());
  EXPECT_FALSE(walker.states[1].heading.has_value());  // null = not given.
  EXPECT_FALSE(walker.states[1].vx.has_value());
  EXPECT_EQ(walker.states[1].y, 7.375);
  // An unknown type string is kept as unknown and counted once per actor.
  EXPECT_EQ(s.actors[2].type, input::ActorType::kUnknown);
  EXPECT_EQ(s.actors[2].length, 2.0);
  EXPECT_EQ(r->report.unknown_types, 1);
  EXPECT_THAT(r->report.examples,
              ElementsAre(HasSubstr("scene.json: actors[2] (id 'thing'): unknown type 'spaceship'")));
  EXPECT_EQ(r->report.rows, 6);
  EXPECT_EQ(r->report.rows_kept, 6);
  EXPECT_TRUE(ValidateScene(s).ok());
}

TEST(SceneJsonTest, WriteThenReadIsExact) {
  auto r = ReadSceneJson(Fixture("scene.json"), "scene.json");
  ASSERT_TRUE(r.ok()) << r.status();
  Scene scene = r->scene;
  // Doubles whose shortest decimal is long, tiny, huge or signed zero.
  scene.actors[0].states[0].x = 0.1 + 0.2;
  scene.actors[0].states[0].y = -0.0;
  scene.actors[0].states[1].x = std::numeric_limits<double>::denorm_min();
  scene.actors[0].states[1].y = std::numeric_limits<double>::max();
  scene.actors[0].states[2].x = 315969000.14326910;
  scene.actors[0].states[2].y = -1.0 / 3.0;
  scene.actors[1].states[0].heading = std::nextafter(std::numbers::pi, 4.0);
  scene.actors[2].width = 1e-300;
  scene.dt = 0.2;
  const std::string text = WriteSceneJson(scene);
  auto back = ReadSceneJson(text, "written.json");
  ASSERT_TRUE(back.ok()) << back.status() << "\n" << text;
  ExpectSameScene(scene, back->scene);
  // Writing again gives the same bytes.
  EXPECT_EQ(WriteSceneJson(back->scene), text);
  EXPECT_THAT(text, HasSubstr("\"format\": \"lanercnn.scene.v1\""));
}

TEST(SceneJsonTest, ReaderOutputRoundTrips) {
  const std::string path =
      lanercnn::testing::FixturePath("scenes/interaction/DR_FAKE_Roundabout/vehicle_tracks_900.csv")
          .string();
  auto bytes = mapdb::ReadFile(path);
  ASSERT_TRUE(bytes.ok());
  auto read = ReadInteractionTracks(*bytes, path, "DR_FAKE_Roundabout");
  ASSERT_TRUE(read.ok()) << read.status();
  read->scene.focal_actor_ids = {"2"};
  auto back = ReadSceneJson(WriteSceneJson(read->scene), "x.json");
  ASSERT_TRUE(back.ok()) << back.status();
  ExpectSameScene(read->scene, back->scene);
  // The hovercraft is written as "unknown", a known name: no count on reading.
  EXPECT_EQ(back->report.unknown_types, 0);
  EXPECT_EQ(back->report.gaps, 1);  // Track 4's gap is data, seen again.
  EXPECT_EQ(back->report.rows, read->report.rows_kept);
}

TEST(SceneJsonTest, EmptySceneRoundTrips) {
  Scene empty;
  empty.map_id = "m";
  auto back = ReadSceneJson(WriteSceneJson(empty), "empty.json");
  ASSERT_TRUE(back.ok()) << back.status();
  ExpectSameScene(empty, back->scene);
}

absl::Status ErrorOf(std::string_view text, std::string_view name = "scene.json") {
  auto r = ReadSceneJson(text, name);
  return r.ok() ? absl::OkStatus() : r.status();
}

TEST(SceneJsonTest, BadFixturesFailNamingFileAndPath) {
  const absl::Status truncated = ErrorOf(Fixture("truncated.json"), "truncated.json");
  EXPECT_EQ(truncated.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(truncated.message(), HasSubstr("truncated.json: not valid JSON: parse error at line 10"));

  EXPECT_EQ(ErrorOf(Fixture("wrong_type.json"), "wrong_type.json").message(),
            "wrong_type.json: actors[0].states[2].x: expected a number, got a string");
  EXPECT_EQ(ErrorOf(Fixture("duplicate_actor.json"), "duplicate_actor.json").message(),
            "duplicate_actor.json: actors[2].id: duplicate actor id '12' (also actors[0])");
}

TEST(SceneJsonTest, EveryFieldIsTypeChecked) {
  const std::string head = R"({"format": "lanercnn.scene.v1", "map_id": "m", )";
  auto with_actors = [&](const std::string& actors) { return head + "\"actors\": " + actors + "}"; };
  const std::string ok_state = R"({"t": 0, "x": 1, "y": 2})";
  struct Case {
    std::string text;
    std::string message;
  };
  const Case cases[] = {
      {"[]", "scene.json: expected an object at the top level, got an array"},
      {"", "scene.json: not valid JSON: "},
      {R"({"format": "lanercnn.scene.v2", "map_id": "m", "actors": []})",
       "scene.json: format: expected \"lanercnn.scene.v1\", got \"lanercnn.scene.v2\""},
      {R"({"map_id": "m", "actors": []})", "scene.json: format: missing (expected a string)"},
      {R"({"format": "lanercnn.scene.v1", "actors": []})",
       "scene.json: map_id: missing (expected a string)"},
      {head + R"("actors": [], "map": 1})", "scene.json: map: unknown field"},
      {head + R"("dt": "0.1", "actors": []})", "scene.json: dt: expected a number or null, got a string"},
      {head + R"("dt": -0.1, "actors": []})", "scene.json: dt: expected a positive number"},
      {head + R"("source": 7, "actors": []})", "scene.json: source: expected a string, got a number"},
      {head + "\"actors\": {}}", "scene.json: actors: expected an array, got an object"},
      {R"({"format": "lanercnn.scene.v1", "map_id": "m"})",
       "scene.json: actors: missing (expected an array)"},
      {with_actors("[7]"), "scene.json: actors[0]: expected an object, got a number"},
      {with_actors(R"([{"id": 12, "states": []}])"),
       "scene.json: actors[0].id: expected a string, got a number"},
      {with_actors(R"([{"id": "", "states": []}])"), "scene.json: actors[0].id: empty actor id"},
      {with_actors(R"([{"id": "a", "type": true, "states": []}])"),
       "scene.json: actors[0].type: expected a string, got a boolean"},
      {with_actors(R"([{"id": "a", "length": -1, "states": [)" + ok_state + "]}]"),
       "scene.json: actors[0].length: expected a positive number"},
      {with_actors(R"([{"id": "a"}])"), "scene.json: actors[0].states: missing (expected an array)"},
      {with_actors(R"([{"id": "a", "states": []}])"),
       "scene.json: actors[0].states: empty (an actor needs at least one state)"},
      {with_actors(R"([{"id": "a", "states": [)" + ok_state + R"(, {"t": 1, "x": 1}]}])"),
       "scene.json: actors[0].states[1].y: missing (expected a number)"},
      {with_actors(R"([{"id": "a", "states": [{"t": 0, "x": 1, "y": 2, "vx": 1}]}])"),
       "scene.json: actors[0].states[0]: vx and vy must be given together"},
      {with_actors(R"([{"id": "a", "states": [{"t": 0, "x": 1, "y": 2, "z": 1}]}])"),
       "scene.json: actors[0].states[0].z: unknown field"},
      {with_actors(R"([{"id": "a", "states": [{"t": 0, "x": 1, "y": 2, "heading": "n"}]}])"),
       "scene.json: actors[0].states[0].heading: expected a number or null, got a string"},
      {with_actors(R"([{"id": "a", "states": [{"t": 0, "x": 1, "x": 3, "y": 2}]}])"),
       "scene.json: actors[0].states[0].x: duplicate key"},
      {head + R"("focal_actor_ids": ["b"], "actors": [{"id": "a", "states": [)" + ok_state + "]}]}",
       "scene.json: focal_actor_ids[0]: no actor with id 'b'"},
      {head + R"("focal_actor_ids": "a", "actors": []})",
       "scene.json: focal_actor_ids: expected an array, got a string"},
      {head + R"("focal_actor_ids": ["a", "a"], "actors": [{"id": "a", "states": [)" + ok_state +
           "]}]}",
       "scene.json: focal_actor_ids[1]: 'a' is listed twice"},
  };
  for (const Case& c : cases) {
    const absl::Status st = ErrorOf(c.text);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << c.text;
    EXPECT_THAT(std::string(st.message()), HasSubstr(c.message)) << c.text;
  }
}

TEST(SceneJsonTest, StateProblemsAreCountedNotFatal) {
  // Out of order, duplicate and gapped states: counted by NormaliseScene.
  auto r = ReadSceneJson(R"({"format": "lanercnn.scene.v1", "map_id": "m", "actors": [
      {"id": "a", "type": "bus", "states": [
        {"t": 0.2, "x": 0, "y": 0}, {"t": 0.1, "x": 0, "y": 0}, {"t": 0.1, "x": 9, "y": 9},
        {"t": 0.5, "x": 0, "y": 0}]}]})",
                         "client.json");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->report.rows, 4);
  EXPECT_EQ(r->report.rows_kept, 3);
  EXPECT_EQ(r->report.out_of_order, 2);
  EXPECT_EQ(r->report.duplicate_timestamps, 1);
  EXPECT_EQ(r->report.gaps, 1);
  EXPECT_EQ(r->scene.actors[0].type, input::ActorType::kBus);
  EXPECT_EQ(r->scene.actors[0].states[0].x, 0.0);  // The first t=0.1 is kept.
  EXPECT_EQ(r->scene.dt, 0.1);                     // The default.
}

TEST(SceneJsonTest, NonFiniteValuesAreWrittenAsNull) {
  Scene s;
  s.map_id = "m";
  s.actors.push_back({"a", input::ActorType::kVehicle, std::nullopt, std::nullopt,
                      {{0.0, 1.0, 2.0, NAN, std::nullopt, std::nullopt}}});
  const std::string text = WriteSceneJson(s);
  EXPECT_THAT(text, HasSubstr("\"heading\":null"));
  auto back = ReadSceneJson(text, "nan.json");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_FALSE(back->scene.actors[0].states[0].heading.has_value());
  s.actors[0].states[0].x = INFINITY;
  EXPECT_EQ(ErrorOf(WriteSceneJson(s)).message(),
            "scene.json: actors[0].states[0].x: expected a number, got null");
}

}  // namespace
}  // namespace lanercnn::scenes
