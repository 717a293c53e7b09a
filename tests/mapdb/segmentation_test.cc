#include "lanercnn/mapdb/segmentation.h"

#include <cmath>
#include <numbers>

#include "gtest/gtest.h"
#include "mapdb/test_maps.h"

namespace lanercnn::mapdb {
namespace {

TEST(ResampleUniformTest, SplitsIntoEqualPiecesNearestToSpacing) {
  const Polyline line = {{0, 0}, {3, 0}, {3, 7.4}};  // length 10.4
  const Polyline out = ResampleUniform(line, 1.0);
  ASSERT_EQ(out.size(), 11u);  // round(10.4) = 10 pieces
  EXPECT_EQ(out.front(), line.front());
  EXPECT_EQ(out.back(), line.back());
  // Pieces before the corner are exact; the corner piece is a chord.
  for (size_t i = 1; i <= 2; ++i) {
    EXPECT_NEAR(std::hypot(out[i].x - out[i - 1].x, out[i].y - out[i - 1].y), 1.04, 1e-9);
  }
  // The chord across the corner shortens the resampled line slightly.
  EXPECT_NEAR(PolylineLength(out), 10.4, 0.15);
}

TEST(ResampleUniformTest, ShortLaneIsOnePiece) {
  const Polyline out = ResampleUniform({{0, 0}, {0.3, 0}}, 1.0);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_DOUBLE_EQ(out[1].x, 0.3);
}

TEST(AngleDifferenceTest, WrapsAroundPi) {
  EXPECT_NEAR(AngleDifference(3.1, -3.1), 2 * std::numbers::pi - 6.2, 1e-12);
  EXPECT_NEAR(AngleDifference(0.0, std::numbers::pi), std::numbers::pi, 1e-12);
  EXPECT_NEAR(AngleDifference(0.5, -0.5), 1.0, 1e-12);
}

TEST(SegmentLaneGraphTest, NodesAreContiguousPerLane) {
  const LaneGraph g = testing::MakeSmallGraph();
  const SegmentedLaneGraph s = SegmentLaneGraph(g);
  ASSERT_EQ(s.lane_first_segment.size(), g.lanes.size() + 1);
  EXPECT_EQ(s.segment_count(0), 10);
  EXPECT_EQ(s.segment_count(1), 10);
  EXPECT_EQ(s.segment_count(2), 20);
  for (int32_t lane = 0; lane < 5; ++lane) {
    for (int32_t i = s.lane_first_segment[lane]; i < s.lane_first_segment[lane + 1]; ++i) {
      EXPECT_EQ(s.segments[i].lane, lane);
      EXPECT_EQ(s.segments[i].index_in_lane, i - s.lane_first_segment[lane]);
    }
  }
}

TEST(SegmentLaneGraphTest, LeftNodesFollowLaneGcnRule) {
  const LaneGraph g = testing::MakeSmallGraph();
  const SegmentedLaneGraph s = SegmentLaneGraph(g);
  // Node 3 of lane a (centre x=3.5) links to the nearest node of lane c (x=3.5).
  const Segment& a3 = s.segments[s.lane_first_segment[0] + 3];
  ASSERT_GE(a3.left, 0);
  const Segment& target = s.segments[a3.left];
  EXPECT_EQ(target.lane, 2);
  EXPECT_NEAR(target.center().x, 3.5, 1e-9);
  // c's right neighbour is a; its candidates widen to a's successors b and e,
  // so c's node at x=18.5 links to b's node at x=18.5 (3.5 m away).
  const Segment& c18 = s.segments[s.lane_first_segment[2] + 18];
  ASSERT_GE(c18.right, 0);
  EXPECT_EQ(s.segments[c18.right].lane, 1);
  EXPECT_NEAR(s.segments[c18.right].center().x, 18.5, 1e-9);
  // At x=15.5 the nearest candidate is the end of the turning lane e, about
  // 60 degrees off: LaneGCN takes the nearest node, then filters, so no edge.
  const Segment& c15 = s.segments[s.lane_first_segment[2] + 15];
  EXPECT_EQ(c15.right, -1);
  // The opposite-direction neighbour d never becomes a node edge.
  for (int32_t i = s.lane_first_segment[2]; i < s.lane_first_segment[3]; ++i) {
    EXPECT_EQ(s.segments[i].left, -1) << "node " << i;
  }
  // Lanes without a right neighbour relation get no right edges.
  for (int32_t i = s.lane_first_segment[0]; i < s.lane_first_segment[1]; ++i) {
    EXPECT_EQ(s.segments[i].right, -1);
  }
}

TEST(SegmentLaneGraphTest, DistanceAndAngleThresholdsApply) {
  LaneGraph g;
  Lane a, far, skew;
  a.source_id = "a";
  a.centerline = {{0, 0}, {10, 0}};
  far.source_id = "far";
  far.centerline = {{0, 6.5}, {10, 6.5}};  // 6.5 m away: beyond cross distance
  skew.source_id = "skew";
  skew.centerline = {{0, 1}, {5, 7}};      // ~50 degrees off
  g.lanes = {a, far, skew};
  g.relations = {{0, 1, LaneRelationType::kLeft, true, false},
                 {0, 2, LaneRelationType::kRight, true, false}};
  const SegmentedLaneGraph s = SegmentLaneGraph(g);
  for (int32_t i = s.lane_first_segment[0]; i < s.lane_first_segment[1]; ++i) {
    EXPECT_EQ(s.segments[i].left, -1);
    EXPECT_EQ(s.segments[i].right, -1);
  }
}

}  // namespace
}  // namespace lanercnn::mapdb
