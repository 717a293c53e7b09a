// LaneIndex: exact box and circle queries on stored centrelines, and lanes
// with predecessors derived from successors.
#include "lanercnn/server/lane_index.h"

#include "gtest/gtest.h"
#include "mapdb/test_maps.h"

namespace lanercnn::server {
namespace {

TEST(LaneIndex, GeometryHelpers) {
  const mapdb::Polyline line = {{0, 0}, {10, 0}, {10, 10}};
  EXPECT_DOUBLE_EQ(DistanceToPolyline({5, 3}, line), 3.0);
  EXPECT_DOUBLE_EQ(DistanceToPolyline({12, 5}, line), 2.0);
  EXPECT_TRUE(PolylineIntersectsBox(line, {4, -1, 6, 1}));
  EXPECT_TRUE(PolylineIntersectsBox(line, {9, 4, 11, 6}));
  EXPECT_FALSE(PolylineIntersectsBox(line, {2, 2, 8, 8}));  // Inside the bend, touching nothing.
  EXPECT_TRUE(PolylineIntersectsBox({{-5, 5}, {5, -5}}, {-1, -1, 1, 1}));  // Crosses through.
}

TEST(LaneIndex, QueriesAndLanes) {
  const LaneIndex index("m", 3, testing::MakeSmallGraph());
  EXPECT_EQ(index.version(), 3);
  double total = 0;
  for (const mapdb::Lane& l : index.graph().lanes) total += mapdb::PolylineLength(l.centerline);
  EXPECT_NEAR(index.total_length(), total, 1e-9);
  EXPECT_GT(total, 60.0);
  EXPECT_EQ(index.InBox({11, -1, 12, 0.5}), (std::vector<int32_t>{1, 4}));  // b and e.
  const auto near = index.InCircle({5, 1}, 2.6);
  ASSERT_EQ(near.size(), 2u);
  EXPECT_EQ(near[0].first, 0);  // a at 1 m, then c at 2.5 m.
  EXPECT_DOUBLE_EQ(near[0].second, 1.0);
  EXPECT_EQ(near[1].first, 2);

  const v1::Lane a = index.ToProto(0, false);
  EXPECT_EQ(a.source_id(), "a");
  EXPECT_EQ(a.successors_size(), 2);
  EXPECT_EQ(a.left_neighbors_size(), 1);
  EXPECT_DOUBLE_EQ(a.length(), 10.0);
  const v1::Lane b = index.ToProto(1, true);
  ASSERT_EQ(b.predecessors_size(), 1);
  EXPECT_EQ(b.predecessors(0).lane_id(), 0);
  EXPECT_TRUE(b.predecessors(0).same_direction());
  const v1::Lane c = index.ToProto(2, false);
  ASSERT_EQ(c.left_neighbors_size(), 1);
  EXPECT_FALSE(c.left_neighbors(0).same_direction());  // d drives the other way.
  const v1::Lane e = index.ToProto(4, false);
  EXPECT_EQ(e.attributes().turn_direction(), v1::TURN_DIRECTION_LEFT);
  EXPECT_DOUBLE_EQ(e.attributes().speed_limit_mps(), 8.0);
}

}  // namespace
}  // namespace lanercnn::server
