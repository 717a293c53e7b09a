#include "epoch_order.h"

#include <map>
#include <numeric>
#include <set>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace lanercnn::train {
namespace {

// 900 samples of source 0, 90 of source 1, 10 of source 2, interleaved.
std::vector<int32_t> ThreeSources() {
  std::vector<int32_t> s;
  for (int i = 0; i < 900; ++i) s.push_back(0);
  for (int i = 0; i < 90; ++i) s.push_back(1);
  for (int i = 0; i < 10; ++i) s.push_back(2);
  return s;
}

std::map<int32_t, int> DrawsPerSource(const std::vector<size_t>& order, const std::vector<int32_t>& src) {
  std::map<int32_t, int> n;
  for (size_t i : order) ++n[src[i]];
  return n;
}

TEST(SourceQuotasTest, ExponentOneIsProportionalAndZeroIsEqual) {
  const std::vector<int64_t> counts = {900, 90, 10};
  EXPECT_THAT(SourceQuotas(counts, 1.0), ::testing::ElementsAre(900, 90, 10));
  EXPECT_THAT(SourceQuotas(counts, 0.0), ::testing::ElementsAre(334, 333, 333));
  const std::vector<int64_t> half = SourceQuotas(counts, 0.5);  // 703.4 : 222.4 : 74.1
  EXPECT_EQ(std::accumulate(half.begin(), half.end(), int64_t{0}), 1000);
  EXPECT_THAT(half, ::testing::ElementsAre(703, 223, 74));
  EXPECT_THAT(SourceQuotas(std::vector<int64_t>{5, 0, 5}, 0.0), ::testing::ElementsAre(5, 0, 5));
}

TEST(EpochOrderTest, ExponentOneVisitsEverySampleOnce) {
  const std::vector<int32_t> src = ThreeSources();
  std::vector<size_t> order = EpochOrder(src, 7, 0);
  ASSERT_EQ(order.size(), src.size());
  EXPECT_NE(order[0] + 1, order[1]) << "shuffled";
  std::sort(order.begin(), order.end());
  for (size_t i = 0; i < order.size(); ++i) ASSERT_EQ(order[i], i);
}

TEST(EpochOrderTest, EqualSharesRepeatSmallSourcesEvenlyAndSubsampleLargeOnes) {
  const std::vector<int32_t> src = ThreeSources();
  const std::vector<size_t> order = EpochOrder(src, 7, 3, 0.0);
  ASSERT_EQ(order.size(), src.size());
  const auto draws = DrawsPerSource(order, src);
  EXPECT_EQ(draws.at(0), 334);
  EXPECT_EQ(draws.at(1), 333);
  EXPECT_EQ(draws.at(2), 333);
  std::map<size_t, int> uses;
  for (size_t i : order) ++uses[i];
  for (const auto& [i, n] : uses) {
    if (src[i] == 0) {
      EXPECT_EQ(n, 1) << "a large source's sample is used at most once";
    } else if (src[i] == 1) {
      EXPECT_TRUE(n == 3 || n == 4) << i << ": " << n;
    } else {
      EXPECT_TRUE(n == 33 || n == 34) << i << ": " << n;
    }
  }
  // The draws of the sources are mixed, not in blocks.
  std::set<int32_t> first_hundred;
  for (size_t k = 0; k < 100; ++k) first_hundred.insert(src[order[k]]);
  EXPECT_EQ(first_hundred.size(), 3u);
}

TEST(EpochOrderTest, DeterministicPerSeedAndEpoch) {
  const std::vector<int32_t> src = ThreeSources();
  EXPECT_EQ(EpochOrder(src, 7, 2, 0.5), EpochOrder(src, 7, 2, 0.5));
  EXPECT_NE(EpochOrder(src, 7, 2, 0.5), EpochOrder(src, 7, 3, 0.5));
  EXPECT_NE(EpochOrder(src, 8, 2, 0.5), EpochOrder(src, 7, 2, 0.5));
  // Each epoch subsamples the large source differently.
  std::set<size_t> a, b;
  for (size_t i : EpochOrder(src, 7, 0, 0.0)) if (src[i] == 0) a.insert(i);
  for (size_t i : EpochOrder(src, 7, 1, 0.0)) if (src[i] == 0) b.insert(i);
  EXPECT_NE(a, b);
  EXPECT_TRUE(EpochOrder(std::vector<int32_t>{}, 1, 0, 0.0).empty());
}

}  // namespace
}  // namespace lanercnn::train
