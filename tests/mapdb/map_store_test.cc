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

// ---- Versions ----

// Two-lane variant of the small map (20 segments instead of 67), so that a
// region tells which version it came from.
LaneGraph TwoLanes() {
  LaneGraph g = testing::MakeSmallGraph();
  g.lanes.resize(2);
  g.relations = {{0, 1, LaneRelationType::kSuccessor, true, false}};
  return g;
}

std::vector<int64_t> Versions(MapStore& store, const std::string& id) {
  std::vector<int64_t> out;
  auto versions = store.ListMapVersions(id);
  if (!versions.ok()) return out;
  for (const MapInfo& m : *versions) out.push_back(m.version);
  return out;
}

TEST_F(MapStoreTest, KeepsTheNewestVersionsSideBySideAndPrunesTheOldest) {
  IngestSmall("m");               // v1: 67 segments.
  IngestSmall("m", TwoLanes());   // v2: 20.
  IngestSmall("m");               // v3: 67.
  EXPECT_EQ(Versions(*store_, "m"), (std::vector<int64_t>{3, 2, 1}));
  // Every held version reads as it was ingested.
  for (int64_t v : {1, 2, 3}) {
    auto region = store_->LoadRegion("m", {-1, -1, 21, 8}, {}, v);
    ASSERT_TRUE(region.ok()) << region.status();
    EXPECT_EQ(region->map_version(), v);
    EXPECT_EQ(region->segments().size(), v == 2 ? 20u : 67u) << "v" << v;
    auto segments = store_->QuerySegments("m", {-100, -100, 100, 100}, v);
    ASSERT_TRUE(segments.ok());
    EXPECT_EQ(segments->size(), v == 2 ? 20u : 67u);
    EXPECT_EQ(store_->LoadLaneGraph("m", v)->lanes.size(), v == 2 ? 2u : 5u);
    auto report = store_->ValidateMap("m", v);
    ASSERT_TRUE(report.ok()) << report.status();
    EXPECT_EQ(report->map_version, v);
    EXPECT_THAT(report->errors, ::testing::IsEmpty());
  }
  // Unset is the latest; ListMaps lists only the latest.
  EXPECT_EQ(store_->GetMap("m")->version, 3);
  EXPECT_EQ(store_->LoadRegion("m", {-1, -1, 21, 8})->map_version(), 3);
  auto maps = store_->ListMaps();
  ASSERT_TRUE(maps.ok());
  ASSERT_EQ(maps->size(), 1u);
  EXPECT_EQ((*maps)[0].version, 3);

  // The fourth prunes the first, in the ingest itself.
  IngestRequest req;
  req.map_id = "m";
  req.source_name = "small.osm";
  std::vector<int64_t> pruned;
  auto v4 = store_->Ingest(req, TwoLanes(), nullptr, &pruned);
  ASSERT_TRUE(v4.ok()) << v4.status();
  EXPECT_EQ(v4->version, 4);
  EXPECT_EQ(pruned, (std::vector<int64_t>{1}));
  EXPECT_EQ(Versions(*store_, "m"), (std::vector<int64_t>{4, 3, 2}));
  auto gone = store_->GetMap("m", 1);
  EXPECT_EQ(gone.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(gone.status().message(), HasSubstr("map 'm' has no version 1 (it holds 4, 3, 2)"));
  EXPECT_EQ(store_->LoadRegion("m", {-1, -1, 21, 8}, {}, 1).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->GetMap("m", 0).status().code(), absl::StatusCode::kInvalidArgument);
  auto integrity = store_->CheckIntegrity();
  ASSERT_TRUE(integrity.ok());
  EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
}

TEST_F(MapStoreTest, KeepVersionsOfOneKeepsOnlyTheLatest) {
  IngestSmall("m");
  IngestSmall("m");
  IngestRequest req;
  req.map_id = "m";
  req.source_name = "small.osm";
  req.keep_versions = 1;
  std::vector<int64_t> pruned;
  ASSERT_TRUE(store_->Ingest(req, TwoLanes(), nullptr, &pruned).ok());
  EXPECT_EQ(pruned, (std::vector<int64_t>{2, 1}));
  EXPECT_EQ(Versions(*store_, "m"), (std::vector<int64_t>{3}));
  auto segments = store_->QuerySegments("m", {-100, -100, 100, 100});
  ASSERT_TRUE(segments.ok());
  EXPECT_EQ(segments->size(), 20u) << "pruned versions' segments must be gone";
  auto integrity = store_->CheckIntegrity();
  ASSERT_TRUE(integrity.ok());
  EXPECT_THAT(integrity->problems, ::testing::IsEmpty());

  // The same through the store's option.
  MapStore::Options one;
  one.keep_versions = 1;
  auto store = MapStore::Open((dir_ / "one.db").string(), one);
  ASSERT_TRUE(store.ok()) << store.status();
  for (int i = 0; i < 3; ++i) ASSERT_TRUE((*store)->Ingest(req, TwoLanes()).ok());
  EXPECT_EQ(Versions(**store, "m"), (std::vector<int64_t>{3}));
  one.keep_versions = 0;
  EXPECT_EQ(MapStore::Open((dir_ / "zero.db").string(), one).status().code(),
            absl::StatusCode::kInvalidArgument);
  req.keep_versions = -1;
  EXPECT_EQ(store_->Ingest(req, TwoLanes()).status().code(), absl::StatusCode::kInvalidArgument);
}

// An ingest that fails after its prune (a write error on the lanes, raised by
// a trigger) rolls the prune back too: every version is still held, whole.
TEST_F(MapStoreTest, AFailedIngestKeepsEveryVersion) {
  for (int i = 0; i < 3; ++i) IngestSmall("m", i == 1 ? TwoLanes() : testing::MakeSmallGraph());
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path_.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db,
                         "CREATE TRIGGER fail_boom BEFORE INSERT ON lanes "
                         "WHEN NEW.source_id = 'boom' BEGIN SELECT RAISE(ABORT, 'disk full'); END",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  LaneGraph boom = testing::MakeSmallGraph();
  boom.lanes[4].source_id = "boom";
  IngestRequest req;
  req.map_id = "m";
  req.source_name = "boom.osm";
  std::vector<int64_t> pruned = {42};
  auto failed = store_->Ingest(req, boom, nullptr, &pruned);
  ASSERT_FALSE(failed.ok());
  EXPECT_THAT(failed.status().message(), HasSubstr("disk full"));
  EXPECT_EQ(pruned, (std::vector<int64_t>{42})) << "nothing was pruned";
  EXPECT_EQ(Versions(*store_, "m"), (std::vector<int64_t>{3, 2, 1}));
  for (int64_t v : {1, 2, 3}) {
    auto region = store_->LoadRegion("m", {-1, -1, 21, 8}, {}, v);
    ASSERT_TRUE(region.ok()) << region.status();
    EXPECT_EQ(region->segments().size(), v == 2 ? 20u : 67u);
  }
  auto integrity = store_->CheckIntegrity();
  ASSERT_TRUE(integrity.ok());
  EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
  // The next good ingest takes the next number and prunes as usual.
  EXPECT_EQ(IngestSmall("m").version, 4);
  EXPECT_EQ(Versions(*store_, "m"), (std::vector<int64_t>{4, 3, 2}));
}

TEST_F(MapStoreTest, DeletesOneVersionOrAll) {
  for (int i = 0; i < 3; ++i) IngestSmall("m");
  IngestSmall("other");
  ASSERT_TRUE(store_->DeleteMapVersion("m", 2).ok());
  EXPECT_EQ(Versions(*store_, "m"), (std::vector<int64_t>{3, 1}));
  ASSERT_TRUE(store_->DeleteMapVersion("m", 3).ok());
  EXPECT_EQ(store_->GetMap("m")->version, 1) << "the newest left is the latest";
  auto missing = store_->DeleteMapVersion("m", 3);
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.message(), HasSubstr("no version 3 (it holds 1)"));
  EXPECT_EQ(IngestSmall("m").version, 4) << "versions never repeat";
  ASSERT_TRUE(store_->DeleteMap("m").ok());
  EXPECT_EQ(store_->ListMapVersions("m").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(Versions(*store_, "other"), (std::vector<int64_t>{1}));
  auto integrity = store_->CheckIntegrity();
  ASSERT_TRUE(integrity.ok());
  EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
  EXPECT_EQ(IngestSmall("m").version, 5);
}

// A reader pinned to one version, while ingests prune behind it: every read
// is that version whole, or NotFound once it is pruned; never a mix.
TEST_F(MapStoreTest, PinnedReadsSeeTheirVersionWholeOrNotFound) {
  IngestSmall("m");  // v1, 67 segments (odd versions: 67, even: 20).
  std::atomic<bool> stop{false};
  std::atomic<int> whole{0}, gone{0}, bad{0};
  std::thread reader([&] {
    int64_t pinned = 1;
    while (!stop.load()) {
      auto region = store_->LoadRegion("m", {-1, -1, 21, 8}, {}, pinned);
      if (region.ok()) {
        const size_t expected = pinned % 2 == 1 ? 67u : 20u;
        if (region->map_version() != pinned || region->segments().size() != expected) ++bad;
        ++whole;
      } else if (absl::IsNotFound(region.status())) {
        ++gone;
        pinned = store_->GetMap("m")->version;  // Re-pin on the latest, as a client would.
      } else {
        ++bad;
      }
    }
  });
  for (int i = 2; i <= 20; ++i) IngestSmall("m", i % 2 == 0 ? TwoLanes() : testing::MakeSmallGraph());
  stop = true;
  reader.join();
  EXPECT_GT(whole.load(), 0);
  EXPECT_EQ(bad.load(), 0);
}

// ---- Schema 1 -> 2 ----

// The schema of version 1 as it shipped: `maps` unique on map_id.
constexpr char kSchemaV1[] = R"sql(
CREATE TABLE schema_info(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE map_versions(map_id TEXT PRIMARY KEY, last_version INTEGER NOT NULL);
CREATE TABLE maps(
  map_key        INTEGER PRIMARY KEY AUTOINCREMENT,
  map_id         TEXT NOT NULL UNIQUE,
  version        INTEGER NOT NULL,
  format         TEXT NOT NULL,
  source_name    TEXT NOT NULL,
  source_sha256  TEXT NOT NULL,
  frame_json     TEXT NOT NULL,
  min_x REAL NOT NULL, min_y REAL NOT NULL, max_x REAL NOT NULL, max_y REAL NOT NULL,
  lane_count              INTEGER NOT NULL,
  segment_count           INTEGER NOT NULL,
  relation_count          INTEGER NOT NULL,
  inferred_relation_count INTEGER NOT NULL,
  warnings_json  TEXT NOT NULL,
  ingested_at    TEXT NOT NULL,
  ingest_seconds REAL NOT NULL);
CREATE TABLE lanes(
  lane_key        INTEGER PRIMARY KEY,
  map_key         INTEGER NOT NULL REFERENCES maps(map_key) ON DELETE CASCADE,
  lane_index      INTEGER NOT NULL,
  source_id       TEXT NOT NULL,
  turn            INTEGER NOT NULL,
  is_intersection INTEGER NOT NULL,
  traffic_control INTEGER NOT NULL,
  lane_type       INTEGER NOT NULL,
  speed_limit_mps REAL,
  centerline      BLOB NOT NULL,
  left_boundary   BLOB,
  right_boundary  BLOB,
  first_segment   INTEGER NOT NULL,
  segment_count   INTEGER NOT NULL);
CREATE INDEX lanes_by_map ON lanes(map_key);
CREATE TABLE lane_relations(
  map_key        INTEGER NOT NULL REFERENCES maps(map_key) ON DELETE CASCADE,
  from_lane      INTEGER NOT NULL,
  type           INTEGER NOT NULL,
  to_lane        INTEGER NOT NULL,
  same_direction INTEGER NOT NULL,
  inferred       INTEGER NOT NULL,
  PRIMARY KEY(map_key, from_lane, type, to_lane)) WITHOUT ROWID;
CREATE TABLE segments(
  segment_key   INTEGER PRIMARY KEY,
  map_key       INTEGER NOT NULL REFERENCES maps(map_key) ON DELETE CASCADE,
  lane_index    INTEGER NOT NULL,
  index_in_lane INTEGER NOT NULL,
  x0 REAL NOT NULL, y0 REAL NOT NULL, x1 REAL NOT NULL, y1 REAL NOT NULL,
  left_node     INTEGER,
  right_node    INTEGER);
CREATE INDEX segments_by_map ON segments(map_key);
CREATE VIRTUAL TABLE rtree_segments USING rtree(id, min_map, max_map, min_x, max_x, min_y, max_y);
INSERT INTO schema_info VALUES('schema_version', '1');
)sql";

std::string SqlText(sqlite3* db, const std::string& sql) {
  sqlite3_stmt* stmt = nullptr;
  std::string out;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt, nullptr) == SQLITE_OK &&
      sqlite3_step(stmt) == SQLITE_ROW && sqlite3_column_text(stmt, 0) != nullptr) {
    out = reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0));
  }
  sqlite3_finalize(stmt);
  return out;
}

// A version-1 file with real content: the v1 schema, filled with the rows of
// a store this build wrote (one version per id, as v1 held them).
std::string MakeV1Store(const std::filesystem::path& dir) {
  const std::string source = (dir / "source.db").string();
  {
    auto store = MapStore::Open(source);
    EXPECT_TRUE(store.ok()) << store.status();
    IngestRequest req;
    req.source_name = "small.osm";
    req.keep_versions = 1;
    for (const char* id : {"a", "b", "a"}) {  // a: v2 (v1 gone), b: v1.
      req.map_id = id;
      EXPECT_TRUE((*store)->Ingest(req, std::string(id) == "b" ? TwoLanes()
                                                                : testing::MakeSmallGraph())
                      .ok());
    }
    EXPECT_TRUE((*store)->Seal().ok());
  }
  const std::string v1 = (dir / "v1.db").string();
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open(v1.c_str(), &db), SQLITE_OK);
  const std::string attach = "ATTACH '" + source + "' AS src";
  EXPECT_EQ(sqlite3_exec(db, kSchemaV1, nullptr, nullptr, nullptr), SQLITE_OK);
  EXPECT_EQ(sqlite3_exec(db, attach.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
  EXPECT_EQ(sqlite3_exec(db,
                         "INSERT INTO map_versions SELECT * FROM src.map_versions;"
                         "INSERT INTO maps SELECT * FROM src.maps;"
                         "INSERT INTO lanes SELECT * FROM src.lanes;"
                         "INSERT INTO lane_relations SELECT * FROM src.lane_relations;"
                         "INSERT INTO segments SELECT * FROM src.segments;"
                         "INSERT INTO rtree_segments SELECT * FROM src.rtree_segments;"
                         "PRAGMA journal_mode = WAL;",
                         nullptr, nullptr, nullptr),
            SQLITE_OK)
      << sqlite3_errmsg(db);
  sqlite3_close(db);
  return v1;
}

TEST_F(MapStoreTest, AVersion1StoreIsReadAsItIsWhenOpenedReadOnly) {
  const std::string v1 = MakeV1Store(dir_);
  MapStore::Options ro;
  ro.read_only = true;
  auto store = MapStore::Open(v1, ro);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ((*store)->GetMap("a")->version, 2);
  EXPECT_EQ(Versions(**store, "a"), (std::vector<int64_t>{2}));
  EXPECT_EQ((*store)->LoadRegion("a", {-1, -1, 21, 8}, {}, 2)->segments().size(), 67u);
  EXPECT_EQ((*store)->LoadRegion("b", {-1, -1, 21, 8})->segments().size(), 20u);
  auto integrity = (*store)->CheckIntegrity();
  ASSERT_TRUE(integrity.ok());
  EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
  store->reset();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(v1.c_str(), &db), SQLITE_OK);
  EXPECT_EQ(SqlText(db, "SELECT value FROM schema_info WHERE key = 'schema_version'"), "1")
      << "a read-only open changes nothing";
  sqlite3_close(db);
}

TEST_F(MapStoreTest, AVersion1StoreIsMigratedInPlaceWhenOpenedWritable) {
  const std::string v1 = MakeV1Store(dir_);
  {
    auto store = MapStore::Open(v1);
    ASSERT_TRUE(store.ok()) << store.status();
    auto integrity = (*store)->CheckIntegrity();
    ASSERT_TRUE(integrity.ok());
    EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
    // The maps are as they were.
    EXPECT_EQ((*store)->GetMap("a")->version, 2);
    EXPECT_EQ((*store)->LoadRegion("a", {-1, -1, 21, 8})->segments().size(), 67u);
    EXPECT_EQ((*store)->LoadLaneGraph("b")->lanes.size(), 2u);
    // And now hold several versions: the old unique constraint is gone.
    IngestRequest req;
    req.map_id = "a";
    req.source_name = "small.osm";
    auto v3 = (*store)->Ingest(req, TwoLanes());
    ASSERT_TRUE(v3.ok()) << v3.status();
    EXPECT_EQ(v3->version, 3);
    EXPECT_EQ(Versions(**store, "a"), (std::vector<int64_t>{3, 2}));
    EXPECT_EQ((*store)->LoadRegion("a", {-1, -1, 21, 8}, {}, 2)->segments().size(), 67u);
    // Foreign keys still cascade to the migrated table.
    ASSERT_TRUE((*store)->DeleteMap("b").ok());
    integrity = (*store)->CheckIntegrity();
    ASSERT_TRUE(integrity.ok());
    EXPECT_THAT(integrity->problems, ::testing::IsEmpty());
  }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(v1.c_str(), &db), SQLITE_OK);
  EXPECT_EQ(SqlText(db, "SELECT value FROM schema_info WHERE key = 'schema_version'"), "2");
  EXPECT_THAT(SqlText(db, "SELECT sql FROM sqlite_master WHERE name = 'maps'"),
              HasSubstr("UNIQUE(map_id, version)"));
  EXPECT_EQ(SqlText(db, "SELECT count(*) FROM lanes WHERE map_key NOT IN "
                        "(SELECT map_key FROM maps)"),
            "0");
  sqlite3_close(db);
  // Opening again is a no-op.
  auto again = MapStore::Open(v1);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(Versions(**again, "a"), (std::vector<int64_t>{3, 2}));
}

}  // namespace
}  // namespace lanercnn::mapdb
