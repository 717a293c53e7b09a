// Row-chunk parallelism for the engine's kernels: the rows of a node (or
// pair) matrix are cut into fixed chunks that OpenMP hands to the cores; each
// chunk's work, GEMMs included, runs on one thread (Eigen's own threading is
// off, see cmake/LanercnnOptions.cmake). Chunks are fixed-size and each
// writes only its own rows, so results do not depend on the thread count.
// Sums across chunks (weight gradients) go through SumOverRowChunks, which
// keeps that promise by adding per-chunk partials in chunk order.
#ifndef LANERCNN_MODEL_SRC_PARALLEL_H_
#define LANERCNN_MODEL_SRC_PARALLEL_H_

#include <algorithm>
#include <cstdint>
#include <vector>

namespace lanercnn::model {

// 256 rows of a fused LaneConv aggregate (15 x 64 floats) are ~1 MB: the
// chunk's gather and GEMM stay in the L2 cache.
inline constexpr int64_t kRowChunk = 256;

// f(begin, end) for consecutive row ranges of at most `chunk` rows covering
// [0, rows); in parallel when there is more than one chunk.
template <typename F>
void ForEachRowChunk(int64_t rows, int64_t chunk, F&& f) {
  const int64_t chunks = (rows + chunk - 1) / chunk;
  if (chunks <= 1) {
    if (rows > 0) f(int64_t{0}, rows);
    return;
  }
#pragma omp parallel for schedule(dynamic, 1)
  for (int64_t c = 0; c < chunks; ++c) {
    const int64_t begin = c * chunk;
    f(begin, std::min(rows, begin + chunk));
  }
}

// total += the sum over the same chunks of what f(begin, end, partial) adds
// into `partial`. Each chunk adds into its own zeroed partial and the partials
// are added to `total` in chunk order, so the bits do not depend on the
// thread count or the schedule. One chunk adds into `total` directly.
template <typename Matrix, typename F>
void SumOverRowChunks(int64_t rows, int64_t chunk, Matrix& total, F&& f) {
  const int64_t chunks = (rows + chunk - 1) / chunk;
  if (chunks <= 1) {
    if (rows > 0) f(int64_t{0}, rows, total);
    return;
  }
  std::vector<Matrix> partials(static_cast<size_t>(chunks),
                               Matrix::Zero(total.rows(), total.cols()));
  ForEachRowChunk(rows, chunk, [&](int64_t begin, int64_t end) {
    f(begin, end, partials[static_cast<size_t>(begin / chunk)]);
  });
  for (const Matrix& partial : partials) total += partial;
}

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_SRC_PARALLEL_H_
