// MapCatalog: without a refresh interval every Get sees the store's current
// version; with one, answers are remembered until invalidated.
#include "map_catalog.h"

#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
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

TEST(MapCatalog, PinnedVersionsAndTheErrorsOfVersionsNotHeld) {
  const auto dir = testing::MakeTempDir("catalog_test");
  auto store = mapdb::MapStore::Open((dir / "maps.db").string());
  ASSERT_TRUE(store.ok());
  const int64_t v1 = testing::IngestDemo(**store);
  const int64_t v2 = testing::IngestDemo(**store);
  MapCatalog live(**store, 0.0);
  EXPECT_EQ(live.Get("demo", v1)->version, v1);
  EXPECT_EQ(live.Get("demo")->version, v2);
  auto missing = live.Get("demo", v2 + 5);
  ASSERT_TRUE(absl::IsNotFound(missing.status()));
  RpcError e = live.LookupError(missing.status(), "demo", v2 + 5);
  EXPECT_EQ(e.code, absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(e.reason, v1::ERROR_REASON_MAP_VERSION_UNAVAILABLE);
  EXPECT_EQ(e.metadata.at("requested_version"), std::to_string(v2 + 5));
  EXPECT_EQ(e.metadata.at("available_version"), std::to_string(v2));
  EXPECT_EQ(e.metadata.at("held_versions"), absl::StrFormat("%d,%d", v2, v1));
  EXPECT_THAT(e.message, ::testing::HasSubstr(absl::StrFormat("it holds %d, %d", v2, v1)));
  EXPECT_EQ(live.LookupError(live.Get("nope", 1).status(), "nope", 1).code,
            absl::StatusCode::kNotFound);

  // Remembered pinned answers go with the map's invalidation.
  MapCatalog cached(**store, 3600.0);
  ASSERT_TRUE(cached.Get("demo", v1).ok());
  ASSERT_TRUE((*store)->DeleteMapVersion("demo", v1).ok());
  EXPECT_TRUE(cached.Get("demo", v1).ok());  // Remembered.
  cached.Invalidate("demo");
  EXPECT_TRUE(absl::IsNotFound(cached.Get("demo", v1).status()));
}

}  // namespace
}  // namespace lanercnn::server
