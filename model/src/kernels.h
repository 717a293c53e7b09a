// Kernels shared by the forwards and backwards of lane_conv.cc and layers.cc,
// written once over the scalar type (float serves and trains, double checks
// gradients). Every parallel loop cuts rows into fixed chunks and every sum
// across rows is formed in a fixed order, so results do not depend on the
// thread count.
#ifndef LANERCNN_MODEL_SRC_KERNELS_H_
#define LANERCNN_MODEL_SRC_KERNELS_H_

#include <cmath>
#include <cstdint>

#include <Eigen/Core>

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

// total += a^T b (a and b with the same rows): the weight gradient of a
// linear map, one GEMM per chunk of rows.
template <typename T, typename Left, typename Right>
void AddTransposedProduct(const Left& a, const Right& b, RowMatrixT<T>& total) {
  SumOverRowChunks(a.rows(), 4 * kRowChunk, total,
                   [&](int64_t begin, int64_t end, RowMatrixT<T>& partial) {
                     partial.noalias() += a.middleRows(begin, end - begin).transpose() *
                                          b.middleRows(begin, end - begin);
                   });
}

// grad_y W^T: the input gradient of x W, in row chunks.
template <typename T, typename Weight>
RowMatrixT<T> TimesTransposed(const RowMatrixT<T>& grad_y, const Weight& weight) {
  RowMatrixT<T> grad_x(grad_y.rows(), weight.rows());
  ForEachRowChunk(grad_y.rows(), 4 * kRowChunk, [&](int64_t begin, int64_t end) {
    grad_x.middleRows(begin, end - begin).noalias() =
        grad_y.middleRows(begin, end - begin) * weight.transpose();
  });
  return grad_x;
}

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_SRC_KERNELS_H_
