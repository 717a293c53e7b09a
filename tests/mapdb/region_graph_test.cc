#include "lanercnn/mapdb/region_graph.h"

#include <numbers>
#include <set>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/map_store.h"
#include "mapdb/test_maps.h"
#include "test_support.h"

namespace lanercnn::mapdb {
namespace {

using Pairs = std::set<std::pair<int32_t, int32_t>>;

Pairs ToPairs(const NodeEdges& e) {
  Pairs p;
  for (size_t i = 0; i < e.size(); ++i) p.insert({e.u[i], e.v[i]});
  return p;
}

class RegionGraphTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto dir = lanercnn::testing::MakeTempDir("region_graph_test");
    auto store = MapStore::Open((dir / "maps.db").string());
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
    IngestRequest req;
    req.map_id = "small";
    req.source_name = "small";
    ASSERT_TRUE(store_->Ingest(req, testing::MakeSmallGraph()).ok());
  }
  RegionGraph Load(const Box2& box, RegionOptions options = {}) {
    auto region = store_->LoadRegion("small", box, options);
    EXPECT_TRUE(region.ok()) << region.status();
    return std::move(*region);
  }
  // Region index of lane `source_id`'s node `k`.
  static int32_t Node(const RegionGraph& g, const std::string& source_id, int k) {
    for (const RegionLane& lane : g.lanes()) {
      if (lane.source_id == source_id) return lane.segments.at(k);
    }
    return -1;
  }
  std::unique_ptr<MapStore> store_;
};

TEST_F(RegionGraphTest, HopOneFollowsLanesAndLaneEnds) {
  const RegionGraph g = Load({-1, -1, 21, 8});
  ASSERT_EQ(g.segments().size(), 67u);
  const Pairs suc = ToPairs(g.suc(0));
  EXPECT_TRUE(suc.count({Node(g, "a", 0), Node(g, "a", 1)}));
  EXPECT_TRUE(suc.count({Node(g, "a", 9), Node(g, "b", 0)}));
  EXPECT_TRUE(suc.count({Node(g, "a", 9), Node(g, "e", 0)}));
  EXPECT_FALSE(suc.count({Node(g, "b", 9), Node(g, "c", 0)}));
  // 4 in-lane chains (9 + 9 + 19 + 19 + 6 edges) plus the 2 lane-end edges.
  EXPECT_EQ(suc.size(), 9u + 9u + 19u + 19u + 6u + 2u);
}

TEST_F(RegionGraphTest, DilatedScalesMatchDenseBooleanPowers) {
  const RegionGraph g = Load({-1, -1, 21, 8});
  const size_t n = g.segments().size();
  std::vector<std::vector<char>> a(n, std::vector<char>(n, 0));
  for (const auto& [u, v] : ToPairs(g.suc(0))) a[u][v] = 1;
  auto multiply = [n](const auto& x, const auto& y) {
    std::vector<std::vector<char>> z(n, std::vector<char>(n, 0));
    for (size_t i = 0; i < n; ++i)
      for (size_t k = 0; k < n; ++k)
        if (x[i][k])
          for (size_t j = 0; j < n; ++j) z[i][j] |= y[k][j];
    return z;
  };
  auto power = a;
  for (int scale = 0; scale < kNumScales; ++scale) {
    if (scale > 0) power = multiply(power, power);
    Pairs dense, dense_t;
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j)
        if (power[i][j]) {
          dense.insert({int32_t(i), int32_t(j)});
          dense_t.insert({int32_t(j), int32_t(i)});
        }
    EXPECT_EQ(ToPairs(g.suc(scale)), dense) << "scale " << scale;
    EXPECT_EQ(ToPairs(g.pre(scale)), dense_t) << "scale " << scale;
  }
  // Hop 16 from a's first node reaches b's node 6 (10 + 6) and nothing in e (7 nodes).
  const Pairs s16 = ToPairs(g.suc(4));
  EXPECT_TRUE(s16.count({Node(g, "a", 0), Node(g, "b", 6)}));
  EXPECT_FALSE(g.suc(5).size() > 0 && ToPairs(g.suc(5)).count({Node(g, "a", 0), Node(g, "b", 6)}));
}

TEST_F(RegionGraphTest, LeftRightComeFromStoredNodeNeighbours) {
  const RegionGraph g = Load({-1, -1, 21, 8});
  const Pairs left = ToPairs(g.left());
  EXPECT_TRUE(left.count({Node(g, "a", 3), Node(g, "c", 3)}));
  EXPECT_TRUE(left.count({Node(g, "b", 5), Node(g, "c", 15)}));
  for (const auto& [u, v] : left) {
    EXPECT_NE(g.lanes()[g.segments()[u].lane].source_id, "c") << "c's left is opposite";
  }
  EXPECT_TRUE(ToPairs(g.right()).count({Node(g, "c", 18), Node(g, "b", 8)}));
}

TEST_F(RegionGraphTest, PartialRegionKeepsOnlyEdgesInside) {
  const RegionGraph g = Load({12.2, -0.5, 20.5, 0.5});  // part of lane b only
  for (const RegionSegment& s : g.segments()) {
    EXPECT_EQ(g.lanes()[s.lane].source_id, "b");
  }
  EXPECT_EQ(g.segments().size(), 8u);  // nodes [12,13] .. [19,20]
  EXPECT_EQ(g.suc(0).size(), 7u);
  const RegionGraph whole = Load({12.2, -0.5, 20.5, 0.5}, {.whole_lanes = true});
  EXPECT_EQ(whole.segments().size(), 10u);
  EXPECT_EQ(whole.suc(0).size(), 9u);
}

TEST_F(RegionGraphTest, NearestRespectsHeadingFilter) {
  const RegionGraph g = Load({-1, -1, 21, 8});
  // (5.5, 5.4) is 1.6 m from westbound d and 1.9 m from eastbound c.
  const Point2 p{5.5, 5.4};
  auto any = g.Nearest(p, 3);
  ASSERT_EQ(any.size(), 3u);
  EXPECT_EQ(g.lanes()[g.segments()[any[0]].lane].source_id, "d");
  EXPECT_NEAR(g.DistanceTo(any[0], p), 1.6, 1e-9);
  EXPECT_LE(g.DistanceTo(any[0], p), g.DistanceTo(any[1], p));
  EXPECT_LE(g.DistanceTo(any[1], p), g.DistanceTo(any[2], p));
  auto east = g.Nearest(p, 1, 0.0, std::numbers::pi / 4);
  ASSERT_EQ(east.size(), 1u);
  EXPECT_EQ(g.lanes()[g.segments()[east[0]].lane].source_id, "c");
  EXPECT_NEAR(g.DistanceTo(east[0], p), 1.9, 1e-9);
  EXPECT_THAT(g.InBox({4.2, 6.5, 4.8, 7.5}), ::testing::SizeIs(1));
}

}  // namespace
}  // namespace lanercnn::mapdb
