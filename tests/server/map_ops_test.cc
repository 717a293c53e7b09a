// MapOps' IngestMap upload with Autoware projectors: the header's explicit
// projector fields and projector_info_yaml reach the importer, the frame is
// reported in MapInfo.frame, and bad combinations name the header field.
#include "map_ops.h"

#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::server {
namespace {

using ::testing::HasSubstr;

// A lanelet near Tokyo, its nodes in lat/lon (the projectors' test map).
std::string TinyOsm() {
  return lanercnn::testing::ReadTextFile(lanercnn::testing::FixturePath("lanelet2/tokyo_two_lanelets.osm"));
}

class MapOpsProjectorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto dir = testing::MakeTempDir("map_ops_test");
    auto store = mapdb::MapStore::Open((dir / "maps.db").string());
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
    catalog_ = std::make_unique<MapCatalog>(*store_, 0.0);
    regions_ = std::make_unique<RegionCache>(*store_, 16 << 20, 50.0);
    lanes_ = std::make_unique<LaneIndexCache>(*store_, 16 << 20);
    ops_ = std::make_unique<MapOps>(*store_, *catalog_, *regions_, *lanes_, limits_);
  }

  // Uploads TinyOsm() under `header` (map id and file name filled in).
  RpcError Ingest(v1::IngestMapHeader header) {
    header.set_map_id("tiny");
    header.set_file_name("lanelet2_map.osm");
    MapOps::Upload upload(*ops_);
    v1::IngestMapRequest first;
    *first.mutable_header() = header;
    if (RpcError e = upload.Add(first); !e.ok()) return e;
    v1::IngestMapRequest chunk;
    chunk.set_chunk(TinyOsm());
    if (RpcError e = upload.Add(chunk); !e.ok()) return e;
    v1::IngestMapResponse response;
    return upload.Commit([] { return RpcError{}; }, response);
  }

  v1::MapFrame Frame() {
    v1::GetMapRequest r;
    r.set_map_id("tiny");
    v1::MapInfo info;
    EXPECT_TRUE(ops_->Get(r, info).ok());
    return info.frame();
  }

  ServerLimits limits_;
  std::unique_ptr<mapdb::MapStore> store_;
  std::unique_ptr<MapCatalog> catalog_;
  std::unique_ptr<RegionCache> regions_;
  std::unique_ptr<LaneIndexCache> lanes_;
  std::unique_ptr<MapOps> ops_;
};

TEST_F(MapOpsProjectorTest, ProjectorInfoYamlGivesAnMgrsFrame) {
  v1::IngestMapHeader h;
  h.mutable_options()->set_projector_info_yaml(
      "projector_type: MGRS\nvertical_datum: WGS84\nmgrs_grid: 54SUE\n");
  const RpcError e = Ingest(h);
  ASSERT_TRUE(e.ok()) << e.message;
  const v1::MapFrame f = Frame();
  EXPECT_EQ(f.kind(), v1::MAP_FRAME_KIND_MGRS);
  EXPECT_EQ(f.mgrs_grid(), "54SUE");
  EXPECT_EQ(f.utm_zone(), 54);
  EXPECT_EQ(f.vertical_datum(), "WGS84");
}

TEST_F(MapOpsProjectorTest, ExplicitLocalCartesianFields) {
  v1::IngestMapHeader h;
  h.mutable_options()->set_projector(v1::MAP_PROJECTOR_LOCAL_CARTESIAN);
  h.mutable_options()->set_origin_lat(35.68);
  h.mutable_options()->set_origin_lon(139.7);
  h.mutable_options()->set_origin_alt(20.0);
  const RpcError e = Ingest(h);
  ASSERT_TRUE(e.ok()) << e.message;
  const v1::MapFrame f = Frame();
  EXPECT_EQ(f.kind(), v1::MAP_FRAME_KIND_LOCAL_CARTESIAN);
  EXPECT_DOUBLE_EQ(f.origin_alt(), 20.0);
  EXPECT_DOUBLE_EQ(f.origin_lat(), 35.68);
}

TEST_F(MapOpsProjectorTest, BadProjectorOptionsNameTheField) {
  v1::IngestMapHeader both;
  both.mutable_options()->set_projector_info_yaml("projector_type: MGRS\nmgrs_grid: 54SUE\n");
  both.mutable_options()->set_projector(v1::MAP_PROJECTOR_MGRS);
  RpcError e = Ingest(both);
  ASSERT_FALSE(e.ok());
  ASSERT_FALSE(e.violations.empty());
  EXPECT_EQ(e.violations[0].field, "header.options.projector_info_yaml");

  v1::IngestMapHeader bad_yaml;
  bad_yaml.mutable_options()->set_projector_info_yaml("projector_type: MGRS\n");
  e = Ingest(bad_yaml);
  ASSERT_FALSE(e.ok());
  ASSERT_FALSE(e.violations.empty());
  EXPECT_EQ(e.violations[0].field, "header.options.projector_info_yaml");
  EXPECT_THAT(e.violations[0].description, HasSubstr("mgrs_grid: missing"));

  v1::IngestMapHeader bad_grid;
  bad_grid.mutable_options()->set_projector(v1::MAP_PROJECTOR_MGRS);
  bad_grid.mutable_options()->set_mgrs_grid("54SUE1");
  e = Ingest(bad_grid);
  ASSERT_FALSE(e.ok());
  EXPECT_THAT(e.message + (e.violations.empty() ? "" : e.violations[0].description),
              HasSubstr("mgrs_grid: '54SUE1'"));
}

// ---- Versions ----

class MapOpsVersionsTest : public MapOpsProjectorTest {
 protected:
  // Uploads lanelet2/tiny.osm (4 lanes) as the next version of "tiny".
  v1::IngestMapResponse IngestVersion() {
    MapOps::Upload upload(*ops_);
    v1::IngestMapRequest first;
    first.mutable_header()->set_map_id("tiny");
    first.mutable_header()->set_file_name("tiny.osm");
    EXPECT_TRUE(upload.Add(first).ok());
    v1::IngestMapRequest chunk;
    chunk.set_chunk(lanercnn::testing::ReadTextFile(lanercnn::testing::FixturePath("lanelet2/tiny.osm")));
    EXPECT_TRUE(upload.Add(chunk).ok());
    v1::IngestMapResponse response;
    EXPECT_TRUE(upload.Commit([] { return RpcError{}; }, response).ok());
    return response;
  }
  std::vector<int64_t> Versions() {
    v1::ListMapVersionsRequest r;
    r.set_map_id("tiny");
    v1::ListMapVersionsResponse out;
    EXPECT_TRUE(ops_->ListVersions(r, out).ok());
    std::vector<int64_t> versions;
    for (const v1::MapInfo& m : out.versions()) versions.push_back(m.version());
    return versions;
  }
  v1::QueryLanesRequest WholeMap() {
    v1::GetMapRequest get;
    get.set_map_id("tiny");
    v1::MapInfo info;
    EXPECT_TRUE(ops_->Get(get, info).ok());
    v1::QueryLanesRequest q;
    q.set_map_id("tiny");
    *q.mutable_bbox() = info.bounds();
    return q;
  }
};

TEST_F(MapOpsVersionsTest, IngestsKeepThreeVersionsAndReportWhatTheyPruned) {
  for (int i = 1; i <= 3; ++i) {
    const v1::IngestMapResponse r = IngestVersion();
    EXPECT_EQ(r.version(), i);
    EXPECT_EQ(r.previous_version(), i - 1);
    EXPECT_EQ(r.pruned_versions_size(), 0);
  }
  const v1::IngestMapResponse fourth = IngestVersion();
  EXPECT_EQ(fourth.version(), 4);
  ASSERT_EQ(fourth.pruned_versions_size(), 1);
  EXPECT_EQ(fourth.pruned_versions(0), 1);
  EXPECT_EQ(Versions(), (std::vector<int64_t>{4, 3, 2}));

  // Pages, newest first.
  v1::ListMapVersionsRequest r;
  r.set_map_id("tiny");
  r.set_page_size(2);
  v1::ListMapVersionsResponse page;
  ASSERT_TRUE(ops_->ListVersions(r, page).ok());
  ASSERT_EQ(page.versions_size(), 2);
  EXPECT_EQ(page.versions(0).version(), 4);
  EXPECT_GT(page.versions(0).stats().total_lane_length(), 0);
  ASSERT_FALSE(page.next_page_token().empty());
  r.set_page_token(page.next_page_token());
  v1::ListMapVersionsResponse last;
  ASSERT_TRUE(ops_->ListVersions(r, last).ok());
  ASSERT_EQ(last.versions_size(), 1);
  EXPECT_EQ(last.versions(0).version(), 2);
  EXPECT_TRUE(last.next_page_token().empty());
  r.set_map_id("other");
  v1::ListMapVersionsResponse bad;
  RpcError e = ops_->ListVersions(r, bad);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_INVALID_PAGE_TOKEN) << "a token is bound to its map id";
  r.clear_page_token();
  EXPECT_EQ(ops_->ListVersions(r, bad).code, absl::StatusCode::kNotFound);

  // GetMap of a held, a pruned and a bad version.
  v1::GetMapRequest get;
  get.set_map_id("tiny");
  get.set_version(2);
  v1::MapInfo info;
  ASSERT_TRUE(ops_->Get(get, info).ok());
  EXPECT_EQ(info.version(), 2);
  get.set_version(1);
  e = ops_->Get(get, info);
  EXPECT_EQ(e.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_MAP_VERSION_UNAVAILABLE);
  EXPECT_EQ(e.metadata.at("held_versions"), "4,3,2");
  get.set_version(0);
  EXPECT_EQ(ops_->Get(get, info).code, absl::StatusCode::kInvalidArgument);
}

// QueryLanes pinned to an older held version, and a page token that keeps
// its version across a newer ingest until that version is pruned.
TEST_F(MapOpsVersionsTest, QueriesReadTheirVersionAndTokensOutliveNewerIngests) {
  IngestVersion();
  IngestVersion();
  v1::QueryLanesRequest q = WholeMap();
  q.set_map_version(1);
  v1::QueryLanesResponse pinned;
  ASSERT_TRUE(ops_->Query(q, pinned).ok());
  EXPECT_EQ(pinned.map_version(), 1);
  EXPECT_EQ(pinned.lanes_size(), 4);

  q.clear_map_version();
  q.set_max_results(1);
  v1::QueryLanesResponse first;
  ASSERT_TRUE(ops_->Query(q, first).ok());
  EXPECT_EQ(first.map_version(), 2);
  ASSERT_FALSE(first.next_page_token().empty());
  IngestVersion();  // v3; v2 is still held.
  q.set_page_token(first.next_page_token());
  v1::QueryLanesResponse second;
  ASSERT_TRUE(ops_->Query(q, second).ok());
  EXPECT_EQ(second.map_version(), 2);
  EXPECT_EQ(second.lanes_size(), 1);
  IngestVersion();
  IngestVersion();  // v5: v2 is pruned.
  RpcError e = ops_->Query(q, second);
  EXPECT_EQ(e.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_MAP_VERSION_UNAVAILABLE);
  EXPECT_THAT(e.message, HasSubstr("restart without page_token"));
}

TEST_F(MapOpsVersionsTest, DeletesOneVersionOrEvery) {
  for (int i = 0; i < 3; ++i) IngestVersion();
  v1::DeleteMapRequest d;
  d.set_map_id("tiny");
  d.set_version(2);
  v1::DeleteMapResponse out;
  ASSERT_TRUE(ops_->Delete(d, out).ok());
  EXPECT_EQ(out.deleted_version(), 2);
  EXPECT_EQ(Versions(), (std::vector<int64_t>{3, 1}));
  RpcError e = ops_->Delete(d, out);
  EXPECT_EQ(e.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(e.metadata.at("held_versions"), "3,1");
  d.clear_version();
  v1::DeleteMapResponse all;
  ASSERT_TRUE(ops_->Delete(d, all).ok());
  EXPECT_EQ(all.deleted_version(), 3);
  ASSERT_EQ(all.deleted_versions_size(), 2);
  EXPECT_EQ(all.deleted_versions(1), 1);
  EXPECT_EQ(ops_->Delete(d, all).code, absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace lanercnn::server
