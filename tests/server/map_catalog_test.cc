// MapCatalog: without a refresh interval every Get sees the store's current
// version; with one, answers are remembered until invalidated.
#include "lanercnn/server/map_catalog.h"

#include "server/server_test_support.h"

namespace lanercnn::server {
namespace {

TEST(MapCatalog, SeesNewVersionsAtOnceOrAfterInvalidation) {
  const auto dir = testing::MakeTempDir("catalog_test");
  auto store = mapdb::MapStore::Open((dir / "maps.db").string());
  ASSERT_TRUE(store.ok());
  const int64_t v1 = testing::IngestDemo(**store);
  MapCatalog live(**store, 0.0);
  MapCatalog cached(**store, 3600.0);
  ASSERT_EQ(live.Get("demo")->version, v1);
  ASSERT_EQ(cached.Get("demo")->version, v1);
  EXPECT_NEAR(live.Get("demo")->bounds.max_x, 70.0, 0.5);
  const int64_t v2 = testing::IngestDemo(**store);
  EXPECT_EQ(live.Get("demo")->version, v2);
  EXPECT_EQ(cached.Get("demo")->version, v1);  // Remembered.
  cached.Invalidate("demo");
  EXPECT_EQ(cached.Get("demo")->version, v2);
  EXPECT_TRUE(absl::IsNotFound(live.Get("nope").status()));
}

}  // namespace
}  // namespace lanercnn::server
