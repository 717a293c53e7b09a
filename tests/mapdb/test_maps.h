// Small hand-made lane graphs shared by the mapdb tests.
#ifndef LANERCNN_TESTS_MAPDB_TEST_MAPS_H_
#define LANERCNN_TESTS_MAPDB_TEST_MAPS_H_

#include "lanercnn/mapdb/lane_graph.h"

namespace lanercnn::testing {

// Lanes (index: source id):
//   0 "a": (0,0) -> (10,0)        eastbound
//   1 "b": (10,0) -> (20,0)       eastbound, successor of a
//   2 "c": (0,3.5) -> (20,3.5)    eastbound, left neighbour of a and b
//   3 "d": (20,7) -> (0,7)        westbound, opposite-direction neighbour of c
//   4 "e": (10,0) -> (15,5)       eastbound turning left, successor of a
inline mapdb::LaneGraph MakeSmallGraph() {
  using mapdb::Lane;
  using mapdb::LaneRelation;
  using mapdb::LaneRelationType;
  mapdb::LaneGraph g;
  auto lane = [](const char* id, mapdb::Polyline line) {
    Lane l;
    l.source_id = id;
    l.centerline = std::move(line);
    l.attributes.lane_type = mapdb::LaneType::kVehicle;
    return l;
  };
  g.lanes.push_back(lane("a", {{0, 0}, {5, 0}, {10, 0}}));
  g.lanes.push_back(lane("b", {{10, 0}, {20, 0}}));
  g.lanes.push_back(lane("c", {{0, 3.5}, {20, 3.5}}));
  g.lanes.push_back(lane("d", {{20, 7}, {0, 7}}));
  g.lanes.push_back(lane("e", {{10, 0}, {12.5, 1}, {15, 5}}));
  g.lanes[4].attributes.turn = mapdb::TurnDirection::kLeft;
  g.lanes[4].attributes.speed_limit_mps = 8.0;
  g.relations = {
      {0, 1, LaneRelationType::kSuccessor, true, false},
      {0, 4, LaneRelationType::kSuccessor, true, false},
      {0, 2, LaneRelationType::kLeft, true, false},
      {1, 2, LaneRelationType::kLeft, true, false},
      {2, 0, LaneRelationType::kRight, true, false},
      {2, 3, LaneRelationType::kLeft, false, false},
  };
  g.frame.kind = "local";
  g.frame.description = "hand-made test map";
  return g;
}

}  // namespace lanercnn::testing

#endif  // LANERCNN_TESTS_MAPDB_TEST_MAPS_H_
