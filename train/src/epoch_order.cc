#include "epoch_order.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace lanercnn::train {

uint64_t MixSeeds(uint64_t a, uint64_t b) {
  uint64_t x = a ^ (b + 0x9e3779b97f4a7c15ull + (a << 6) + (a >> 2));
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdull;
  x ^= x >> 33;
  return x;
}

std::vector<int64_t> SourceQuotas(std::span<const int64_t> counts, double source_exponent) {
  const int64_t total = std::accumulate(counts.begin(), counts.end(), int64_t{0});
  std::vector<int64_t> quota(counts.size(), 0);
  double weight_sum = 0.0;
  for (int64_t c : counts) weight_sum += c > 0 ? std::pow(static_cast<double>(c), source_exponent) : 0.0;
  if (total == 0 || weight_sum <= 0.0) return quota;
  std::vector<std::pair<double, size_t>> remainders;
  int64_t given = 0;
  for (size_t s = 0; s < counts.size(); ++s) {
    if (counts[s] <= 0) continue;
    const double exact =
        static_cast<double>(total) * std::pow(static_cast<double>(counts[s]), source_exponent) / weight_sum;
    quota[s] = static_cast<int64_t>(std::floor(exact));
    given += quota[s];
    remainders.emplace_back(exact - std::floor(exact), s);
  }
  // Ties go to the lower source id, so the quotas do not depend on the sort.
  std::stable_sort(remainders.begin(), remainders.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  for (size_t k = 0; given < total && k < remainders.size(); ++k, ++given) ++quota[remainders[k].second];
  return quota;
}

std::vector<size_t> EpochOrder(std::span<const int32_t> source_of_sample, uint64_t seed, int epoch,
                               double source_exponent) {
  const size_t n = source_of_sample.size();
  std::mt19937_64 rng(MixSeeds(seed, 0x100000000ull + static_cast<uint64_t>(epoch)));
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  if (source_exponent == 1.0) {
    std::shuffle(order.begin(), order.end(), rng);
    return order;
  }
  int32_t sources = 0;
  for (int32_t s : source_of_sample) sources = std::max(sources, s + 1);
  std::vector<std::vector<size_t>> members(static_cast<size_t>(sources));
  for (size_t i = 0; i < n; ++i) members[source_of_sample[i]].push_back(i);
  std::vector<int64_t> counts;
  for (const auto& m : members) counts.push_back(static_cast<int64_t>(m.size()));
  const std::vector<int64_t> quota = SourceQuotas(counts, source_exponent);
  order.clear();
  for (size_t s = 0; s < members.size(); ++s) {
    std::vector<size_t> pool = members[s];
    for (int64_t drawn = 0; drawn < quota[s];) {
      std::shuffle(pool.begin(), pool.end(), rng);
      const auto take = std::min<int64_t>(quota[s] - drawn, static_cast<int64_t>(pool.size()));
      order.insert(order.end(), pool.begin(), pool.begin() + take);
      drawn += take;
    }
  }
  std::shuffle(order.begin(), order.end(), rng);
  return order;
}

}  // namespace lanercnn::train
