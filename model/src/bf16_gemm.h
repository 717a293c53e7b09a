// BF16 matrix products for the trainer: bf16 operands, fp32 accumulation
// and fp32 output, on AVX-512 BF16 (_mm512_dpbf16_ps). The kernel is compiled
// for that instruction set whatever -march says and runs only where the CPU
// has it (Bf16Enabled), so one binary serves every host; elsewhere callers keep
// their Eigen fp32 products (kernels.h decides, per product).
//
//   Bf16Multiply              c (+)= a b, b a weight packed once (Bf16Matrix),
//                             a fp32 rows rounded to bf16 on each call
//   Bf16AddTransposedProduct  c += a^T b, both operands activations, rounded
//                             on each call (weight gradients)
//
// Any shapes: row counts, odd inner dimensions (zero-padded to even) and
// output widths that are not multiples of 16 (masked loads and stores, so no
// load or store leaves an operand). The result is a function of the operands
// only: fixed blocking, no threads, no reduction whose order depends on
// anything else — so a chunked caller stays bit-identical at any thread count.
// Accuracy: rounding each input to 8 mantissa bits gives ~2e-3 relative error
// (docs/training.md, "BF16 products"); the fp32 sums add nothing measurable.
#ifndef LANERCNN_MODEL_SRC_BF16_GEMM_H_
#define LANERCNN_MODEL_SRC_BF16_GEMM_H_

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "lanercnn/model/lane_conv.h"

namespace lanercnn::model {

// The CPU has AVX-512 F, BW, VL and BF16.
bool Bf16CpuSupported();
// Bf16CpuSupported() and no test has switched the kernel off.
bool Bf16Enabled();

// The right operand of Bf16Multiply in the kernel's layout: k x n rounded to
// bf16, consecutive rows paired into 32-bit words (one word per output column,
// which _mm512_dpbf16_ps multiplies pair by pair; an odd last row pairs with
// zero), the columns in panels of 64 zero-padded to a multiple of 16.
class Bf16Matrix {
 public:
  Bf16Matrix() = default;
  // Needs Bf16CpuSupported() (whether or not a test disabled the kernel).
  static Bf16Matrix Pack(Eigen::Ref<const RowMatrix> b);

  Eigen::Index rows() const { return rows_; }
  Eigen::Index cols() const { return cols_; }
  int64_t pairs() const { return (rows_ + 1) / 2; }
  const uint32_t* words() const { return words_.data(); }

 private:
  Eigen::Index rows_ = 0, cols_ = 0;
  std::vector<uint32_t> words_;
};

// A weight matrix's bf16 copies: `forward` is what the forward multiplies by,
// `transposed` what the input gradient does (W^T; for LaneConv's stacked
// weight, each relation's block transposed in place). `source` is the fp32
// matrix's storage when they were made: a copy of the weights owns other
// storage, so its products ignore copies it shares (Usable).
struct Bf16Weights {
  const float* source = nullptr;
  Bf16Matrix forward;
  Bf16Matrix transposed;
};

// The copies to multiply by in place of `w` (or a block of it starting at its
// first row), or null: T is not float, none were made, they were made from
// other storage or another shape, or the kernel is not enabled.
template <typename T, typename Matrix>
const Bf16Weights* Usable(const std::shared_ptr<const Bf16Weights>& packed, const Matrix& w) {
  if constexpr (!std::is_same_v<T, float>) {
    return nullptr;
  } else {
    if (packed == nullptr || packed->source != w.data() || packed->forward.rows() != w.rows() ||
        packed->forward.cols() != w.cols() || !Bf16Enabled()) {
      return nullptr;
    }
    return packed.get();
  }
}

// c = a b (accumulate: c += a b); a is rows x b.rows(), c rows x b.cols().
// Needs Bf16Enabled().
void Bf16Multiply(Eigen::Ref<const RowMatrix> a, const Bf16Matrix& b, Eigen::Ref<RowMatrix> c,
                  bool accumulate);
// c += a^T b; a rows x k, b rows x n, c k x n. Needs Bf16Enabled().
void Bf16AddTransposedProduct(Eigen::Ref<const RowMatrix> a, Eigen::Ref<const RowMatrix> b,
                              Eigen::Ref<RowMatrix> c);

// While one lives, Bf16Enabled() is false on every thread: how the tests run
// the fp32 fallback on a host that has the instructions.
class ScopedBf16DisableForTesting {
 public:
  ScopedBf16DisableForTesting();
  ~ScopedBf16DisableForTesting();
  ScopedBf16DisableForTesting(const ScopedBf16DisableForTesting&) = delete;
  ScopedBf16DisableForTesting& operator=(const ScopedBf16DisableForTesting&) = delete;
};

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_SRC_BF16_GEMM_H_
