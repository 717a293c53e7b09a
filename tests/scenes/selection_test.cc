#include "lanercnn/scenes/selection.h"

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::scenes {
namespace {

namespace fs = std::filesystem;

TEST(SelectionTest, StableHashIsTheXorMultiplyLoopFromItsBasis) {
  EXPECT_EQ(StableHash(""), kStableHashBasis);
  const uint64_t a = (kStableHashBasis ^ uint64_t{'a'}) * 1099511628211ull;
  EXPECT_EQ(StableHash("a"), a);
  EXPECT_EQ(StableHash("ab"), (a ^ uint64_t{'b'}) * 1099511628211ull);
  EXPECT_EQ(StableHash("b", StableHash("a")), StableHash("ab"));
}

// The committed validation figures (models/README.md) name windows by
// "--max-windows N --seed S"; if these ranks moved, the same command would
// score other windows.
TEST(SelectionTest, WindowSampleRanksArePinned) {
  EXPECT_EQ(WindowSampleRank("DR_USA_Roundabout_FT/vehicle_tracks_005@120", 1),
            WindowSampleRank("DR_USA_Roundabout_FT/vehicle_tracks_005@120", 1));
  EXPECT_NE(WindowSampleRank("DR_USA_Roundabout_FT/vehicle_tracks_005@120", 1),
            WindowSampleRank("DR_USA_Roundabout_FT/vehicle_tracks_005@120", 2));
  EXPECT_EQ(WindowSampleRank("w", 1), StableHash("w", StableHash("1")));
  EXPECT_EQ(WindowSampleRank("DR_USA_Roundabout_FT/vehicle_tracks_005@120", 1),
            uint64_t{1288827315871850520});  // Computed independently (Python) from the loop.
}

// A data folder with three copies of the INTERACTION fixture recording and a
// split file that lists two of them.
struct SplitFixture {
  fs::path data;
  fs::path splits;
};

SplitFixture MakeSplitFixture() {
  const fs::path root = lanercnn::testing::MakeTempDir("selection_test");
  SplitFixture f{root / "data", root / "splits"};
  const fs::path tracks = f.data / "interaction/recorded_trackfiles/DR_FAKE_Roundabout";
  fs::create_directories(tracks);
  for (const char* n : {"900", "901", "902"}) {
    fs::copy_file(lanercnn::testing::FixturePath(
                      "scenes/interaction/DR_FAKE_Roundabout/vehicle_tracks_900.csv"),
                  tracks / (std::string("vehicle_tracks_") + n + ".csv"));
  }
  fs::create_directories(f.splits);
  std::ofstream(f.splits / "interaction.txt") << "# test split\n"
                                                 "train DR_FAKE_Roundabout/vehicle_tracks_900\n"
                                                 "val DR_FAKE_Roundabout/vehicle_tracks_901\n";
  return f;
}

std::vector<std::string> Ids(const SplitRecordings& r) {
  std::vector<std::string> ids;
  for (const Recording& rec : r.recordings) ids.push_back(rec.recording_id);
  return ids;
}

TEST(SelectionTest, ListsTheRecordingsOfOneSplitAndCountsTheUnlisted) {
  const SplitFixture f = MakeSplitFixture();
  auto splits = SplitTable::Load(f.splits);
  ASSERT_TRUE(splits.ok()) << splits.status();
  auto train = ListSplitRecordings(f.data, {Source::kInteraction}, Split::kTrain, *splits);
  ASSERT_TRUE(train.ok()) << train.status();
  EXPECT_THAT(Ids(*train), ::testing::ElementsAre("DR_FAKE_Roundabout/vehicle_tracks_900"));
  EXPECT_EQ(train->unlisted, 1);
  auto val = ListSplitRecordings(f.data, {Source::kInteraction}, Split::kVal, *splits);
  ASSERT_TRUE(val.ok()) << val.status();
  EXPECT_THAT(Ids(*val), ::testing::ElementsAre("DR_FAKE_Roundabout/vehicle_tracks_901"));
  auto all = ListSplitRecordings(f.data, {Source::kInteraction}, Split::kAll, *splits);
  ASSERT_TRUE(all.ok()) << all.status();
  // "all" is every recording, listed or not (what lanercnn-eval --split all scores).
  EXPECT_THAT(Ids(*all), ::testing::ElementsAre("DR_FAKE_Roundabout/vehicle_tracks_900",
                                                "DR_FAKE_Roundabout/vehicle_tracks_901",
                                                "DR_FAKE_Roundabout/vehicle_tracks_902"));
  // A source without a folder lists nothing; a missing data folder is an error.
  auto none = ListSplitRecordings(f.data, {Source::kArgoverse1}, Split::kAll, *splits);
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->recordings.empty());
  auto missing = ListSplitRecordings(f.data / "nope", {Source::kInteraction}, Split::kAll, *splits);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace lanercnn::scenes
