#include "bf16_gemm.h"

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>

namespace lanercnn::model {
namespace {

// Compiled for AVX-512 BF16 whatever -march says; called only where the CPU
// has it (Bf16CpuSupported), so the binary still runs on an AVX2 host.
#define LANERCNN_BF16_TARGET __attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16")))

std::atomic<int> disabled_for_testing{0};

// Output columns per panel: four 16-float registers per row.
constexpr int64_t kPanel = 64;
// 64 pairs of a 64-wide panel are 16 KB: a block stays in L1 while every
// row tile uses it.
constexpr int64_t kPairBlock = 64;
// Six rows of up to four accumulators (24 registers) hide the dot product's
// latency and leave room for the panel's four registers and the broadcast.
constexpr int kTileRows = 6;

int64_t RoundUp16(int64_t n) { return (n + 15) / 16 * 16; }
// Words a panel-packed operand of `pairs` x `cols` holds (Bf16Matrix).
int64_t PanelWords(int64_t pairs, int64_t cols) { return pairs * RoundUp16(cols); }
__mmask16 FirstLanes(int64_t n) {
  return static_cast<__mmask16>(n >= 16 ? 0xffffu : n <= 0 ? 0u : (1u << n) - 1u);
}

// dst (rows x dst_cols bf16, row-major, dst_cols even) = src rounded to
// nearest even, columns [cols, dst_cols) zero.
LANERCNN_BF16_TARGET void RoundRows(const float* src, int64_t rows, int64_t cols, int64_t stride,
                                    uint32_t* dst_words, int64_t dst_cols) {
  auto* dst = reinterpret_cast<uint16_t*>(dst_words);
  for (int64_t r = 0; r < rows; ++r) {
    const float* s = src + r * stride;
    uint16_t* d = dst + r * dst_cols;
    for (int64_t j = 0; j < dst_cols; j += 16) {
      const __m512 v = _mm512_maskz_loadu_ps(FirstLanes(cols - j), s + j);
      _mm256_mask_storeu_epi16(d + j, FirstLanes(dst_cols - j), (__m256i)_mm512_cvtneps_pbh(v));
    }
  }
}

// dst[p dst_stride + j] = the word of (src row 2p, src row 2p + 1) at column
// j, rounded (low half the even row; an odd last row pairs with zero), for
// j < cols; zero words for cols <= j < dst_cols.
LANERCNN_BF16_TARGET void PairRows(const float* src, int64_t rows, int64_t cols, int64_t stride,
                                   uint32_t* dst, int64_t dst_stride, int64_t dst_cols) {
  // Lane 2j takes row 0's column j, lane 2j + 1 row 1's.
  alignas(64) static constexpr uint16_t kInterleave[32] = {
      0, 16, 1, 17, 2,  18, 3,  19, 4,  20, 5,  21, 6,  22, 7,  23,
      8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31};
  const __m512i idx = _mm512_load_si512(kInterleave);
  for (int64_t p = 0; 2 * p < rows; ++p) {
    const float* s0 = src + 2 * p * stride;
    const bool has_second = 2 * p + 1 < rows;
    uint32_t* d = dst + p * dst_stride;
    for (int64_t j = 0; j < dst_cols; j += 16) {
      const __mmask16 m = FirstLanes(cols - j);
      const __m256i lo = (__m256i)_mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, s0 + j));
      const __m256i hi =
          has_second ? (__m256i)_mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, s0 + stride + j))
                     : _mm256_setzero_si256();
      const __m512i both = _mm512_inserti64x4(_mm512_castsi256_si512(lo), hi, 1);
      _mm512_mask_storeu_epi32(d + j, FirstLanes(dst_cols - j),
                               _mm512_permutexvar_epi16(idx, both));
    }
  }
}

// The panel layout of Bf16Matrix from src (rows x cols): panel q (columns
// [64q, 64q + 64)) is pairs x width_q words at dst + 64 q pairs, width_q its
// columns rounded up to 16.
LANERCNN_BF16_TARGET void PackPanels(const float* src, int64_t rows, int64_t cols, int64_t stride,
                                     uint32_t* dst) {
  const int64_t pairs = (rows + 1) / 2;
  for (int64_t j0 = 0; j0 < cols; j0 += kPanel) {
    const int64_t n = std::min(kPanel, cols - j0);
    const int64_t width = RoundUp16(n);
    PairRows(src + j0, rows, n, stride, dst + j0 * pairs, width, width);
  }
}

template <int MR, int NR>
LANERCNN_BF16_TARGET inline void Tile(const uint32_t* a, int64_t a_row, int64_t a_pair,
                                      const uint32_t* b, int64_t width, int64_t pairs, float* c,
                                      int64_t c_row, __mmask16 last, bool load_c) {
  __m512 acc[MR][NR];
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r) {
#pragma GCC unroll 4
    for (int q = 0; q < NR; ++q) {
      const __mmask16 m = q == NR - 1 ? last : static_cast<__mmask16>(0xffff);
      acc[r][q] = load_c ? _mm512_maskz_loadu_ps(m, c + r * c_row + 16 * q) : _mm512_setzero_ps();
    }
  }
  for (int64_t p = 0; p < pairs; ++p) {
    const uint32_t* bp = b + p * width;
    __m512bh bq[NR];
#pragma GCC unroll 4
    for (int q = 0; q < NR; ++q) bq[q] = (__m512bh)_mm512_loadu_si512(bp + 16 * q);
    const uint32_t* ap = a + p * a_pair;
#pragma GCC unroll 8
    for (int r = 0; r < MR; ++r) {
      const __m512bh av = (__m512bh)_mm512_set1_epi32(static_cast<int>(ap[r * a_row]));
#pragma GCC unroll 4
      for (int q = 0; q < NR; ++q) acc[r][q] = _mm512_dpbf16_ps(acc[r][q], av, bq[q]);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r) {
#pragma GCC unroll 4
    for (int q = 0; q < NR; ++q) {
      const __mmask16 m = q == NR - 1 ? last : static_cast<__mmask16>(0xffff);
      _mm512_mask_storeu_ps(c + r * c_row + 16 * q, m, acc[r][q]);
    }
  }
}

// One panel: c's `cols` (<= 64) columns (+)= A times the panel b (pairs x
// width words).
template <int NR>
LANERCNN_BF16_TARGET void Panel(const uint32_t* a, int64_t a_row, int64_t a_pair, int64_t rows,
                                int64_t pairs, const uint32_t* b, int64_t cols, float* c,
                                int64_t c_row, bool accumulate) {
  constexpr int64_t width = 16 * NR;
  const __mmask16 last = FirstLanes(cols - 16 * (NR - 1));
  for (int64_t p0 = 0; p0 < pairs; p0 += kPairBlock) {
    const int64_t pb = std::min(kPairBlock, pairs - p0);
    const bool load_c = accumulate || p0 > 0;
    const uint32_t* ab = a + p0 * a_pair;
    const uint32_t* bb = b + p0 * width;
    int64_t i = 0;
    for (; i + kTileRows <= rows; i += kTileRows) {
      Tile<kTileRows, NR>(ab + i * a_row, a_row, a_pair, bb, width, pb, c + i * c_row, c_row,
                          last, load_c);
    }
    const uint32_t* at = ab + i * a_row;
    float* ct = c + i * c_row;
    switch (rows - i) {
      case 5: Tile<5, NR>(at, a_row, a_pair, bb, width, pb, ct, c_row, last, load_c); break;
      case 4: Tile<4, NR>(at, a_row, a_pair, bb, width, pb, ct, c_row, last, load_c); break;
      case 3: Tile<3, NR>(at, a_row, a_pair, bb, width, pb, ct, c_row, last, load_c); break;
      case 2: Tile<2, NR>(at, a_row, a_pair, bb, width, pb, ct, c_row, last, load_c); break;
      case 1: Tile<1, NR>(at, a_row, a_pair, bb, width, pb, ct, c_row, last, load_c); break;
      default: break;
    }
  }
}

// c (rows x cols, row stride c_row) (+)= A B. A's (row i, pair p) word is
// a[i a_row + p a_pair], so one kernel reads A row-major (the forward,
// a_pair = 1) and A^T from row-pair words (a_row = 1); b is panel-packed.
// pairs > 0.
LANERCNN_BF16_TARGET void Gemm(const uint32_t* a, int64_t a_row, int64_t a_pair, int64_t rows,
                               int64_t pairs, const uint32_t* b, int64_t cols, float* c,
                               int64_t c_row, bool accumulate) {
  for (int64_t j0 = 0; j0 < cols; j0 += kPanel) {
    const int64_t n = std::min(kPanel, cols - j0);
    const uint32_t* panel = b + j0 * pairs;
    float* cp = c + j0;
    switch (RoundUp16(n) / 16) {
      case 4: Panel<4>(a, a_row, a_pair, rows, pairs, panel, n, cp, c_row, accumulate); break;
      case 3: Panel<3>(a, a_row, a_pair, rows, pairs, panel, n, cp, c_row, accumulate); break;
      case 2: Panel<2>(a, a_row, a_pair, rows, pairs, panel, n, cp, c_row, accumulate); break;
      default: Panel<1>(a, a_row, a_pair, rows, pairs, panel, n, cp, c_row, accumulate); break;
    }
  }
}

// Per-thread scratch for the rounded activations: chunk-sized, reused.
std::vector<uint32_t>& Scratch(int which, size_t words) {
  thread_local std::vector<uint32_t> buffers[2];
  std::vector<uint32_t>& b = buffers[which];
  if (b.size() < words) b.resize(words);
  return b;
}

}  // namespace

bool Bf16CpuSupported() {
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512vl") &&
                          __builtin_cpu_supports("avx512bf16");
  return has;
}

bool Bf16Enabled() {
  return Bf16CpuSupported() && disabled_for_testing.load(std::memory_order_relaxed) == 0;
}

Bf16Matrix Bf16Matrix::Pack(Eigen::Ref<const RowMatrix> b) {
  if (!Bf16CpuSupported()) std::abort();  // A caller bug: packing is offered only where the kernel runs.
  Bf16Matrix m;
  m.rows_ = b.rows();
  m.cols_ = b.cols();
  m.words_.assign(static_cast<size_t>(PanelWords(m.pairs(), m.cols_)), 0u);
  if (m.rows_ > 0) PackPanels(b.data(), b.rows(), b.cols(), b.outerStride(), m.words_.data());
  return m;
}

void Bf16Multiply(Eigen::Ref<const RowMatrix> a, const Bf16Matrix& b, Eigen::Ref<RowMatrix> c,
                  bool accumulate) {
  const int64_t rows = a.rows();
  if (rows == 0 || c.cols() == 0) return;
  if (b.pairs() == 0) {
    if (!accumulate) c.setZero();
    return;
  }
  // The rows rounded, their inner dimension padded to b's pairs.
  const int64_t padded = 2 * b.pairs();
  std::vector<uint32_t>& words = Scratch(0, static_cast<size_t>(rows * padded / 2));
  RoundRows(a.data(), rows, a.cols(), a.outerStride(), words.data(), padded);
  Gemm(words.data(), padded / 2, 1, rows, b.pairs(), b.words(), b.cols(), c.data(),
       c.outerStride(), accumulate);
}

void Bf16AddTransposedProduct(Eigen::Ref<const RowMatrix> a, Eigen::Ref<const RowMatrix> b,
                              Eigen::Ref<RowMatrix> c) {
  const int64_t rows = a.rows(), k = a.cols(), n = b.cols();
  if (rows == 0 || k == 0 || n == 0) return;
  const int64_t pairs = (rows + 1) / 2;
  std::vector<uint32_t>& left = Scratch(0, static_cast<size_t>(pairs * k));
  std::vector<uint32_t>& right = Scratch(1, static_cast<size_t>(PanelWords(pairs, n)));
  PairRows(a.data(), rows, k, a.outerStride(), left.data(), k, k);
  PackPanels(b.data(), rows, n, b.outerStride(), right.data());
  Gemm(left.data(), 1, k, k, pairs, right.data(), n, c.data(), c.outerStride(), true);
}

ScopedBf16DisableForTesting::ScopedBf16DisableForTesting() { disabled_for_testing.fetch_add(1); }
ScopedBf16DisableForTesting::~ScopedBf16DisableForTesting() { disabled_for_testing.fetch_sub(1); }

}  // namespace lanercnn::model
