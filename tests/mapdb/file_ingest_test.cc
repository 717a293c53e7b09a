#include "lanercnn/mapdb/file_ingest.h"

#include <filesystem>
#include <fstream>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::mapdb {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class FileIngestTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = lanercnn::testing::MakeTempDir("file_ingest_test");
    auto store = MapStore::Open((dir_ / "maps.db").string());
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
    map_file_ = dir_ / "tiny.osm";
    fs::copy_file(lanercnn::testing::FixturePath("lanelet2/tiny.osm"), map_file_);
  }
  int64_t Version() {
    auto info = store_->GetMap("tiny");
    return info.ok() ? info->version : 0;
  }
  fs::path dir_;
  fs::path map_file_;
  std::unique_ptr<MapStore> store_;
};

TEST_F(FileIngestTest, IngestsOnceAndAgainOnlyWhenTheFileChanges) {
  ASSERT_TRUE(EnsureMapFile(*store_, "tiny", map_file_).ok());
  auto first = store_->GetMap("tiny");
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ(first->version, 1);
  EXPECT_EQ(first->source_name, "tiny.osm");
  EXPECT_EQ(first->format, MapFormat::kLanelet2Osm);
  EXPECT_EQ(first->source_sha256, Sha256Hex(lanercnn::testing::ReadTextFile(map_file_)));

  ASSERT_TRUE(EnsureMapFile(*store_, "tiny", map_file_).ok());
  EXPECT_EQ(Version(), 1) << "an unchanged file is not ingested again";

  std::ofstream(map_file_, std::ios::app) << "<!-- edited -->\n";
  ASSERT_TRUE(EnsureMapFile(*store_, "tiny", map_file_).ok());
  EXPECT_EQ(Version(), 2) << "a changed file is a new version";
}

TEST_F(FileIngestTest, ABrokenOrMissingFileNamesItselfAndLeavesTheStoreAsItWas) {
  ASSERT_TRUE(EnsureMapFile(*store_, "tiny", map_file_).ok());
  fs::copy_file(lanercnn::testing::FixturePath("lanelet2/truncated.osm"), map_file_,
                fs::copy_options::overwrite_existing);
  absl::Status broken = EnsureMapFile(*store_, "tiny", map_file_);
  ASSERT_FALSE(broken.ok());
  EXPECT_THAT(broken.message(), HasSubstr("tiny.osm"));
  EXPECT_EQ(Version(), 1);

  absl::Status missing = EnsureMapFile(*store_, "other", dir_ / "absent.osm");
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(missing.message(), HasSubstr("absent.osm"));
  EXPECT_FALSE(store_->GetMap("other").ok());
}

}  // namespace
}  // namespace lanercnn::mapdb
