// RegionCache: tile snapping, hits, versions as keys (a re-ingested map gets
// new entries; old holders keep theirs), byte budget, single flight.
#include "region_cache.h"

#include <thread>

#include "server/server_test_support.h"

namespace lanercnn::server {
namespace {

class RegionCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto dir = testing::MakeTempDir("region_cache_test");
    auto store = mapdb::MapStore::Open((dir / "maps.db").string());
    ASSERT_TRUE(store.ok());
    store_ = *std::move(store);
    version_ = testing::IngestDemo(*store_);
  }
  std::unique_ptr<mapdb::MapStore> store_;
  int64_t version_ = 0;
};

TEST_F(RegionCacheTest, SnapsOutwardToTiles) {
  RegionCache cache(*store_, 1 << 20, 50.0);
  const mapdb::Box2 s = cache.Snap({-60, -1, 10, 49.9});
  EXPECT_DOUBLE_EQ(s.min_x, -100);
  EXPECT_DOUBLE_EQ(s.min_y, -50);
  EXPECT_DOUBLE_EQ(s.max_x, 50);
  EXPECT_DOUBLE_EQ(s.max_y, 50);
}

TEST_F(RegionCacheTest, NearbyBoxesShareAnEntry) {
  RegionCache cache(*store_, 64 << 20, 50.0);
  auto a = cache.Get("demo", version_, {-60, -10, -20, 10});
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_FALSE(a->hit);
  EXPECT_GT(a->region->segments().size(), 0u);
  EXPECT_EQ(a->region->map_version(), version_);
  auto b = cache.Get("demo", version_, {-55, -5, -25, 5});  // Same tiles.
  ASSERT_TRUE(b.ok());
  EXPECT_TRUE(b->hit);
  EXPECT_EQ(a->region.get(), b->region.get());
  EXPECT_EQ(cache.entries(), 1);
  EXPECT_GT(cache.bytes(), 0);
  EXPECT_FALSE(cache.Get("demo", version_, {20, 20, 60, 60})->hit);
  EXPECT_EQ(cache.entries(), 2);
  EXPECT_TRUE(absl::IsNotFound(cache.Get("nope", 1, {0, 0, 1, 1}).status()));
}

TEST_F(RegionCacheTest, AReingestedMapIsANewKeyAndOldHoldersKeepTheirs) {
  RegionCache cache(*store_, 64 << 20, 50.0);
  auto old_region = cache.Get("demo", version_, {-60, -10, -20, 10});
  ASSERT_TRUE(old_region.ok());
  const int64_t v2 = testing::IngestDemo(*store_);
  // A key names one version: the old key still gives the old region...
  auto stale = cache.Get("demo", version_, {-60, -10, -20, 10});
  ASSERT_TRUE(stale.ok());
  EXPECT_TRUE(stale->hit);
  EXPECT_EQ(stale->region->map_version(), version_);
  // ... and the new version is a miss that loads it.
  auto fresh = cache.Get("demo", v2, {-60, -10, -20, 10});
  ASSERT_TRUE(fresh.ok());
  EXPECT_FALSE(fresh->hit);
  EXPECT_EQ(fresh->region->map_version(), v2);
  // A caller asking for a version that is gone (deleted or pruned since it
  // resolved it) gets the latest the store holds, never part of the old one.
  ASSERT_TRUE(store_->DeleteMapVersion("demo", version_).ok());
  RegionCache other(*store_, 64 << 20, 50.0);
  auto gone = other.Get("demo", version_, {-60, -10, -20, 10});
  ASSERT_TRUE(gone.ok());
  EXPECT_EQ(gone->region->map_version(), v2);
  EXPECT_EQ(old_region->region->map_version(), version_);  // Still usable.
  cache.Forget("demo");
  EXPECT_EQ(cache.entries(), 0);
  EXPECT_EQ(cache.bytes(), 0);
}

// Held versions of one map are separate entries, side by side; forgetting a
// pruned version drops only its entries.
TEST_F(RegionCacheTest, HeldVersionsAreCachedSideBySide) {
  RegionCache cache(*store_, 64 << 20, 50.0);
  const int64_t v2 = testing::IngestDemo(*store_);
  for (int64_t v : {version_, v2}) {
    auto miss = cache.Get("demo", v, {-60, -10, -20, 10});
    ASSERT_TRUE(miss.ok()) << miss.status();
    EXPECT_FALSE(miss->hit);
    EXPECT_EQ(miss->region->map_version(), v);
  }
  for (int64_t v : {version_, v2}) {
    auto hit = cache.Get("demo", v, {-60, -10, -20, 10});
    ASSERT_TRUE(hit.ok());
    EXPECT_TRUE(hit->hit) << "v" << v;
    EXPECT_EQ(hit->region->map_version(), v);
  }
  EXPECT_EQ(cache.entries(), 2);
  cache.Forget("demo", version_);
  EXPECT_EQ(cache.entries(), 1);
  EXPECT_TRUE(cache.Get("demo", v2, {-60, -10, -20, 10})->hit);
}

TEST_F(RegionCacheTest, TheBudgetEvictsLeastRecentlyUsed) {
  RegionCache probe(*store_, 64 << 20, 50.0, 1);
  auto one = probe.Get("demo", version_, {-60, -10, -20, 10});
  ASSERT_TRUE(one.ok());
  const int64_t bytes = probe.bytes();
  RegionCache cache(*store_, bytes * 2 + bytes / 2, 50.0, 1);
  ASSERT_TRUE(cache.Get("demo", version_, {-60, -10, -20, 10}).ok());  // Same tile box.
  ASSERT_TRUE(cache.Get("demo", version_, {-10, -60, 10, -20}).ok());
  ASSERT_TRUE(cache.Get("demo", version_, {-60, -10, -20, 10})->hit);
  ASSERT_TRUE(cache.Get("demo", version_, {20, -10, 60, 10}).ok());
  EXPECT_GE(cache.evictions(), 1);
  EXPECT_LE(cache.bytes(), cache.budget_bytes());
  EXPECT_TRUE(cache.Get("demo", version_, {-60, -10, -20, 10})->hit);  // Recently used: kept.

  RegionCache tiny(*store_, 10, 50.0, 1);
  auto used = tiny.Get("demo", version_, {-60, -10, -20, 10});
  ASSERT_TRUE(used.ok());
  EXPECT_GT(used->region->segments().size(), 0u);
  EXPECT_EQ(tiny.entries(), 0);
}

TEST_F(RegionCacheTest, ConcurrentMissesLoadOnce) {
  RegionCache cache(*store_, 64 << 20, 50.0);
  std::vector<std::thread> threads;
  std::vector<const mapdb::RegionGraph*> seen(8, nullptr);
  for (int i = 0; i < 8; ++i) {
    threads.emplace_back([&, i] {
      auto r = cache.Get("demo", version_, {-60, -10, -20, 10});
      if (r.ok()) seen[i] = r->region.get();
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(cache.misses(), 1);
  EXPECT_EQ(cache.hits(), 7);
  for (const auto* p : seen) EXPECT_EQ(p, seen[0]);
}

TEST_F(RegionCacheTest, HugeFiniteBoxesMakeValidKeys) {
  // Tile indices beyond int64 were an undefined cast (caught by UBSan's
  // float-cast-overflow); they are clamped, so the key is stable.
  RegionCache cache(*store_, 64 << 20, 50.0);
  const mapdb::Box2 huge{-1e300, -1e300, 1e300, 1e300};
  auto a = cache.Get("demo", version_, huge);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_FALSE(a->hit);
  auto b = cache.Get("demo", version_, huge);
  ASSERT_TRUE(b.ok());
  EXPECT_TRUE(b->hit);
}

}  // namespace
}  // namespace lanercnn::server
