// Finite-difference checks of the layers' backward passes, in double.
//
// The loss is L = sum(out * R) for a fixed random R, so dL/d(out) = R. Each
// checked entry x gets the central difference (L(x + h) - L(x - h)) / 2h with
// h = 1e-6, and a tensor passes when its norm-based relative error
//   ||analytic - numeric||_2 / max(||analytic||_2 + ||numeric||_2, 1e-8)
// over the checked entries is at most 1e-5. (Per tensor rather than per entry:
// an entry whose gradient is near zero has a meaningless ratio of its own.)
//
// ReLU kinks: a step that flips a ReLU leaves the piece where the loss is
// smooth, and the difference across the kink is not the derivative. The
// objective reports its forward's ReLU sign pattern (from the tapes); an
// entry whose +h or -h step changes the pattern is skipped, and a check fails
// when more than a twentieth of its entries (plus one) had to be skipped.
#ifndef LANERCNN_TESTS_MODEL_GRADIENT_CHECK_H_
#define LANERCNN_TESTS_MODEL_GRADIENT_CHECK_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gtest/gtest.h"
#include "lanercnn/model/layers.h"

namespace lanercnn::model::gradient_check {

using Matrix = RowMatrixT<double>;

inline constexpr double kStep = 1e-6;
inline constexpr double kTolerance = 1e-5;

struct Evaluation {
  double loss = 0;
  std::vector<uint8_t> relu_pattern;  // ReLU outputs > 0, in a fixed order.
};
using Objective = std::function<Evaluation()>;

template <typename T>
bool SameBits(const RowMatrixT<T>& a, const RowMatrixT<T>& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(T) * static_cast<size_t>(a.size())) == 0;
}

inline double Dot(const Matrix& a, const Matrix& b) { return (a.array() * b.array()).sum(); }

inline void AppendPositive(const Matrix& relu_output, std::vector<uint8_t>& pattern) {
  for (Eigen::Index i = 0; i < relu_output.size(); ++i) {
    pattern.push_back(relu_output.data()[i] > 0 ? 1 : 0);
  }
}

inline Matrix RandomMatrix(Eigen::Index rows, Eigen::Index cols, std::mt19937& rng,
                           double scale = 1.0) {
  std::normal_distribution<double> normal;
  Matrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = scale * normal(rng);
  return m;
}

// LayerNorm gains near 1, other vectors near 0, matrices with variance
// 1 / fan_in: activations stay O(1), so the ReLUs see both signs.
inline void RandomFill(std::vector<ParamRefT<double>>& refs, std::mt19937& rng) {
  std::normal_distribution<double> normal;
  for (ParamRefT<double>& p : refs) {
    if (p.vector != nullptr) {
      const bool gain = p.name.find("norm") != std::string::npos && p.name.ends_with(".weight");
      for (Eigen::Index i = 0; i < p.vector->size(); ++i) {
        (*p.vector)[i] = (gain ? 1.0 : 0.0) + 0.2 * normal(rng);
      }
    } else {
      const double scale = 1.0 / std::sqrt(static_cast<double>(p.matrix->rows()));
      for (Eigen::Index i = 0; i < p.matrix->size(); ++i) p.matrix->data()[i] = scale * normal(rng);
    }
  }
}

// One tensor to check: its values (perturbed in place, then restored) and
// the analytic gradient in the same layout.
struct Tensor {
  std::string name;
  double* values = nullptr;
  const double* analytic = nullptr;
  Eigen::Index size = 0;
};

inline Tensor Of(const std::string& name, Matrix& values, const Matrix& analytic) {
  EXPECT_EQ(values.rows(), analytic.rows()) << name;
  EXPECT_EQ(values.cols(), analytic.cols()) << name;
  return {name, values.data(), analytic.data(), values.size()};
}

// The weights' tensors paired with the gradients' (both listed by Collect, so
// in the same order with the same names).
inline std::vector<Tensor> Of(const std::vector<ParamRefT<double>>& weights,
                              const std::vector<ParamRefT<double>>& grads) {
  std::vector<Tensor> out;
  EXPECT_EQ(weights.size(), grads.size());
  for (size_t i = 0; i < std::min(weights.size(), grads.size()); ++i) {
    const ParamRefT<double>& w = weights[i];
    const ParamRefT<double>& g = grads[i];
    EXPECT_EQ(w.name, g.name);
    if (w.vector != nullptr) {
      EXPECT_EQ(w.vector->size(), g.vector->size()) << w.name;
      out.push_back({w.name, w.vector->data(), g.vector->data(), w.vector->size()});
    } else {
      EXPECT_EQ(w.matrix->size(), g.matrix->size()) << w.name;
      out.push_back({w.name, w.matrix->data(), g.matrix->data(), w.matrix->size()});
    }
  }
  return out;
}

struct Result {
  double relative_error = 0;
  int checked = 0;
  int skipped = 0;
};

// Checks at most `max_entries` entries of `t` (a fixed random sample when
// the tensor is larger; 0 checks all). `pattern` is the unperturbed ReLU
// pattern when the caller has it (one forward fewer per tensor).
inline Result Check(const Objective& objective, const Tensor& t, int max_entries = 0,
                    uint32_t seed = 1, const std::vector<uint8_t>* pattern = nullptr) {
  std::vector<Eigen::Index> entries(static_cast<size_t>(t.size));
  std::iota(entries.begin(), entries.end(), Eigen::Index{0});
  if (max_entries > 0 && t.size > max_entries) {
    std::mt19937 rng(seed);
    std::shuffle(entries.begin(), entries.end(), rng);
    entries.resize(static_cast<size_t>(max_entries));
  }
  const std::vector<uint8_t> unperturbed =
      pattern != nullptr ? std::vector<uint8_t>() : objective().relu_pattern;
  const std::vector<uint8_t>& base = pattern != nullptr ? *pattern : unperturbed;
  double diff2 = 0, analytic2 = 0, numeric2 = 0;
  Result r;
  for (Eigen::Index e : entries) {
    const double saved = t.values[e];
    t.values[e] = saved + kStep;
    const Evaluation plus = objective();
    t.values[e] = saved - kStep;
    const Evaluation minus = objective();
    t.values[e] = saved;
    if (plus.relu_pattern != base || minus.relu_pattern != base) {
      ++r.skipped;
      continue;
    }
    const double numeric = (plus.loss - minus.loss) / (2 * kStep);
    const double analytic = t.analytic[e];
    diff2 += (analytic - numeric) * (analytic - numeric);
    analytic2 += analytic * analytic;
    numeric2 += numeric * numeric;
    ++r.checked;
  }
  r.relative_error = std::sqrt(diff2) / std::max(std::sqrt(analytic2) + std::sqrt(numeric2), 1e-8);
  return r;
}

inline void ExpectGradientsMatch(const Objective& objective, const std::vector<Tensor>& tensors,
                                 int max_entries = 0) {
  const std::vector<uint8_t> pattern = objective().relu_pattern;
  for (const Tensor& t : tensors) {
    const Result r = Check(objective, t, max_entries, /*seed=*/1, &pattern);
    EXPECT_LE(r.relative_error, kTolerance) << t.name << " (" << r.checked << " entries)";
    EXPECT_GT(r.checked, 0) << t.name;
    EXPECT_LE(r.skipped, r.checked / 20 + 1) << t.name << ": too many steps flip a ReLU";
  }
}

}  // namespace lanercnn::model::gradient_check

#endif  // LANERCNN_TESTS_MODEL_GRADIENT_CHECK_H_
