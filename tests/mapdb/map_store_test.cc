#include "lanercnn/mapdb/map_store.h"

#include <sqlite3.h>

#include <atomic>
#include <filesystem>
#include <set>
#include <thread>

#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "mapdb/test_maps.h"
#include "test_support.h"

namespace lanercnn::mapdb {
namespace {

using ::testing::HasSubstr;

class MapStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = lanercnn::testing::MakeTempDir("map_store_test");
    path_ = (dir_ / "maps.db").string();
    auto store = MapStore::Open(path_);
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
  }
  MapInfo IngestSmall(const std::string& id, LaneGraph g = testing::MakeSmallGraph()) {
    IngestRequest req;
    req.map_id = id;
    req.format = MapFormat::kLanelet2Osm;
    req.source_name = "small.osm";
    req.source_sha256 = Sha256Hex("small");
    auto info = store_->Ingest(req, g);
    EXPECT_TRUE(info.ok()) << info.status();
    return info.ok() ? *info : MapInfo{};
  }
  std::filesystem::path dir_;
  std::string path_;
  std::unique_ptr<MapStore> store_;
};

TEST_F(MapStoreTest, IngestStoresCountsFrameAndBox) {
  const MapInfo info = IngestSmall("small");
  EXPECT_EQ(info.version, 1);
  EXPECT_EQ(info.lane_count, 5);
  EXPECT_EQ(info.segment_count, 10 + 10 + 20 + 20 + 7);
  EXPECT_EQ(info.relation_count, 6);
  auto got = store_->GetMap("small");
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->lane_count, 5);
  EXPECT_EQ(got->format, MapFormat::kLanelet2Osm);
  EXPECT_EQ(got->frame.description, "hand-made test map");
  EXPECT_DOUBLE_EQ(got->bbox.min_x, 0);
  EXPECT_DOUBLE_EQ(got->bbox.max_x, 20);
  EXPECT_DOUBLE_EQ(got->bbox.max_y, 7);
  EXPECT_EQ(got->source_sha256.size(), 64u);
}

TEST_F(MapStoreTest, LaneGraphRoundTripsExactly) {
  const LaneGraph original = testing::MakeSmallGraph();
  IngestSmall("small", original);
  auto loaded = store_->LoadLaneGraph("small");
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  ASSERT_EQ(loaded->lanes.size(), original.lanes.size());
  for (size_t i = 0; i < original.lanes.size(); ++i) {
    EXPECT_EQ(loaded->lanes[i].source_id, original.lanes[i].source_id);
    EXPECT_EQ(loaded->lanes[i].centerline, original.lanes[i].centerline);
    EXPECT_EQ(loaded->lanes[i].attributes.turn, original.lanes[i].attributes.turn);
    EXPECT_EQ(loaded->lanes[i].attributes.speed_limit_mps,
              original.lanes[i].attributes.speed_limit_mps);
  }
  std::set<std::tuple<int, int, int, bool>> a, b;
  for (const auto& r : original.relations) a.insert({r.from, r.to, int(r.type), r.same_direction});
  for (const auto& r : loaded->relations) b.insert({r.from, r.to, int(r.type), r.same_direction});
  EXPECT_EQ(a, b);
}

TEST_F(MapStoreTest, ReingestReplacesAndBumpsVersion) {
  IngestSmall("m");
  LaneGraph smaller = testing::MakeSmallGraph();
  smaller.lanes.resize(2);
  smaller.relations = {{0, 1, LaneRelationType::kSuccessor, true, false}};
  const MapInfo v2 = IngestSmall("m", smaller);
  EXPECT_EQ(v2.version, 2);
  auto maps = store_->ListMaps();
  ASSERT_TRUE(maps.ok());
  ASSERT_EQ(maps->size(), 1u);
  EXPECT_EQ((*maps)[0].lane_count, 2);
  auto segs = store_->QuerySegments("m", {-100, -100, 100, 100});
  ASSERT_TRUE(segs.ok());
  EXPECT_EQ(segs->size(), 20u) << "old segments must be gone";
  auto integrity = store_->CheckIntegrity();
  ASSERT_TRUE(integrity.ok());
  EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
}

TEST_F(MapStoreTest, FailedIngestLeavesStoreUnchanged) {
  IngestSmall("m");
  LaneGraph bad = testing::MakeSmallGraph();
  bad.lanes[3].centerline[1].x = std::nan("");
  IngestRequest req;
  req.map_id = "m";
  req.source_name = "bad.osm";
  auto result = store_->Ingest(req, bad);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(result.status().message(), HasSubstr("bad.osm"));
  EXPECT_THAT(result.status().message(), HasSubstr("lane d"));
  auto info = store_->GetMap("m");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->version, 1);
  EXPECT_EQ(info->lane_count, 5);
  LaneGraph dangling = testing::MakeSmallGraph();
  dangling.relations.push_back({0, 42, LaneRelationType::kSuccessor, true, false});
  EXPECT_FALSE(store_->Ingest(req, dangling).ok());
  EXPECT_EQ(store_->GetMap("m")->version, 1);
}

TEST_F(MapStoreTest, RejectsBadMapIds) {
  for (const char* id : {"", "../etc", "a b", "x;DROP TABLE maps", "-x"}) {
    IngestRequest req;
    req.map_id = id;
    req.source_name = "s";
    auto r = store_->Ingest(req, testing::MakeSmallGraph());
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << id;
  }
  EXPECT_EQ(store_->GetMap("nope").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->DeleteMap("nope").code(), absl::StatusCode::kNotFound);
}

TEST_F(MapStoreTest, DeleteRemovesEverything) {
  IngestSmall("a");
  IngestSmall("b");
  ASSERT_TRUE(store_->DeleteMap("a").ok());
  EXPECT_EQ(store_->GetMap("a").status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(store_->GetMap("b").ok());
  auto integrity = store_->CheckIntegrity();
  ASSERT_TRUE(integrity.ok());
  EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
  // A re-ingested id continues its version sequence.
  EXPECT_EQ(IngestSmall("a").version, 2);
}

TEST_F(MapStoreTest, MapsSharingCoordinatesStaySeparate) {
  IngestSmall("one");
  LaneGraph other = testing::MakeSmallGraph();
  other.lanes.resize(1);
  other.relations.clear();
  IngestSmall("two", other);
  auto a = store_->QuerySegments("one", {0, -1, 20, 8});
  auto b = store_->QuerySegments("two", {0, -1, 20, 8});
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->size(), 67u);
  EXPECT_EQ(b->size(), 10u);
}

TEST_F(MapStoreTest, QuerySegmentsRefinesToTheBox) {
  IngestSmall("m");
  auto segs = store_->QuerySegments("m", {2.2, -0.5, 4.8, 0.5});
  ASSERT_TRUE(segs.ok()) << segs.status();
  // Lane a nodes [2,3], [3,4], [4,5] (and touching [1,2]? no: its max x 2 < 2.2).
  ASSERT_EQ(segs->size(), 3u);
  for (const auto& s : *segs) EXPECT_EQ(s.lane_source_id, "a");
  EXPECT_EQ(store_->QuerySegments("m", {5, 5, 1, 1}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(MapStoreTest, ReadOnlyStoreRefusesWrites) {
  IngestSmall("m");
  MapStore::Options ro;
  ro.read_only = true;
  auto reader = MapStore::Open(path_, ro);
  ASSERT_TRUE(reader.ok()) << reader.status();
  EXPECT_TRUE((*reader)->GetMap("m").ok());
  IngestRequest req;
  req.map_id = "x";
  req.source_name = "s";
  EXPECT_EQ((*reader)->Ingest(req, testing::MakeSmallGraph()).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST_F(MapStoreTest, AStoreOpenedThroughALinkKeepsItsReleaseWhenTheLinkMoves) {
  // Two sealed releases and a `current` link, as lanercnn-map publish lays them out.
  IngestSmall("m");
  ASSERT_TRUE(store_->Seal().ok());
  store_.reset();
  namespace fs = std::filesystem;
  fs::create_directories(dir_ / "releases");
  fs::rename(path_, dir_ / "releases" / "a.db");
  fs::copy_file(dir_ / "releases" / "a.db", dir_ / "releases" / "b.db");
  {
    auto writer = MapStore::Open((dir_ / "releases" / "b.db").string());
    ASSERT_TRUE(writer.ok());
    store_ = *std::move(writer);
    IngestSmall("m");  // Version 2 in release b.
    IngestSmall("n");
    ASSERT_TRUE(store_->Seal().ok());
    store_.reset();
  }
  fs::create_symlink("releases/a.db", dir_ / "current");
  MapStore::Options ro;
  ro.read_only = true;
  auto reader = MapStore::Open((dir_ / "current").string(), ro);
  ASSERT_TRUE(reader.ok()) << reader.status();
  EXPECT_EQ((*reader)->release(), fs::canonical(dir_ / "releases" / "a.db").string());
  // Re-point the link to b and delete a, as a publish with --keep 0 does.
  fs::create_symlink("releases/b.db", dir_ / "next");
  fs::rename(dir_ / "next", dir_ / "current");
  fs::remove(dir_ / "releases" / "a.db");
  // Every connection, old and newly opened, still reads release a.
  std::vector<std::thread> threads;
  std::atomic<int> version_one{0};
  for (int i = 0; i < 12; ++i) {
    threads.emplace_back([&] {
      auto maps = (*reader)->ListMaps();
      if (maps.ok() && maps->size() == 1 && (*maps)[0].version == 1) {
        ++version_one;
      } else {
        ADD_FAILURE() << (maps.ok() ? absl::StrFormat("%d maps", maps->size())
                                    : std::string(maps.status().message()));
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(version_one.load(), 12);
  // A store opened now reads b.
  auto fresh = MapStore::Open((dir_ / "current").string(), ro);
  ASSERT_TRUE(fresh.ok()) << fresh.status();
  auto maps = (*fresh)->ListMaps();
  ASSERT_TRUE(maps.ok());
  EXPECT_EQ(maps->size(), 2u);
  // A dangling link is a clear error.
  fs::remove(dir_ / "releases" / "b.db");
  auto dangling = MapStore::Open((dir_ / "current").string(), ro);
  EXPECT_TRUE(absl::IsNotFound(dangling.status()));
  EXPECT_THAT(std::string(dangling.status().message()), HasSubstr("which does not exist"));
}

TEST_F(MapStoreTest, OpenRejectsForeignDatabasesAndMissingDirectories) {
  const auto other = (dir_ / "other.db").string();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(other.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "CREATE TABLE t(x); INSERT INTO schema_info VALUES(1)", nullptr,
                         nullptr, nullptr),
            SQLITE_ERROR);
  ASSERT_EQ(sqlite3_exec(db, "CREATE TABLE schema_info(key TEXT PRIMARY KEY, value TEXT); "
                             "INSERT INTO schema_info VALUES('schema_version', '99')",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  auto s = MapStore::Open(other);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.status().message(), HasSubstr("schema version 99"));
  EXPECT_FALSE(MapStore::Open((dir_ / "no/such/dir/x.db").string()).ok());
}

TEST_F(MapStoreTest, ValidateReportsConnectivity) {
  IngestSmall("m");
  auto report = store_->ValidateMap("m");
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_THAT(report->errors, ::testing::IsEmpty());
  EXPECT_EQ(report->connected_components, 1);
  EXPECT_EQ(report->isolated_lanes, 0);
  EXPECT_EQ(report->lanes_without_successor, 4);  // b, c, d, e
  LaneGraph split = testing::MakeSmallGraph();
  split.relations = {{0, 1, LaneRelationType::kSuccessor, true, false}};
  IngestSmall("split", split);
  report = store_->ValidateMap("split");
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->connected_components, 4);
  EXPECT_EQ(report->isolated_lanes, 3);
  EXPECT_THAT(report->warnings, ::testing::Contains(HasSubstr("4 disconnected parts")));
}

// A second store on the same file (another process, e.g. a server replica)
// sees every new version: no connection keeps an old snapshot open.
TEST_F(MapStoreTest, AnotherStoreSeesNewVersions) {
  IngestSmall("m");
  MapStore::Options ro;
  ro.read_only = true;
  auto reader = MapStore::Open(path_, ro);
  ASSERT_TRUE(reader.ok()) << reader.status();
  for (int version = 1; version <= 3; ++version) {
    auto region = (*reader)->LoadRegion("m", {-1, -1, 21, 8});
    ASSERT_TRUE(region.ok()) << region.status();
    EXPECT_EQ(region->map_version(), version);
    EXPECT_EQ((*reader)->GetMap("m")->version, version);
    IngestSmall("m");
  }
}

// Readers running during re-ingests always see one whole version.
TEST_F(MapStoreTest, ReadersNeverSeeHalfAMap) {
  LaneGraph two = testing::MakeSmallGraph();
  two.lanes.resize(2);
  two.relations = {{0, 1, LaneRelationType::kSuccessor, true, false}};
  IngestSmall("m");
  std::atomic<bool> stop{false};
  std::atomic<int> reads{0}, bad{0};
  std::thread reader([&] {
    while (!stop.load()) {
      auto region = store_->LoadRegion("m", {-1, -1, 21, 8});
      if (!region.ok()) { ++bad; continue; }
      const size_t n = region->segments().size();
      const bool whole = (region->map_version() % 2 == 1) ? n == 67u : n == 20u;
      if (!whole) ++bad;
      ++reads;
    }
  });
  for (int i = 0; i < 20; ++i) IngestSmall("m", i % 2 == 0 ? two : testing::MakeSmallGraph());
  stop = true;
  reader.join();
  EXPECT_GT(reads.load(), 0);
  EXPECT_EQ(bad.load(), 0);
}

}  // namespace
}  // namespace lanercnn::mapdb
