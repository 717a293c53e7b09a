// A small scene on the hand-made test map for the network / engine tests:
// the map and the actors moved together by a rigid motion.
#ifndef LANERCNN_TESTS_MODEL_MODEL_TEST_SCENE_H_
#define LANERCNN_TESTS_MODEL_MODEL_TEST_SCENE_H_

#include <cmath>
#include <memory>
#include <string>

#include "gtest/gtest.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/scenes/windows.h"
#include "mapdb/test_maps.h"
#include "test_support.h"

namespace lanercnn::testing {

struct RigidMotion {
  double angle = 0.0;
  double tx = 0.0;
  double ty = 0.0;
  mapdb::Point2 Apply(double x, double y) const {
    const double c = std::cos(angle), s = std::sin(angle);
    return {c * x - s * y + tx, s * x + c * y + ty};
  }
  mapdb::Point2 Invert(double x, double y) const {
    const double c = std::cos(angle), s = std::sin(angle);
    const double dx = x - tx, dy = y - ty;
    return {c * dx + s * dy, -s * dx + c * dy};
  }
};

inline mapdb::LaneGraph MovedSmallGraph(const RigidMotion& m) {
  mapdb::LaneGraph g = MakeSmallGraph();
  for (mapdb::Lane& lane : g.lanes) {
    for (mapdb::Point2& p : lane.centerline) p = m.Apply(p.x, p.y);
  }
  return g;
}

// Four actors: "east" on lane a at 5 m/s, "left" on lane c at 3 m/s, "west"
// on lane d at 4 m/s (no recorded heading), "far" 100 m off the map, and
// "once" seen only at the present step on lane b. Steps: 20 past + 30 future.
inline scenes::Window MovedScene(const RigidMotion& m) {
  scenes::Window w;
  w.id = "scene@19";
  w.map_id = "m";
  w.past_steps = 20;
  w.future_steps = 30;
  w.dt = 0.1;
  auto add = [&](const char* id, double x0, double y0, double vx, double vy, bool heading,
                 int first_valid) {
    scenes::WindowTrack t;
    t.id = id;
    t.type = scenes::ActorType::kVehicle;
    t.steps.resize(50);
    for (int i = first_valid; i < 20; ++i) {
      const double tt = (i - 19) * 0.1;
      const mapdb::Point2 p = m.Apply(x0 + vx * tt, y0 + vy * tt);
      t.steps[i].valid = true;
      t.steps[i].x = p.x;
      t.steps[i].y = p.y;
      if (heading) t.steps[i].heading = std::atan2(vy, vx) + m.angle;
    }
    w.tracks.push_back(t);
  };
  add("east", 6.0, 0.2, 5.0, 0.0, true, 0);
  add("left", 8.0, 3.4, 3.0, 0.0, true, 5);
  add("west", 12.0, 7.1, -4.0, 0.0, false, 0);
  add("far", 100.0, 100.0, 2.0, 1.0, true, 0);
  add("once", 14.0, 0.1, 0.0, 0.0, false, 19);
  w.target_indices = {0, 1, 2, 3, 4};
  return w;
}

inline std::unique_ptr<mapdb::MapStore> StoreWithMovedMap(const RigidMotion& m,
                                                         const std::string& test_name) {
  const auto dir = MakeTempDir(test_name);
  auto store = mapdb::MapStore::Open((dir / "m.db").string());
  EXPECT_TRUE(store.ok()) << store.status();
  mapdb::IngestRequest req;
  req.map_id = "m";
  req.source_name = "m";
  EXPECT_TRUE((*store)->Ingest(req, MovedSmallGraph(m)).ok());
  return std::move(*store);
}

}  // namespace lanercnn::testing

#endif  // LANERCNN_TESTS_MODEL_MODEL_TEST_SCENE_H_
