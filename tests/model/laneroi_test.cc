#include "lanercnn/model/laneroi.h"

#include <set>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/map_store.h"
#include "mapdb/test_maps.h"
#include "test_support.h"

namespace lanercnn::model {
namespace {

using mapdb::Point2;

class LaneRoiTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto dir = lanercnn::testing::MakeTempDir("laneroi_test");
    auto store = mapdb::MapStore::Open((dir / "maps.db").string());
    ASSERT_TRUE(store.ok()) << store.status();
    mapdb::IngestRequest req;
    req.map_id = "small";
    req.source_name = "small";
    ASSERT_TRUE((*store)->Ingest(req, lanercnn::testing::MakeSmallGraph()).ok());
    auto region = (*store)->LoadRegion("small", {-50, -50, 70, 60});
    ASSERT_TRUE(region.ok()) << region.status();
    region_ = std::make_unique<mapdb::RegionGraph>(std::move(*region));
  }
  // Source ids of the lanes an RoI touches.
  std::set<std::string> Lanes(const LaneRoi& roi) const {
    std::set<std::string> out;
    for (int32_t node : roi.nodes) out.insert(region_->lanes()[region_->segments()[node].lane].source_id);
    return out;
  }
  // Eastbound on lane a from x=0 to x=3.8 at 2 m/s (20 steps).
  static ActorHistory Eastbound(double speed) {
    ActorHistory h;
    for (int i = 0; i < 20; ++i) h.positions.push_back({0.2 * i, 0.1});
    h.present_heading = 0.0;
    h.speed_mps = speed;
    return h;
  }
  std::unique_ptr<mapdb::RegionGraph> region_;
};

TEST_F(LaneRoiTest, CollectsSuccessorsPredecessorsAndNeighbours) {
  LaneRoiBuilder builder(*region_);
  auto roi = builder.Build(Eastbound(5.0), {});
  ASSERT_TRUE(roi.ok()) << roi.status();
  EXPECT_DOUBLE_EQ(roi->range_m, 5.0 * 3.0 + 20.0);
  // a (the past), b and e (successors), c (left neighbour of a and b); never
  // the westbound d, whose neighbour relation to c is opposite-direction.
  EXPECT_THAT(Lanes(*roi), ::testing::ElementsAre("a", "b", "c", "e"));
  ASSERT_FALSE(roi->seeds.empty());
  for (int32_t s : roi->seeds) {
    EXPECT_EQ(region_->lanes()[region_->segments()[roi->nodes[s]].lane].source_id, "a");
  }
}

TEST_F(LaneRoiTest, RangeGrowsWithSpeed) {
  LaneRoiBuilder builder(*region_);
  ActorHistory slow = Eastbound(0.0);
  slow.positions = {{0.5, 0.0}};  // seen once, at the start of a
  auto short_roi = builder.Build(slow, {.horizon_s = 3.0, .buffer_m = 5.0});
  ASSERT_TRUE(short_roi.ok());
  // D = 5 m: a's first node plus 5 more along a; c's neighbours of those.
  EXPECT_THAT(Lanes(*short_roi), ::testing::ElementsAre("a", "c"));
  double max_x = -1;
  for (int32_t node : short_roi->nodes) max_x = std::max(max_x, region_->segments()[node].end.x);
  EXPECT_NEAR(max_x, 6.0, 1e-9);
  auto long_roi = builder.Build(Eastbound(10.0), {});
  ASSERT_TRUE(long_roi.ok());
  EXPECT_GT(long_roi->size(), short_roi->size());
}

TEST_F(LaneRoiTest, RelationsAreRecomputedOnTheSubGraph) {
  LaneRoiBuilder builder(*region_);
  auto roi = builder.Build(Eastbound(5.0), {});
  ASSERT_TRUE(roi.ok());
  const int32_t n = roi->size();
  // Every local hop-1 edge is a region edge between the mapped nodes.
  std::set<std::pair<int32_t, int32_t>> region_suc;
  for (size_t e = 0; e < region_->suc(0).size(); ++e) {
    region_suc.insert({region_->suc(0).u[e], region_->suc(0).v[e]});
  }
  for (size_t e = 0; e < roi->suc[0].size(); ++e) {
    ASSERT_LT(roi->suc[0].u[e], n);
    EXPECT_TRUE(region_suc.count({roi->nodes[roi->suc[0].u[e]], roi->nodes[roi->suc[0].v[e]]}));
  }
  // Hop 2 = boolean square of hop 1 on the RoI's own nodes.
  std::vector<std::set<int32_t>> a(n);
  for (size_t e = 0; e < roi->suc[0].size(); ++e) a[roi->suc[0].u[e]].insert(roi->suc[0].v[e]);
  std::set<std::pair<int32_t, int32_t>> squared, got;
  for (int32_t u = 0; u < n; ++u)
    for (int32_t w : a[u])
      for (int32_t v : a[w]) squared.insert({u, v});
  for (size_t e = 0; e < roi->suc[1].size(); ++e) got.insert({roi->suc[1].u[e], roi->suc[1].v[e]});
  EXPECT_EQ(got, squared);
  EXPECT_EQ(roi->pre[1].size(), roi->suc[1].size());
  EXPECT_GT(roi->left.size(), 0u);
}

TEST_F(LaneRoiTest, HeadingDecidesBetweenOverlappingDirections) {
  LaneRoiBuilder builder(*region_);
  // Westbound at y = 5.4: nearer to d (y=7, 1.6 m) than... the heading picks d.
  ActorHistory west;
  for (int i = 0; i < 10; ++i) west.positions.push_back({15.0 - 0.5 * i, 5.4});
  west.present_heading = 3.14159;
  west.speed_mps = 5.0;
  auto roi = builder.Build(west, {});
  ASSERT_TRUE(roi.ok());
  for (int32_t s : roi->seeds) {
    EXPECT_EQ(region_->lanes()[region_->segments()[roi->nodes[s]].lane].source_id, "d");
  }
  // The same positions driven eastbound associate with c (1.9 m away).
  ActorHistory east = west;
  std::reverse(east.positions.begin(), east.positions.end());
  east.present_heading = 0.0;
  auto roi_east = builder.Build(east, {});
  ASSERT_TRUE(roi_east.ok());
  for (int32_t s : roi_east->seeds) {
    EXPECT_EQ(region_->lanes()[region_->segments()[roi_east->nodes[s]].lane].source_id, "c");
  }
}

TEST_F(LaneRoiTest, OffMapAndEmptyHistoriesGiveReasons) {
  LaneRoiBuilder builder(*region_);
  ActorHistory far;
  far.positions = {{40, 40}};
  auto off = builder.Build(far, {});
  EXPECT_EQ(off.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(off.status().message()), ::testing::HasSubstr("off map"));
  EXPECT_EQ(builder.Build(ActorHistory{}, {}).status().code(), absl::StatusCode::kInvalidArgument);
  auto capped = builder.Build(Eastbound(5.0), {.max_nodes = 10});
  EXPECT_EQ(capped.status().code(), absl::StatusCode::kResourceExhausted);
}

}  // namespace
}  // namespace lanercnn::model
