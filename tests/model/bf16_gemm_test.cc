// The BF16 kernel against the products it replaces: on awkward shapes (one
// row, tiles and chunks plus or minus one, odd inner dimensions, outputs of
// 1, 4, 60, 64 and more than one panel, strided operands), within bf16's
// rounding of Eigen's fp32 product, and to fp32 precision of the exact product
// of the bf16-rounded inputs (so the layout and the masked tails are right,
// not merely close). Skipped where the CPU lacks AVX-512 BF16.
#include "bf16_gemm.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <thread>

#include "gtest/gtest.h"

namespace lanercnn::model {
namespace {

using Dense = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

#define SKIP_WITHOUT_BF16()                                                                  \
  if (!Bf16CpuSupported()) {                                                                 \
    GTEST_SKIP() << "this CPU has no AVX-512 BF16 (avx512_bf16): the bf16 kernel cannot run"; \
  }

RowMatrix Random(Eigen::Index rows, Eigen::Index cols, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  RowMatrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  return m;
}

// Round to nearest even, as VCVTNEPS2BF16 does for normal numbers.
float RoundBf16(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  u += 0x7fffu + ((u >> 16) & 1u);
  u &= 0xffff0000u;
  std::memcpy(&f, &u, sizeof f);
  return f;
}
Dense Rounded(const RowMatrix& m) { return m.unaryExpr(&RoundBf16).cast<double>(); }

// ||got - want||_F / ||want||_F (0 when both are empty or zero).
double RelativeError(const RowMatrix& got, const Dense& want) {
  const double norm = want.norm();
  const double diff = (got.cast<double>() - want).norm();
  return norm > 0 ? diff / norm : diff;
}

// The error of a * b against fp32 in units of what rounding its inputs to
// bf16 can do: ||got - a b||_F / sqrt(sum_ij sum_k a_ik^2 b_kj^2). A relative
// error against ||a b|| alone is meaningless for an output whose terms cancel
// (one row, one column: a single dot product near zero); this scale is ~2e-3
// of it for every shape (each term off by 2^-9 relative, independently).
double RoundingError(const RowMatrix& got, const RowMatrix& a, const RowMatrix& b) {
  const Dense want = a.cast<double>() * b.cast<double>();
  const Dense scale = a.cast<double>().array().square().matrix() *
                      b.cast<double>().array().square().matrix();
  const double s = std::sqrt(scale.sum());
  const double diff = (got.cast<double>() - want).norm();
  return s > 0 ? diff / s : diff;
}

// Inner dimensions of the network (64, 69 = C + 5, 87 node features, 192 =
// kernel x C, 960 = (R + 1) C) and a few odd ones.
constexpr int kInner[] = {1, 5, 64, 69, 87, 192, 960};
constexpr int kOutputs[] = {1, 4, 16, 17, 60, 64, 65, 192};
constexpr int kRows[] = {1, 5, 6, 7, 255, 256, 257};

TEST(Bf16GemmTest, MultiplyIsTheProductOfTheRoundedInputs) {
  SKIP_WITHOUT_BF16();
  uint32_t seed = 1;
  for (int rows : kRows) {
    for (int k : kInner) {
      for (int n : kOutputs) {
        if (static_cast<int64_t>(rows) * k * n > 20'000'000) continue;
        const RowMatrix a = Random(rows, k, seed++), b = Random(k, n, seed++);
        const Bf16Matrix packed = Bf16Matrix::Pack(b);
        ASSERT_EQ(packed.rows(), k);
        ASSERT_EQ(packed.cols(), n);
        RowMatrix c(rows, n);
        Bf16Multiply(a, packed, c, /*accumulate=*/false);
        const std::string shape = std::to_string(rows) + " x " + std::to_string(k) + " x " +
                                  std::to_string(n);
        // Eigen's fp32 product is what the bf16 path replaces: within bf16's
        // rounding of it, and on outputs of many terms that do not cancel
        // (every shape here but the single dot products) within 1e-2 of it.
        const RowMatrix fp32 = a * b;
        EXPECT_LT(RoundingError(c, a, b), 1e-2) << shape;
        if (rows * n >= 16 && k >= 16) {
          EXPECT_LT(RelativeError(c, fp32.cast<double>()), 1e-2) << shape;
        }
        EXPECT_LT(RelativeError(c, Rounded(a) * Rounded(b)), 1e-5) << shape;
      }
    }
  }
}

TEST(Bf16GemmTest, MultiplyAccumulatesAndKeepsToItsBlock) {
  SKIP_WITHOUT_BF16();
  // Strided operands (blocks of wider matrices): the columns beside c's
  // block must keep their values, whatever the masked tail stores.
  const RowMatrix wide_a = Random(257, 100, 11), b = Random(87, 60, 12);
  RowMatrix wide_c = Random(257, 70, 13);
  const RowMatrix before = wide_c;
  const Bf16Matrix packed = Bf16Matrix::Pack(b);
  Bf16Multiply(wide_a.leftCols(87), packed, wide_c.middleCols(3, 60), /*accumulate=*/true);
  const Dense want = before.middleCols(3, 60).cast<double>() +
                     Rounded(wide_a.leftCols(87)) * Rounded(b);
  EXPECT_LT(RelativeError(wide_c.middleCols(3, 60), want), 1e-5);
  EXPECT_TRUE((wide_c.leftCols(3).array() == before.leftCols(3).array()).all());
  EXPECT_TRUE((wide_c.rightCols(7).array() == before.rightCols(7).array()).all());
}

TEST(Bf16GemmTest, EmptyOperands) {
  SKIP_WITHOUT_BF16();
  const Bf16Matrix packed = Bf16Matrix::Pack(Random(64, 64, 21));
  RowMatrix none(0, 64);
  Bf16Multiply(RowMatrix(0, 64), packed, none, false);  // No rows: nothing to do.
  const Bf16Matrix no_inner = Bf16Matrix::Pack(RowMatrix(0, 16));
  RowMatrix c = Random(3, 16, 22);
  const RowMatrix before = c;
  Bf16Multiply(RowMatrix(3, 0), no_inner, c, /*accumulate=*/true);
  EXPECT_TRUE((c.array() == before.array()).all());
  Bf16Multiply(RowMatrix(3, 0), no_inner, c, /*accumulate=*/false);
  EXPECT_TRUE((c.array() == 0.f).all());
  RowMatrix d = Random(5, 4, 23);
  const RowMatrix d_before = d;
  Bf16AddTransposedProduct(RowMatrix(0, 5), RowMatrix(0, 4), d);
  EXPECT_TRUE((d.array() == d_before.array()).all());
}

TEST(Bf16GemmTest, TransposedProductIsTheWeightGradient) {
  SKIP_WITHOUT_BF16();
  uint32_t seed = 100;
  for (int rows : {1, 2, 3, 255, 256, 257, 1024}) {
    for (int k : {5, 64, 69, 87, 960}) {
      for (int n : {1, 4, 60, 64}) {
        const RowMatrix a = Random(rows, k, seed++), b = Random(rows, n, seed++);
        RowMatrix c = Random(k, n, seed++);
        const RowMatrix before = c;
        Bf16AddTransposedProduct(a, b, c);
        const std::string shape = std::to_string(rows) + " rows, " + std::to_string(k) + " x " +
                                  std::to_string(n);
        const RowMatrix at = a.transpose();
        EXPECT_LT(RoundingError(c - before, at, b), 1e-2) << shape;
        if (rows >= 16) {
          const RowMatrix fp32 = at * b;
          EXPECT_LT(RelativeError(c - before, fp32.cast<double>()), 1e-2) << shape;
        }
        EXPECT_LT(RelativeError(c, before.cast<double>() + Rounded(a).transpose() * Rounded(b)),
                  1e-5)
            << shape;
      }
    }
  }
}

TEST(Bf16GemmTest, TheSameOperandsGiveTheSameBitsOnAnyThread) {
  SKIP_WITHOUT_BF16();
  const RowMatrix a = Random(256, 960, 31), b = Random(960, 64, 32), g = Random(256, 64, 33);
  const Bf16Matrix packed = Bf16Matrix::Pack(b);
  auto run = [&](RowMatrix& y, RowMatrix& dw) {
    y.resize(256, 64);
    Bf16Multiply(a, packed, y, false);
    dw = RowMatrix::Zero(960, 64);
    Bf16AddTransposedProduct(a, g, dw);
  };
  RowMatrix y0, dw0, y1, dw1, y2, dw2;
  run(y0, dw0);
  std::thread t1([&] { run(y1, dw1); }), t2([&] { run(y2, dw2); });
  t1.join();
  t2.join();
  for (const RowMatrix* y : {&y1, &y2}) {
    EXPECT_EQ(std::memcmp(y->data(), y0.data(), y0.size() * sizeof(float)), 0);
  }
  for (const RowMatrix* dw : {&dw1, &dw2}) {
    EXPECT_EQ(std::memcmp(dw->data(), dw0.data(), dw0.size() * sizeof(float)), 0);
  }
}

TEST(Bf16GemmTest, TheTestSwitchTurnsTheKernelOff) {
  const bool before = Bf16Enabled();
  EXPECT_EQ(before, Bf16CpuSupported());
  {
    ScopedBf16DisableForTesting off;
    EXPECT_FALSE(Bf16Enabled());
  }
  EXPECT_EQ(Bf16Enabled(), before);
}

}  // namespace
}  // namespace lanercnn::model
