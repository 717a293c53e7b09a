#include "lanercnn/scenes/splits.h"

#include <fstream>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::scenes {
namespace {

TEST(SplitUnitTest, GroupsWindowsOfOneRecording) {
  EXPECT_EQ(SplitUnitOf("sind", "CHN_SIND-893_451_T-526").unit, "CHN_SIND-893");
  EXPECT_EQ(SplitUnitOf("highd", "DEU_LocationALower26-1_260_T-75").unit, "DEU_LocationA26-1");
  EXPECT_EQ(SplitUnitOf("highd", "DEU_LocationAUpper26-1_9_T-1").unit, "DEU_LocationA26-1");
  EXPECT_EQ(SplitUnitOf("ngsim", "USA_Lanker-2_11_T-1").unit, "USA_Lanker-2");
  EXPECT_EQ(SplitUnitOf("sind", "commonroad_sind/CHN_SIND-893_451_T-526").unit,
            "commonroad_sind/CHN_SIND-893");
  const SplitUnit i = SplitUnitOf("interaction", "DR_USA_Roundabout_FT/vehicle_tracks_004");
  EXPECT_EQ(i.stratum, "DR_USA_Roundabout_FT");
  EXPECT_EQ(i.unit, "DR_USA_Roundabout_FT/vehicle_tracks_004");
}

TEST(AssignSplitsTest, EveryFifthUnitFromTheThirdIsVal) {
  std::vector<std::string> ids;
  for (int i = 0; i < 12; ++i) ids.push_back(absl::StrCat("loc/vehicle_tracks_0", i < 10 ? "0" : "", i));
  const auto a = AssignSplits("interaction", ids);
  std::vector<std::string> val;
  for (const auto& [id, s] : a) if (s == Split::kVal) val.push_back(id);
  EXPECT_THAT(val, ::testing::ElementsAre("loc/vehicle_tracks_002", "loc/vehicle_tracks_007"));
  // Windows of one recording never straddle the split.
  const auto sind = AssignSplits("sind", {"CHN_SIND-1_1_T-2", "CHN_SIND-1_3_T-4", "CHN_SIND-2_1_T-2",
                                          "CHN_SIND-3_1_T-2", "CHN_SIND-3_5_T-9"});
  EXPECT_EQ(sind.at("CHN_SIND-1_1_T-2"), sind.at("CHN_SIND-1_3_T-4"));
  EXPECT_EQ(sind.at("CHN_SIND-3_1_T-2"), Split::kVal);
  EXPECT_EQ(sind.at("CHN_SIND-3_5_T-9"), Split::kVal);
  EXPECT_EQ(AssignSplits("exid", {"DEU_A-1_1_T-2"}).at("DEU_A-1_1_T-2"), Split::kVal);
}

TEST(SplitTableTest, LoadsFilesAndReportsBadLines) {
  const auto dir = lanercnn::testing::MakeTempDir("splits_test");
  std::ofstream(dir / "sind.txt") << MakeSplitFile("sind", {{"a", Split::kTrain}, {"b", Split::kVal}});
  auto table = SplitTable::Load(dir);
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_EQ(table->Of("sind", "a"), Split::kTrain);
  EXPECT_EQ(table->Of("sind", "b"), Split::kVal);
  EXPECT_EQ(table->Of("sind", "c"), std::nullopt);
  EXPECT_TRUE(table->In(Split::kAll, "sind", "c"));
  EXPECT_FALSE(table->In(Split::kVal, "sind", "a"));
  std::ofstream(dir / "bad.txt") << "train x\nmaybe y\n";
  auto bad = SplitTable::Load(dir);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), ::testing::HasSubstr("bad.txt:2"));
}

TEST(SplitTableTest, TheBuiltinSplitIsTheCommittedFiles) {
  auto files = SplitTable::Load(lanercnn::testing::SourcePath("scenes/splits"));
  ASSERT_TRUE(files.ok()) << files.status();
  const SplitTable builtin = SplitTable::Builtin();
  EXPECT_GT(builtin.size(), 1000u);
  EXPECT_EQ(builtin.size(), files->size());
  EXPECT_EQ(builtin.Of("interaction", "DR_USA_Intersection_MA/vehicle_tracks_002"),
            files->Of("interaction", "DR_USA_Intersection_MA/vehicle_tracks_002"));
  EXPECT_EQ(builtin.Of("sind", "CHN_SIND-8101_1_T-75"), Split::kTrain);
  auto empty = SplitTable::LoadOrBuiltin({});
  ASSERT_TRUE(empty.ok());
  EXPECT_EQ(empty->size(), builtin.size());
  EXPECT_FALSE(SplitTable::LoadOrBuiltin("/nonexistent/splits").ok());
}

}  // namespace
}  // namespace lanercnn::scenes
