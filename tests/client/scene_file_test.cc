// Scene files -> PredictRequest: our scene JSON, INTERACTION and Argoverse 1
// CSV windows, the present time and history cut, and the errors.
#include "scene_file.h"

#include <cstdlib>

#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::client {
namespace {

using testing::FixturePath;
using testing::SourcePath;

TEST(SceneFile, SceneJsonBecomesARequest) {
  auto r = ReadSceneFile(FixturePath("scenes/json/scene.json").string(), {});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->map_id(), "DR_FAKE_Roundabout");
  ASSERT_GE(r->actors_size(), 2);
  const v1::Actor& a = r->actors(0);
  EXPECT_EQ(a.id(), "12");
  EXPECT_EQ(a.type(), v1::ACTOR_TYPE_VEHICLE);
  EXPECT_DOUBLE_EQ(a.length(), 4.5);
  ASSERT_EQ(a.states_size(), 3);
  EXPECT_EQ(a.states(1).timestamp_us(), 100000);
  EXPECT_DOUBLE_EQ(a.states(1).heading(), 0.1);
  EXPECT_TRUE(a.states(1).has_vx());
  EXPECT_EQ(r->actors(1).type(), v1::ACTOR_TYPE_PEDESTRIAN);
  EXPECT_EQ(r->target_actor_ids_size(), 0);
  SceneFileOptions focal;
  focal.focal_only = true;
  focal.map_id = "other";
  auto f = ReadSceneFile(FixturePath("scenes/json/scene.json").string(), focal);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->map_id(), "other");
  ASSERT_EQ(f->target_actor_ids_size(), 1);
  EXPECT_EQ(f->target_actor_ids(0), "12");
}

TEST(SceneFile, TheDemoSceneIsTwentyStatesPerActor) {
  auto r = ReadSceneFile(SourcePath("client/examples/demo_intersection_scene.json").string(), {});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->map_id(), "demo_intersection");
  EXPECT_EQ(r->reference_time_us(), 1900000);
  EXPECT_EQ(r->actors_size(), 5);
  for (const v1::Actor& a : r->actors()) EXPECT_EQ(a.states_size(), 20) << a.id();
}

TEST(SceneFile, GzipFilesAreInflated) {
  const auto dir = testing::MakeTempDir("scene_gz");
  const std::string gz = (dir / "scene.json.gz").string();
  const std::string cmd =
      "gzip -c " + SourcePath("client/examples/demo_intersection_scene.json").string() + " > " + gz;
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  auto r = ReadSceneFile(gz, {});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->actors_size(), 5);
}

TEST(SceneFile, PresentTimeCutsTheWindow) {
  SceneFileOptions o;
  o.at = 1.0;
  o.history_seconds = 0.5;
  auto r = ReadSceneFile(SourcePath("client/examples/demo_intersection_scene.json").string(), o);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->reference_time_us(), 1000000);
  for (const v1::Actor& a : r->actors()) {
    ASSERT_EQ(a.states_size(), 6) << a.id();  // 0.5 .. 1.0 s.
    EXPECT_EQ(a.states(0).timestamp_us(), 500000);
    EXPECT_EQ(a.states(5).timestamp_us(), 1000000);
  }
}

TEST(SceneFile, InteractionCsv) {
  const std::string path =
      FixturePath("scenes/interaction/DR_FAKE_Roundabout/vehicle_tracks_900.csv").string();
  auto r = ReadSceneFile(path, {});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->map_id(), "DR_FAKE_Roundabout");  // The parent folder.
  ASSERT_GE(r->actors_size(), 1);
  EXPECT_EQ(r->actors(0).id(), "1");
  EXPECT_EQ(r->actors(0).type(), v1::ACTOR_TYPE_VEHICLE);
  EXPECT_DOUBLE_EQ(r->actors(0).width(), 1.8);
  EXPECT_EQ(r->reference_time_us(), 2000000);  // First timestamp 0.1 s + 1.9 s.
  for (const v1::Actor& a : r->actors()) {
    for (int k = 1; k < a.states_size(); ++k) {
      EXPECT_GT(a.states(k).timestamp_us(), a.states(k - 1).timestamp_us());
    }
  }
}

TEST(SceneFile, Argoverse1Csv) {
  SceneFileOptions o;
  o.focal_only = true;
  o.at = 0.2;
  auto r = ReadSceneFile(FixturePath("scenes/argoverse1/900.csv").string(), o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->map_id(), "PIT_lane_centerlines");
  ASSERT_EQ(r->target_actor_ids_size(), 1);
  EXPECT_EQ(r->target_actor_ids(0), "00000000-0000-0000-0000-000000000001");
  EXPECT_EQ(r->reference_time_us(), 200000);
  EXPECT_EQ(r->actors(0).states(0).timestamp_us(), 0);
  EXPECT_EQ(r->actors(0).states(1).timestamp_us(), 100000);  // Sweep index x 0.1 s.
}

TEST(SceneFile, Errors) {
  EXPECT_TRUE(absl::IsNotFound(ReadSceneFile("/nonexistent.json", {}).status()));
  EXPECT_FALSE(SceneToRequest("{\"format\": \"other\"}", "x.json", {}).ok());
  EXPECT_FALSE(SceneToRequest("{broken", "x.json", {}).ok());
  EXPECT_FALSE(SceneToRequest("a,b,c\n1,2,3\n", "x.csv", {}).ok());
  EXPECT_FALSE(SceneToRequest("", "x.csv", {}).ok());
  const auto no_map =
      SceneToRequest("track_id,timestamp_ms,agent_type,x,y\n1,100,car,0,0\n", "tracks.csv", {});
  EXPECT_FALSE(no_map.ok());
  EXPECT_NE(no_map.status().message().find("--map-id"), std::string::npos);
  EXPECT_EQ(ActorTypeFromName("Truck"), v1::ACTOR_TYPE_TRUCK);
  EXPECT_EQ(ActorTypeFromName("tank"), v1::ACTOR_TYPE_UNKNOWN);
}

TEST(SceneFile, DuplicateTimestampsAndUnsortedStatesAreCleaned) {
  const std::string csv =
      "track_id,timestamp_ms,agent_type,x,y\n"
      "7,300,car,3,0\n7,100,car,1,0\n7,200,car,2,0\n7,200,car,9,9\n";
  SceneFileOptions o;
  o.map_id = "m";
  auto r = SceneToRequest(csv, "t.csv", o);
  ASSERT_TRUE(r.ok()) << r.status();
  // Sorted, and of the two states at 0.2 s the first in file order is kept.
  ASSERT_EQ(r->actors(0).states_size(), 3);
  EXPECT_EQ(r->actors(0).states(0).timestamp_us(), 100000);
  EXPECT_DOUBLE_EQ(r->actors(0).states(1).x(), 2.0);
  EXPECT_EQ(r->actors(0).states(2).timestamp_us(), 300000);
}

}  // namespace
}  // namespace lanercnn::client
