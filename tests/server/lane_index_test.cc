// LaneToProto: a stored lane as QueryLanes returns it, with predecessors
// derived from successors and boundaries only when asked.
#include "lane_index.h"

#include "gtest/gtest.h"
#include "mapdb/test_maps.h"

namespace lanercnn::server {
namespace {

TEST(LaneIndex, LanesAsTheApiReturnsThem) {
  const mapdb::LaneIndex index("m", 3, testing::MakeSmallGraph());
  const v1::Lane a = LaneToProto(index, 0, false);
  EXPECT_EQ(a.source_id(), "a");
  EXPECT_EQ(a.successors_size(), 2);
  EXPECT_EQ(a.left_neighbors_size(), 1);
  EXPECT_DOUBLE_EQ(a.length(), 10.0);
  EXPECT_EQ(a.left_boundary_size(), 0);
  const v1::Lane b = LaneToProto(index, 1, true);
  ASSERT_EQ(b.predecessors_size(), 1);
  EXPECT_EQ(b.predecessors(0).lane_id(), 0);
  EXPECT_TRUE(b.predecessors(0).same_direction());
  const v1::Lane c = LaneToProto(index, 2, false);
  ASSERT_EQ(c.left_neighbors_size(), 1);
  EXPECT_FALSE(c.left_neighbors(0).same_direction());  // d drives the other way.
  const v1::Lane e = LaneToProto(index, 4, false);
  EXPECT_EQ(e.attributes().turn_direction(), v1::TURN_DIRECTION_LEFT);
  EXPECT_DOUBLE_EQ(e.attributes().speed_limit_mps(), 8.0);
}

}  // namespace
}  // namespace lanercnn::server
