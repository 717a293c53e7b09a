// Real maps of every format in one store: ingest, region load, GeoJSON
// export and integrity. Skips when the shared data is absent.
#include <filesystem>

#include <nlohmann/json.hpp>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/geojson.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"
#include "test_support.h"

namespace lanercnn::mapdb {
namespace {

struct RealMap {
  const char* relative_path;
  MapFormat format;
};

const RealMap kMaps[] = {
    {"interaction/maps/DR_USA_Intersection_MA.osm", MapFormat::kLanelet2Osm},
    {"lanelet2_example/mapping_example.osm", MapFormat::kLanelet2Osm},
    {"commonroad_sind/CHN_SIND-893_451_T-526.cr.xml.gz", MapFormat::kCommonRoadXml},
    {"commonroad_ngsim/USA_Lanker-1_2_T-1.xml.gz", MapFormat::kCommonRoadXml},
    {"argoverse2/forecasting/0a1e6f0a-1817-4a98-b02e-db8c9327d151/"
     "log_map_archive_0a1e6f0a-1817-4a98-b02e-db8c9327d151.json",
     MapFormat::kArgoverse2Json},
    {"argoverse1/map_centerlines/PIT_lane_centerlines.csv", MapFormat::kArgoverse1Csv},
    {"opendrive/fabriksgatan.xodr", MapFormat::kOpenDrive},
};

TEST(SharedMapsTest, EveryFormatIngestsIntoOneStoreAndLoadsRegions) {
  LANERCNN_REQUIRE_DATA("interaction/maps");
  const auto dir = lanercnn::testing::MakeTempDir("shared_maps_test");
  auto store = MapStore::Open((dir / "shared.db").string());
  ASSERT_TRUE(store.ok()) << store.status();
  for (const RealMap& m : kMaps) {
    const auto path = lanercnn::testing::DataDir() / m.relative_path;
    if (!std::filesystem::exists(path)) {
      ADD_FAILURE() << "shared data is incomplete: " << path;
      continue;
    }
    auto bytes = ReadFile(path.string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    auto detected = DetectMapFormat(path.string(), *bytes);
    ASSERT_TRUE(detected.ok()) << detected.status();
    EXPECT_EQ(*detected, m.format) << path;
    auto graph = ImportMap(*bytes, path.string(), MapFormat::kUnspecified, {});
    ASSERT_TRUE(graph.ok()) << graph.status();
    IngestRequest request;
    request.map_id = FileStem(path.string());
    request.format = m.format;
    request.source_name = path.filename().string();
    request.source_sha256 = Sha256Hex(*bytes);
    auto info = (*store)->Ingest(request, *graph);
    ASSERT_TRUE(info.ok()) << info.status();
    EXPECT_EQ(info->lane_count, static_cast<int64_t>(graph->lanes.size()));
    // 1 m segments: the node count is close to the total centreline length.
    double length = 0;
    for (const Lane& lane : graph->lanes) length += PolylineLength(lane.centerline);
    EXPECT_NEAR(static_cast<double>(info->segment_count), length, 0.05 * length + graph->lanes.size())
        << request.map_id;

    // A 100 m region at the centre of the map's box holds nodes and edges.
    const Point2 centre{(info->bbox.min_x + info->bbox.max_x) / 2,
                        (info->bbox.min_y + info->bbox.max_y) / 2};
    auto region = (*store)->LoadRegion(request.map_id, Box2::Around(centre, 50));
    ASSERT_TRUE(region.ok()) << region.status();
    if (!region->segments().empty()) {
      EXPECT_GT(region->suc(0).size(), 0u) << request.map_id;
      EXPECT_EQ(region->suc(0).size(), region->pre(0).size());
      const auto nearest = region->Nearest(centre, 1);
      ASSERT_EQ(nearest.size(), 1u);
      EXPECT_LE(region->DistanceTo(nearest[0], centre), 50 * std::sqrt(2.0) + 1);
    }
    auto loaded = (*store)->LoadLaneGraph(request.map_id);
    ASSERT_TRUE(loaded.ok());
    auto geojson = LaneGraphToGeoJson(*info, *loaded);
    ASSERT_TRUE(geojson.ok()) << geojson.status();
    const auto doc = nlohmann::json::parse(*geojson);
    EXPECT_EQ(doc["features"].size(), graph->lanes.size());
    std::cout << request.map_id << ": " << info->lane_count << " lanes, " << info->segment_count
              << " segments, " << info->relation_count << " relations; 100 m centre region "
              << region->segments().size() << " nodes\n";
  }
  auto maps = (*store)->ListMaps();
  ASSERT_TRUE(maps.ok());
  EXPECT_EQ(maps->size(), std::size(kMaps));
  auto integrity = (*store)->CheckIntegrity();
  ASSERT_TRUE(integrity.ok());
  EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
}

}  // namespace
}  // namespace lanercnn::mapdb
