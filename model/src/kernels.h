// Kernels shared by the forwards and backwards of lane_conv.cc and layers.cc,
// written once over the scalar type (float serves and trains, double checks
// gradients). Every parallel loop cuts rows into fixed chunks and every sum
// across rows is formed in a fixed order, so results do not depend on the
// thread count. The matrix products go through MultiplyRows and the helpers
// below it, which take the bf16 kernel (bf16_gemm.h) where the caller hands
// them a usable bf16 copy (float weights packed by PackBf16Products) and
// Eigen otherwise, on the same chunks either way.
#ifndef LANERCNN_MODEL_SRC_KERNELS_H_
#define LANERCNN_MODEL_SRC_KERNELS_H_

#include <cmath>
#include <cstdint>
#include <memory>
#include <type_traits>

#include <Eigen/Core>

#include "bf16_gemm.h"
#include "lanercnn/model/lane_conv.h"
#include "parallel.h"

namespace lanercnn::model {

// One row of LayerNormRows. The output is formed by the same expression
// whether or not a tape records, so a recorded forward gives the serving bits.
// into += the column sums of x. Eigen's column reduction of a matrix without
// rows offsets its null data pointer (undefined behaviour), so an empty x
// adds nothing without being reduced.
template <typename Derived, typename Vector>
void AddColumnSums(const Eigen::DenseBase<Derived>& x, Vector& into) {
  if (x.rows() == 0) return;
  into += x.colwise().sum().transpose().matrix();
}

template <typename T, typename Row>
void LayerNormRow(Row&& row, const LayerNormWeightsT<T>& w, LayerNormTape<T>* tape,
                  Eigen::Index tape_row) {
  const auto cols = static_cast<T>(row.size());
  const T mean = row.sum() / cols;
  row.array() -= mean;
  const T var = row.squaredNorm() / cols;
  const T inv = T(1) / std::sqrt(var + static_cast<T>(w.epsilon));
  if (tape != nullptr) {
    tape->normalized.row(tape_row) = row * inv;
    tape->inv_std[tape_row] = inv;
  }
  row = (row.array() * inv * w.gamma.transpose().array() + w.beta.transpose().array()).matrix();
}

// LayerNormRows on `x` whose row 0 is row `first_tape_row` of an already
// sized tape: how a kernel working on a chunk's buffer records its rows.
template <typename T>
void LayerNormRowsAt(RowMatrixT<T>& x, const LayerNormWeightsT<T>& w, LayerNormTape<T>* tape,
                     Eigen::Index first_tape_row) {
  ForEachRowChunk(x.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    for (Eigen::Index r = begin; r < end; ++r) LayerNormRow(x.row(r), w, tape, first_tape_row + r);
  });
}

// LaneConv's stacked weight ((R + 1) C x C) with each relation's C x C block
// transposed in place: what its input gradient multiplies by.
template <typename T>
RowMatrixT<T> BlocksTransposed(const RowMatrixT<T>& stacked, Eigen::Index c) {
  RowMatrixT<T> out(stacked.rows(), c);
  for (Eigen::Index r = 0; r * c < stacked.rows(); ++r) {
    out.middleRows(r * c, c) = stacked.middleRows(r * c, c).transpose();
  }
  return out;
}

// The forward (input-gradient) copy of Usable(packed, w), or null.
template <typename T, typename Matrix>
const Bf16Matrix* ForwardBf16(const std::shared_ptr<const Bf16Weights>& packed, const Matrix& w) {
  const Bf16Weights* p = Usable<T>(packed, w);
  return p != nullptr ? &p->forward : nullptr;
}
template <typename T, typename Matrix>
const Bf16Matrix* TransposedBf16(const std::shared_ptr<const Bf16Weights>& packed,
                                 const Matrix& w) {
  const Bf16Weights* p = Usable<T>(packed, w);
  return p != nullptr ? &p->transposed : nullptr;
}

// out = x w (kAccumulate: out += x w), `out` already sized: through the bf16
// kernel when `packed` is w's bf16 copy (only float weights have one),
// Eigen's product otherwise.
template <bool kAccumulate = false, typename Left, typename Right, typename Out>
void MultiplyRows(const Left& x, const Right& w, const Bf16Matrix* packed, Out&& out) {
  if constexpr (std::is_same_v<typename std::decay_t<Out>::Scalar, float>) {
    if (packed != nullptr) {
      Bf16Multiply(x, *packed, out, kAccumulate);
      return;
    }
  }
  if constexpr (kAccumulate) {
    out.noalias() += x * w;
  } else {
    out.noalias() = x * w;
  }
}

// partial += a^T b on one chunk's rows, in bf16 when `bf16` (float only).
template <typename Left, typename Right, typename Out>
void AddTransposedChunk(const Left& a, const Right& b, bool bf16, Out&& partial) {
  if constexpr (std::is_same_v<typename std::decay_t<Out>::Scalar, float>) {
    if (bf16) {
      Bf16AddTransposedProduct(a, b, partial);
      return;
    }
  }
  partial.noalias() += a.transpose() * b;
}

// total += a^T b (a and b with the same rows): the weight gradient of a
// linear map, one GEMM per chunk of rows; in bf16 when `bf16` (the map's
// weight has a usable bf16 copy).
template <typename T, typename Left, typename Right>
void AddTransposedProduct(const Left& a, const Right& b, RowMatrixT<T>& total, bool bf16) {
  SumOverRowChunks(a.rows(), 4 * kRowChunk, total,
                   [&](int64_t begin, int64_t end, RowMatrixT<T>& partial) {
                     AddTransposedChunk(a.middleRows(begin, end - begin),
                                        b.middleRows(begin, end - begin), bf16, partial);
                   });
}

// grad_y W^T: the input gradient of x W, in row chunks; through the bf16
// kernel when `transposed` is W^T's bf16 copy.
template <typename T, typename Weight>
RowMatrixT<T> TimesTransposed(const RowMatrixT<T>& grad_y, const Weight& weight,
                              const Bf16Matrix* transposed) {
  RowMatrixT<T> grad_x(grad_y.rows(), weight.rows());
  ForEachRowChunk(grad_y.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    MultiplyRows(grad_y.middleRows(begin, end - begin), weight.transpose(), transposed,
                 grad_x.middleRows(begin, end - begin));
  });
  return grad_x;
}

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_SRC_KERNELS_H_
