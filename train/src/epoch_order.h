// EpochOrder: the order in which one training epoch visits the samples, and
// how much of it each source gets.
//
// An epoch is as many draws as there are samples. With source_exponent 1 it
// is one seeded shuffle of every sample (each seen once, sources in
// proportion to their size). With source_exponent a < 1 the draws are shared
// among the sources in proportion to count^a (a = 0: equal shares), so that
// a large source does not drown a small one: a source with more draws than
// samples goes through its samples in fresh shuffles (each used ⌊q/n⌋ or
// ⌈q/n⌉ times), one with fewer uses a seeded subset, different each epoch.
// The draws of all sources are then shuffled together. The order is a
// function of (source of every sample, seed, epoch, exponent) only.
#ifndef LANERCNN_TRAIN_SRC_EPOCH_ORDER_H_
#define LANERCNN_TRAIN_SRC_EPOCH_ORDER_H_

#include <cstdint>
#include <span>
#include <vector>

namespace lanercnn::train {

// The trainer's seed stream: one well-mixed seed from two (a run's seed and
// an epoch or step number).
uint64_t MixSeeds(uint64_t a, uint64_t b);

// Draws per source (index = source id; sources without samples get none):
// the largest-remainder rounding of total * count^a / Σ count^a.
std::vector<int64_t> SourceQuotas(std::span<const int64_t> counts, double source_exponent);

// `source_of_sample[i]` is sample i's source id (>= 0).
std::vector<size_t> EpochOrder(std::span<const int32_t> source_of_sample, uint64_t seed, int epoch,
                               double source_exponent = 1.0);

}  // namespace lanercnn::train

#endif  // LANERCNN_TRAIN_SRC_EPOCH_ORDER_H_
