// BF16 matrix products (bf16 operands, fp32 accumulation and output) against
// the fp32 Eigen products the native trainer runs, on the network's own
// shapes, in one run: what BF16 would buy the trainer on this machine.
//
// Products (C = 64 channels, K = 15C = 960, LaneConv's fused width), each as
// the trainer calls it on one row chunk (256 rows for LaneConv, model/src/
// parallel.h) and, for reference, on 8 000 rows at once as BM_EigenGemm does:
//   fwd   Y  = A W             rows x 960 times 960 x 64   (LaneConv forward)
//   dx    dF += A' Wt          the same shape: the gradient gathered over the
//                              reversed edges times the transposed blocks
//   dw    dW += A^T dY         960 x rows times rows x 64  (weight gradient)
//   fc64  Y  = X W             rows x 64 times 64 x 64     (W_out, MLPs), rows 1024
// Variants:
//   fp32_eigen        the trainer's Eigen expression, fp32 throughout
//   bf16_own          an AVX-512 BF16 kernel (_mm512_dpbf16_ps) on operands
//                     already in bf16 (the conversion fused into the gather)
//   bf16_own_cvt      the same, converting the fp32 activations every call
//   bf16_dnnl         oneDNN's matmul, one primitive per shape, bf16 operands
//   bf16_dnnl_cvt     the same, converting the fp32 activations every call
//   bf16_dnnl_rt      oneDNN's matmul with the row count a runtime dimension
//                     (one primitive for every chunk size)
// Weights are converted (and packed) once per step, outside the timed loop.
// threads:T runs T independent single-threaded products at once, as the
// trainer's T workers do; GFLOPs is their sum.
// Also: BM_Bf16Convert (fp32 -> bf16 of a 256 x 960 chunk, own and oneDNN's
// reorder), BM_DnnlCreate (primitive creation, cache off and on), and
// BM_Bf16Error (relative Frobenius error against fp64, as counters).
//
// The trainer's kernel grew out of the own kernel here and now lives in
// model/src/bf16_gemm.{h,cc} (any output width, masked tails); this file
// keeps its fixed 64-wide copy as the record of the measurements in
// docs/training.md ("BF16 products"), which the library kernel's
// BM_NativeStep/bf16 figures follow.
// Built only where oneDNN is installed (libdnnl-dev, bench/CMakeLists.txt).
//   ONEDNN_VERBOSE=1 build-bf16/bench/bf16_gemm_bench --benchmark_filter=dnnl/fwd/rows:256/
//   build-bf16/bench/bf16_gemm_bench --benchmark_repetitions=3
//       --benchmark_enable_random_interleaving=true --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>
#include <oneapi/dnnl/dnnl.hpp>

#include "lanercnn/model/model_config.h"

// GCC 12 reports its own _mm512_undefined_ps as uninitialised where Eigen's
// AVX-512 transposes are inlined here (GCC bug 105593, the -Wmaybe-
// uninitialized noise that cmake/LanercnnOptions.cmake silences for every
// target, in its definite form).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace lanercnn::bench {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Bf16 = std::vector<uint16_t>;

// The kernels below are compiled for AVX-512 BF16 whatever -march says, and
// run only where the CPU has it, so one binary serves every host.
#define LANERCNN_BF16_TARGET __attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16")))

bool HasAvx512Bf16() {
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512vl") &&
                          __builtin_cpu_supports("avx512bf16");
  return has;
}

// Round to nearest even, as VCVTNEPS2BF16 does (which also flushes
// denormals); used where the CPU lacks the instruction.
uint16_t ToBf16(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<uint16_t>((u >> 16) | 0x40u);
  u += 0x7fffu + ((u >> 16) & 1u);
  return static_cast<uint16_t>(u >> 16);
}

float FromBf16(uint16_t h) {
  const uint32_t u = static_cast<uint32_t>(h) << 16;
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

// ---- fp32 -> bf16 conversions --------------------------------------------

LANERCNN_BF16_TARGET void ConvertRowsAvx512(const float* src, int64_t rows, int64_t cols,
                                            int64_t stride, uint16_t* dst) {
  for (int64_t r = 0; r < rows; ++r) {
    const float* s = src + r * stride;
    uint16_t* d = dst + r * cols;
    for (int64_t j = 0; j < cols; j += 16) {
      const int64_t left = std::min<int64_t>(16, cols - j);
      const __mmask16 m = static_cast<__mmask16>((1u << left) - 1u);
      const __m256i v = (__m256i)_mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, s + j));
      _mm256_mask_storeu_epi16(d + j, m, v);
    }
  }
}

// dst (rows x cols bf16, row-major) = src (row stride `stride`).
void ConvertRows(const float* src, int64_t rows, int64_t cols, int64_t stride, uint16_t* dst) {
  if (HasAvx512Bf16()) return ConvertRowsAvx512(src, rows, cols, stride, dst);
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t j = 0; j < cols; ++j) dst[r * cols + j] = ToBf16(src[r * stride + j]);
  }
}

LANERCNN_BF16_TARGET void InterleaveRowPairsAvx512(const float* src, int64_t rows, int64_t cols,
                                                   int64_t stride, uint16_t* dst) {
  // Lane 2j takes row 0's column j, lane 2j + 1 row 1's.
  alignas(64) static constexpr uint16_t kInterleave[32] = {
      0, 16, 1, 17, 2,  18, 3,  19, 4,  20, 5,  21, 6,  22, 7,  23,
      8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31};
  const __m512i idx = _mm512_load_si512(kInterleave);
  for (int64_t p = 0; 2 * p < rows; ++p) {
    const float* s0 = src + 2 * p * stride;
    const bool has_second = 2 * p + 1 < rows;
    uint16_t* d = dst + 2 * p * cols;
    for (int64_t j = 0; j < cols; j += 16) {
      const int64_t left = std::min<int64_t>(16, cols - j);
      const __mmask16 m = static_cast<__mmask16>((1u << left) - 1u);
      const __m256i lo = (__m256i)_mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, s0 + j));
      const __m256i hi = has_second
                             ? (__m256i)_mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, s0 + stride + j))
                             : _mm256_setzero_si256();
      const __m512i both = _mm512_inserti64x4(_mm512_castsi256_si512(lo), hi, 1);
      const __mmask32 m2 = static_cast<__mmask32>((uint64_t{1} << (2 * left)) - 1u);
      _mm512_mask_storeu_epi16(d + 2 * j, m2, _mm512_permutexvar_epi16(idx, both));
    }
  }
}

// The pair layout _mm512_dpbf16_ps multiplies: dst[(p cols + j) 2 + h] =
// src row 2p + h, column j (an odd last row pairs with zeros). It is both the
// packed right operand of every product and, for A^T dY, the left one.
void InterleaveRowPairs(const float* src, int64_t rows, int64_t cols, int64_t stride,
                        uint16_t* dst) {
  if (HasAvx512Bf16()) return InterleaveRowPairsAvx512(src, rows, cols, stride, dst);
  for (int64_t p = 0; 2 * p < rows; ++p) {
    for (int64_t j = 0; j < cols; ++j) {
      for (int64_t h = 0; h < 2; ++h) {
        const int64_t r = 2 * p + h;
        dst[(p * cols + j) * 2 + h] = r < rows ? ToBf16(src[r * stride + j]) : uint16_t{0};
      }
    }
  }
}

// ---- the AVX-512 BF16 kernel -----------------------------------------------

// Output columns: the network's channels, four 16-float registers per row.
constexpr int kN = 64;
// 64 pairs of B are 16 KB: a block stays in L1 while every row tile uses it.
constexpr int kPairBlock = 64;
// Six rows of four accumulators (24 registers) hide the dot product's
// latency and leave room for B's four registers and the broadcast.
constexpr int kTileRows = 6;

template <int MR>
LANERCNN_BF16_TARGET inline void Bf16Tile(const uint32_t* a, int64_t a_row, int64_t a_pair,
                                          const uint32_t* b, int pairs, float* c, int64_t c_row,
                                          bool load_c) {
  __m512 acc[MR][4];
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r) {
#pragma GCC unroll 4
    for (int q = 0; q < 4; ++q) {
      acc[r][q] = load_c ? _mm512_loadu_ps(c + r * c_row + 16 * q) : _mm512_setzero_ps();
    }
  }
  for (int p = 0; p < pairs; ++p) {
    const uint32_t* bp = b + static_cast<int64_t>(p) * kN;
    const __m512bh b0 = (__m512bh)_mm512_loadu_si512(bp);
    const __m512bh b1 = (__m512bh)_mm512_loadu_si512(bp + 16);
    const __m512bh b2 = (__m512bh)_mm512_loadu_si512(bp + 32);
    const __m512bh b3 = (__m512bh)_mm512_loadu_si512(bp + 48);
    const uint32_t* ap = a + p * a_pair;
#pragma GCC unroll 8
    for (int r = 0; r < MR; ++r) {
      const __m512bh av = (__m512bh)_mm512_set1_epi32(static_cast<int>(ap[r * a_row]));
      acc[r][0] = _mm512_dpbf16_ps(acc[r][0], av, b0);
      acc[r][1] = _mm512_dpbf16_ps(acc[r][1], av, b1);
      acc[r][2] = _mm512_dpbf16_ps(acc[r][2], av, b2);
      acc[r][3] = _mm512_dpbf16_ps(acc[r][3], av, b3);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r) {
#pragma GCC unroll 4
    for (int q = 0; q < 4; ++q) _mm512_storeu_ps(c + r * c_row + 16 * q, acc[r][q]);
  }
}

// c (rows x 64, row stride c_row) = or += A B. A's (row i, pair p) is the
// 32-bit pair at a[i a_row + p a_pair]; b holds `pairs` x 64 pairs
// (InterleaveRowPairs). The pair strides let one kernel read A row-major (the
// forward, a_pair = 1) and A^T from a row-pair interleaved A (a_row = 1).
LANERCNN_BF16_TARGET void Bf16Gemm64Avx512(const uint32_t* a, int64_t a_row, int64_t a_pair,
                                           int64_t rows, int pairs, const uint32_t* b, float* c,
                                           int64_t c_row, bool accumulate) {
  for (int p0 = 0; p0 < pairs; p0 += kPairBlock) {
    const int pb = std::min(kPairBlock, pairs - p0);
    const bool load_c = accumulate || p0 > 0;
    const uint32_t* ab = a + p0 * a_pair;
    const uint32_t* bb = b + static_cast<int64_t>(p0) * kN;
    int64_t i = 0;
    for (; i + kTileRows <= rows; i += kTileRows) {
      Bf16Tile<kTileRows>(ab + i * a_row, a_row, a_pair, bb, pb, c + i * c_row, c_row, load_c);
    }
    const int64_t left = rows - i;
    const uint32_t* at = ab + i * a_row;
    float* ct = c + i * c_row;
    switch (left) {
      case 5: Bf16Tile<5>(at, a_row, a_pair, bb, pb, ct, c_row, load_c); break;
      case 4: Bf16Tile<4>(at, a_row, a_pair, bb, pb, ct, c_row, load_c); break;
      case 3: Bf16Tile<3>(at, a_row, a_pair, bb, pb, ct, c_row, load_c); break;
      case 2: Bf16Tile<2>(at, a_row, a_pair, bb, pb, ct, c_row, load_c); break;
      case 1: Bf16Tile<1>(at, a_row, a_pair, bb, pb, ct, c_row, load_c); break;
      default: break;
    }
  }
}

// ---- the products ----------------------------------------------------------

enum class Product { kFwd, kDx, kDw, kFc64 };

const char* Name(Product p) {
  switch (p) {
    case Product::kFwd: return "fwd";
    case Product::kDx: return "dx";
    case Product::kDw: return "dw";
    case Product::kFc64: return "fc64";
  }
  return "?";
}

// One product's operands, shaped as the trainer holds them: `a` rows x k
// (activations, post-ReLU; for dx gathered gradients), `b` k x 64 weights (Kaiming-uniform, as
// lane_conv.cc initialises them) or, for dw, rows x 64 output gradients; `c`
// the fp32 output (rows x 64, or k x 64 for dw).
struct Operands {
  Product product;
  int64_t rows, k;
  RowMatrix a, b, c;
  Bf16 a16, b16;  // a16 row-major (fwd, dx, fc64) or row-pair interleaved (dw)

  Operands(Product p, int64_t r, uint32_t seed) : product(p), rows(r) {
    const model::ModelConfig config;
    const int64_t ch = config.channels;
    k = p == Product::kFc64 ? ch : static_cast<int64_t>(config.num_relations() + 1) * ch;
    std::mt19937 rng(seed);
    std::normal_distribution<float> normal(0.f, 1.f);
    std::uniform_real_distribution<float> uniform(-1.f, 1.f);
    a.resize(rows, k);
    if (p == Product::kDx) {
      // Gathered output gradients: signed, far below the activations' scale.
      for (int64_t i = 0; i < a.size(); ++i) a.data()[i] = 1e-3f * normal(rng);
    } else {
      for (int64_t i = 0; i < a.size(); ++i) a.data()[i] = std::max(0.f, normal(rng));
    }
    if (p == Product::kDw) {
      b.resize(rows, ch);
      for (int64_t i = 0; i < b.size(); ++i) b.data()[i] = 1e-3f * normal(rng);
      c = RowMatrix::Zero(k, ch);
    } else {
      b.resize(k, ch);
      const float scale = std::sqrt(3.f / static_cast<float>(ch));
      for (int64_t i = 0; i < b.size(); ++i) b.data()[i] = scale * uniform(rng);
      c = RowMatrix::Zero(rows, ch);
    }
    a16.resize(static_cast<size_t>((rows + 1) / 2 * 2 * k));
    b16.resize(static_cast<size_t>((b.rows() + 1) / 2 * 2 * ch));
    ConvertActivations();
    ConvertWeights();
  }

  bool accumulates() const { return product == Product::kDx || product == Product::kDw; }
  double flops() const { return 2.0 * static_cast<double>(rows) * static_cast<double>(k) * kN; }

  // What a step converts once: the weights (fwd, dx, fc64); for dw the right
  // operand is an activation gradient and is converted with `a`.
  void ConvertWeights() {
    if (product != Product::kDw) InterleaveRowPairs(b.data(), b.rows(), b.cols(), b.cols(), b16.data());
  }
  // What every call converts: the activations.
  void ConvertActivations() {
    if (product == Product::kDw) {
      InterleaveRowPairs(a.data(), rows, k, k, a16.data());
      InterleaveRowPairs(b.data(), b.rows(), b.cols(), b.cols(), b16.data());
    } else {
      ConvertRows(a.data(), rows, k, k, a16.data());
    }
  }

  void Fp32() {
    switch (product) {
      case Product::kFwd:
      case Product::kFc64: c.noalias() = a * b; break;
      case Product::kDx: c.noalias() += a * b; break;
      case Product::kDw: c.noalias() += a.transpose() * b; break;
    }
  }

  // Needs HasAvx512Bf16().
  void OwnBf16() {
    const auto* a32 = reinterpret_cast<const uint32_t*>(a16.data());
    const auto* b32 = reinterpret_cast<const uint32_t*>(b16.data());
    if (product == Product::kDw) {
      Bf16Gemm64Avx512(a32, 1, k, k, static_cast<int>((rows + 1) / 2), b32, c.data(), kN, true);
    } else {
      Bf16Gemm64Avx512(a32, k / 2, 1, rows, static_cast<int>(k / 2), b32, c.data(), kN,
                       accumulates());
    }
  }
};

// ---- oneDNN ----------------------------------------------------------------

using dnnl::memory;
using Dt = memory::data_type;
using Tag = memory::format_tag;

dnnl::engine& Engine() {
  static dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  return engine;
}

// oneDNN takes both operands plain row-major in bf16 (dw's left operand as
// A's transposed view), so its own copies sit beside the kernel's layouts.
struct DnnlMatmul {
  dnnl::stream stream{Engine()};
  dnnl::matmul prim;
  std::unordered_map<int, memory> args;
  std::string impl;
  Bf16 a16, b16, b_packed;

  static dnnl::matmul::primitive_desc Describe(const Operands& o, int64_t rows, bool runtime_rows,
                                               bool any_weights) {
    const memory::dim m = runtime_rows ? DNNL_RUNTIME_DIM_VAL : rows, k = o.k, n = kN;
    memory::desc src, wei;
    if (o.product == Product::kDw) {
      src = memory::desc({k, m}, Dt::bf16, memory::dims{1, k});  // A^T of a row-major A
      wei = memory::desc({m, n}, Dt::bf16, memory::dims{n, 1});
    } else {
      src = memory::desc({m, k}, Dt::bf16, memory::dims{k, 1});
      wei = any_weights ? memory::desc({k, n}, Dt::bf16, Tag::any)
                        : memory::desc({k, n}, Dt::bf16, memory::dims{n, 1});
    }
    const memory::dim out_rows = o.product == Product::kDw ? k : m;
    const memory::desc dst({out_rows, n}, Dt::f32, memory::dims{n, 1});
    dnnl::primitive_attr attr;
    if (o.accumulates()) {
      dnnl::post_ops ops;
      ops.append_sum(1.f);
      attr.set_post_ops(ops);
    }
    return dnnl::matmul::primitive_desc(dnnl::matmul::desc(src, wei, dst), attr, Engine());
  }

  DnnlMatmul(Operands& o, bool runtime_rows) {
    const bool dw = o.product == Product::kDw;
    a16.resize(static_cast<size_t>(o.a.size()));
    b16.resize(static_cast<size_t>(o.b.size()));
    ConvertRows(o.a.data(), o.a.rows(), o.a.cols(), o.a.cols(), a16.data());
    ConvertRows(o.b.data(), o.b.rows(), o.b.cols(), o.b.cols(), b16.data());
    const auto pd = Describe(o, o.rows, runtime_rows, /*any_weights=*/!dw && !runtime_rows);
    prim = dnnl::matmul(pd);
    impl = pd.impl_info_str();
    const memory::dim m = o.rows, k = o.k, n = kN;
    const memory::desc src = dw ? memory::desc({k, m}, Dt::bf16, memory::dims{1, k})
                                : memory::desc({m, k}, Dt::bf16, memory::dims{k, 1});
    const memory::desc wei_plain = dw ? memory::desc({m, n}, Dt::bf16, memory::dims{n, 1})
                                      : memory::desc({k, n}, Dt::bf16, memory::dims{n, 1});
    const memory::desc dst({dw ? k : m, n}, Dt::f32, memory::dims{n, 1});
    memory wei(wei_plain, Engine(), b16.data());
    if (!dw && !runtime_rows && pd.weights_desc() != wei_plain) {
      // The weights in the primitive's own blocked layout: once per step.
      b_packed.resize(pd.weights_desc().get_size() / sizeof(uint16_t) + 1);
      memory packed(pd.weights_desc(), Engine(), b_packed.data());
      dnnl::reorder(wei, packed).execute(stream, wei, packed);
      stream.wait();
      wei = packed;
      impl += " (weights packed)";
    }
    args = {{DNNL_ARG_SRC, memory(src, Engine(), a16.data())},
            {DNNL_ARG_WEIGHTS, wei},
            {DNNL_ARG_DST, memory(dst, Engine(), o.c.data())}};
  }

  // The fp32 activations to bf16, as a trainer would every call.
  void ConvertActivations(const Operands& o) {
    ConvertRows(o.a.data(), o.a.rows(), o.a.cols(), o.a.cols(), a16.data());
    if (o.product == Product::kDw) {
      ConvertRows(o.b.data(), o.b.rows(), o.b.cols(), o.b.cols(), b16.data());
    }
  }

  void Run() {
    prim.execute(stream, args);
    stream.wait();
  }
};

// ---- benchmarks --------------------------------------------------------------

enum class Variant { kFp32Eigen, kOwn, kOwnCvt, kDnnl, kDnnlCvt, kDnnlRuntime };

void BM_Gemm(benchmark::State& state, Product product, Variant variant) {
  // Each benchmark thread is one trainer worker: single-threaded kernels,
  // oneDNN's included (it reads the OpenMP thread count).
  omp_set_num_threads(1);
  if ((variant == Variant::kOwn || variant == Variant::kOwnCvt) && !HasAvx512Bf16()) {
    state.SkipWithError("no AVX-512 BF16 on this CPU");
    return;
  }
  Operands o(product, state.range(0), 17u + static_cast<uint32_t>(state.thread_index()));
  std::unique_ptr<DnnlMatmul> dnnl;
  try {
    if (variant == Variant::kDnnl || variant == Variant::kDnnlCvt) {
      dnnl = std::make_unique<DnnlMatmul>(o, false);
    } else if (variant == Variant::kDnnlRuntime) {
      dnnl = std::make_unique<DnnlMatmul>(o, true);
    }
    for (auto _ : state) {
      switch (variant) {
        case Variant::kFp32Eigen: o.Fp32(); break;
        case Variant::kOwnCvt: o.ConvertActivations(); [[fallthrough]];
        case Variant::kOwn: o.OwnBf16(); break;
        case Variant::kDnnlCvt: dnnl->ConvertActivations(o); [[fallthrough]];
        case Variant::kDnnl:
        case Variant::kDnnlRuntime: dnnl->Run(); break;
      }
      benchmark::DoNotOptimize(o.c.data());
      benchmark::ClobberMemory();
    }
  } catch (const dnnl::error& e) {
    state.SkipWithError(e.what());
    return;
  }
  if (dnnl != nullptr && state.thread_index() == 0) state.SetLabel(dnnl->impl);
  state.counters["GFLOPs"] =
      benchmark::Counter(o.flops() / 1e9, benchmark::Counter::kIsIterationInvariantRate);
}

// fp32 -> bf16 of one 256-row LaneConv chunk (256 x 960), own code
// (method 0) or oneDNN's reorder (1): the per-call cost of the _cvt variants.
void BM_Bf16Convert(benchmark::State& state) {
  omp_set_num_threads(1);
  const bool own = state.range(0) == 0;
  if (own && !HasAvx512Bf16()) {
    state.SkipWithError("no AVX-512 BF16 on this CPU");
    return;
  }
  const model::ModelConfig config;
  const int64_t rows = 256, cols = static_cast<int64_t>(config.num_relations() + 1) * config.channels;
  RowMatrix src = RowMatrix::Random(rows, cols);
  Bf16 dst(static_cast<size_t>(rows * cols));
  try {
    dnnl::stream stream(Engine());
    memory from({{rows, cols}, Dt::f32, Tag::ab}, Engine(), src.data());
    memory to({{rows, cols}, Dt::bf16, Tag::ab}, Engine(), dst.data());
    dnnl::reorder reorder(from, to);
    for (auto _ : state) {
      if (own) {
        ConvertRows(src.data(), rows, cols, cols, dst.data());
      } else {
        reorder.execute(stream, from, to);
        stream.wait();
      }
      benchmark::DoNotOptimize(dst.data());
    }
  } catch (const dnnl::error& e) {
    state.SkipWithError(e.what());
    return;
  }
  state.counters["Gfloat/s"] = benchmark::Counter(static_cast<double>(rows * cols) / 1e9,
                                                  benchmark::Counter::kIsIterationInvariantRate);
}

// The cost of a matmul primitive (the forward's) for a row count not seen
// before (cache:0, the cache off) or seen already (cache:1, the default
// cache): what a fixed-shape primitive costs when chunk sizes vary.
void BM_DnnlCreate(benchmark::State& state) {
  omp_set_num_threads(1);
  const bool cache = state.range(0) != 0;
  const int capacity = dnnl::get_primitive_cache_capacity();
  dnnl::set_primitive_cache_capacity(cache ? std::max(capacity, 1024) : 0);
  Operands o(Product::kFwd, 256, 3);
  int64_t rows = 1;
  try {
    for (auto _ : state) {
      rows = rows % 255 + 1;
      auto pd = DnnlMatmul::Describe(o, rows, false, true);
      dnnl::matmul prim(pd);
      benchmark::DoNotOptimize(&prim);
    }
  } catch (const dnnl::error& e) {
    state.SkipWithError(e.what());
  }
  dnnl::set_primitive_cache_capacity(capacity);
}

// ||C - C_fp64|| / ||C_fp64|| (Frobenius) of each method on one 256-row
// chunk, and the largest element's error over C_fp64's RMS.
void BM_Bf16Error(benchmark::State& state, Product product) {
  omp_set_num_threads(1);
  Operands o(product, product == Product::kFc64 ? 1024 : 256, 5);
  const RowMatrixD a = o.a.cast<double>(), b = o.b.cast<double>();
  const RowMatrixD ref = product == Product::kDw ? RowMatrixD(a.transpose() * b) : RowMatrixD(a * b);
  const double ref_norm = ref.norm();
  const double ref_rms = ref_norm / std::sqrt(static_cast<double>(ref.size()));
  auto report = [&](const std::string& name) {
    const RowMatrixD d = o.c.cast<double>() - ref;
    state.counters[name + "_rel"] = d.norm() / ref_norm;
    state.counters[name + "_max"] = d.cwiseAbs().maxCoeff() / ref_rms;
  };
  for (auto _ : state) {
    o.c.setZero();
    o.Fp32();
    report("fp32");
    try {
      o.c.setZero();
      DnnlMatmul(o, false).Run();
      report("dnnl");
    } catch (const dnnl::error& e) {
      state.SkipWithError(e.what());
      return;
    }
    if (HasAvx512Bf16()) {
      o.c.setZero();
      o.OwnBf16();
      report("own");
    }
    // Inputs rounded to bf16, products summed in fp64: the rounding alone.
    RowMatrixD a16 = a.unaryExpr([](double x) { return double{FromBf16(ToBf16(static_cast<float>(x)))}; });
    RowMatrixD b16 = b.unaryExpr([](double x) { return double{FromBf16(ToBf16(static_cast<float>(x)))}; });
    o.c = (product == Product::kDw ? RowMatrixD(a16.transpose() * b16) : RowMatrixD(a16 * b16))
              .cast<float>();
    report("round");
  }
}

void Register() {
  struct Named {
    Variant v;
    const char* name;
  };
  const Named variants[] = {{Variant::kFp32Eigen, "fp32_eigen"},   {Variant::kOwn, "bf16_own"},
                            {Variant::kOwnCvt, "bf16_own_cvt"},    {Variant::kDnnl, "bf16_dnnl"},
                            {Variant::kDnnlCvt, "bf16_dnnl_cvt"}, {Variant::kDnnlRuntime, "bf16_dnnl_rt"}};
  for (Product p : {Product::kFwd, Product::kDx, Product::kDw, Product::kFc64}) {
    for (const Named& v : variants) {
      auto* b = benchmark::RegisterBenchmark((std::string(v.name) + "/" + Name(p)).c_str(), BM_Gemm,
                                             p, v.v);
      if (p == Product::kFc64) {
        b->Arg(1024);
      } else {
        b->Arg(256)->Arg(8000);
      }
      b->ArgName("rows")->Threads(1)->Threads(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
    }
  }
  benchmark::RegisterBenchmark("BM_Bf16Convert", BM_Bf16Convert)
      ->Arg(0)
      ->Arg(1)
      ->ArgName("dnnl")
      ->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("BM_DnnlCreate", BM_DnnlCreate)
      ->Arg(0)
      ->Arg(1)
      ->ArgName("cache")
      ->Unit(benchmark::kMicrosecond);
  for (Product p : {Product::kFwd, Product::kDx, Product::kDw, Product::kFc64}) {
    benchmark::RegisterBenchmark((std::string("BM_Bf16Error/") + Name(p)).c_str(), BM_Bf16Error, p)
        ->Iterations(1);
  }
}

}  // namespace
}  // namespace lanercnn::bench

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  lanercnn::bench::Register();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
