// Row-chunk parallelism for the engine's kernels: the rows of a node (or
// pair) matrix are cut into fixed chunks that OpenMP hands to the cores; each
// chunk's work, GEMMs included, runs on one thread (Eigen's own threading is
// off, see cmake/LanercnnOptions.cmake). Chunks are fixed-size and each
// writes only its own rows, so results do not depend on the thread count.
#ifndef LANERCNN_MODEL_SRC_PARALLEL_H_
#define LANERCNN_MODEL_SRC_PARALLEL_H_

#include <algorithm>
#include <cstdint>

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

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_SRC_PARALLEL_H_
