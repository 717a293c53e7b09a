// MapOps' IngestMap upload with Autoware projectors: the header's explicit
// projector fields and projector_info_yaml reach the importer, the frame is
// reported in MapInfo.frame, and bad combinations name the header field.
#include "lanercnn/server/map_ops.h"

#include <string>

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

}  // namespace
}  // namespace lanercnn::server
