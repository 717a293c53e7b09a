// LaneIndex: exact box and circle queries on stored centrelines through the
// R-tree (equal to a scan of every lane), and links both ways.
#include "lanercnn/mapdb/lane_index.h"

#include <algorithm>
#include <random>

#include "gtest/gtest.h"
#include "mapdb/test_maps.h"

namespace lanercnn::mapdb {
namespace {

TEST(LaneIndexTest, GeometryHelpers) {
  const Polyline line = {{0, 0}, {10, 0}, {10, 10}};
  EXPECT_DOUBLE_EQ(DistanceToPolyline({5, 3}, line), 3.0);
  EXPECT_DOUBLE_EQ(DistanceToPolyline({12, 5}, line), 2.0);
  EXPECT_TRUE(PolylineIntersectsBox(line, {4, -1, 6, 1}));
  EXPECT_TRUE(PolylineIntersectsBox(line, {9, 4, 11, 6}));
  EXPECT_FALSE(PolylineIntersectsBox(line, {2, 2, 8, 8}));  // Inside the bend, touching nothing.
  EXPECT_TRUE(PolylineIntersectsBox({{-5, 5}, {5, -5}}, {-1, -1, 1, 1}));  // Crosses through.
  EXPECT_EQ(DistanceToPolyline({0, 0}, {}), INFINITY);
}

TEST(LaneIndexTest, QueriesAndLinks) {
  const LaneIndex index("m", 3, testing::MakeSmallGraph());
  EXPECT_EQ(index.map_id(), "m");
  EXPECT_EQ(index.version(), 3);
  double total = 0;
  for (const Lane& l : index.graph().lanes) total += PolylineLength(l.centerline);
  EXPECT_NEAR(index.total_length(), total, 1e-9);
  EXPECT_GT(total, 60.0);
  EXPECT_EQ(index.InBox({11, -1, 12, 0.5}), (std::vector<int32_t>{1, 4}));  // b and e.
  const auto near = index.InCircle({5, 1}, 2.6);
  ASSERT_EQ(near.size(), 2u);
  EXPECT_EQ(near[0].first, 0);  // a at 1 m, then c at 2.5 m.
  EXPECT_DOUBLE_EQ(near[0].second, 1.0);
  EXPECT_EQ(near[1].first, 2);
  EXPECT_DOUBLE_EQ(index.length(0), 10.0);
  EXPECT_EQ(index.successors(0).size(), 2u);
  ASSERT_EQ(index.predecessors(1).size(), 1u);  // b's predecessor from a's successor relation.
  EXPECT_EQ(index.predecessors(1)[0].lane, 0);
  ASSERT_EQ(index.left_neighbors(2).size(), 1u);
  EXPECT_FALSE(index.left_neighbors(2)[0].same_direction);  // d drives the other way.
}

// The R-tree only narrows the candidates: on many random lanes and queries
// the answers equal a scan of every lane.
TEST(LaneIndexTest, TreeQueriesEqualAScanOfEveryLane) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> at(-500.0, 500.0), step(-20.0, 20.0);
  LaneGraph graph;
  for (int i = 0; i < 400; ++i) {
    Lane lane;
    lane.source_id = std::to_string(i);
    Point2 p{at(rng), at(rng)};
    for (int k = 0; k < 1 + i % 5; ++k) {
      lane.centerline.push_back(p);
      p = {p.x + step(rng), p.y + step(rng)};
    }
    graph.lanes.push_back(lane);
  }
  const LaneGraph copy = graph;
  const LaneIndex index("random", 1, std::move(graph));
  for (int q = 0; q < 200; ++q) {
    const Point2 c{at(rng), at(rng)};
    const double r = 5.0 + std::abs(step(rng)) * 3;
    std::vector<std::pair<int32_t, double>> scan;
    std::vector<int32_t> scan_box;
    const Box2 box = Box2::Around(c, r);
    for (size_t i = 0; i < copy.lanes.size(); ++i) {
      const double d = DistanceToPolyline(c, copy.lanes[i].centerline);
      if (d <= r) scan.emplace_back(static_cast<int32_t>(i), d);
      if (PolylineIntersectsBox(copy.lanes[i].centerline, box)) {
        scan_box.push_back(static_cast<int32_t>(i));
      }
    }
    std::sort(scan.begin(), scan.end(), [](const auto& a, const auto& b) {
      return a.second != b.second ? a.second < b.second : a.first < b.first;
    });
    EXPECT_EQ(index.InCircle(c, r), scan) << q;
    EXPECT_EQ(index.InBox(box), scan_box) << q;
  }
}

}  // namespace
}  // namespace lanercnn::mapdb
