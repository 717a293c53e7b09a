#include "lanercnn/model/layers.h"

#include <cmath>
#include <random>

#include "gtest/gtest.h"
#include "lanercnn/model/network.h"

namespace lanercnn::model {
namespace {

using Dense = Eigen::MatrixXd;

void Fill(RowMatrix& m, std::mt19937& rng, float scale = 1.f) {
  std::normal_distribution<float> normal;
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = scale * normal(rng);
}
void Fill(Eigen::VectorXf& v, std::mt19937& rng, float scale = 1.f) {
  std::normal_distribution<float> normal;
  for (Eigen::Index i = 0; i < v.size(); ++i) v[i] = scale * normal(rng);
}

Linear RandomLinear(int in, int out, std::mt19937& rng) {
  Linear l = Linear::Allocate(in, out, true);
  Fill(l.weight, rng, 1.f / std::sqrt(static_cast<float>(in)));
  Fill(l.bias, rng, 0.1f);
  return l;
}
Mlp2 RandomMlp(int in, int hidden, int out, std::mt19937& rng) {
  Mlp2 m{RandomLinear(in, hidden, rng), AllocateLayerNorm(hidden), RandomLinear(hidden, out, rng)};
  Fill(m.norm.gamma, rng, 0.1f);
  m.norm.gamma.array() += 1.f;
  Fill(m.norm.beta, rng, 0.1f);
  return m;
}

// Explicit loops in double: y = x W + b on one row vector.
std::vector<double> LinearRef(const Linear& l, const std::vector<double>& x) {
  std::vector<double> y(l.out());
  for (int o = 0; o < l.out(); ++o) {
    double s = l.bias.size() ? l.bias[o] : 0.0;
    for (int i = 0; i < l.in(); ++i) s += x[i] * l.weight(i, o);
    y[o] = s;
  }
  return y;
}
std::vector<double> NormReluRef(const LayerNormWeights& n, std::vector<double> x, bool relu) {
  double mean = 0, var = 0;
  for (double v : x) mean += v;
  mean /= x.size();
  for (double v : x) var += (v - mean) * (v - mean);
  var /= x.size();
  for (size_t c = 0; c < x.size(); ++c) {
    x[c] = (x[c] - mean) / std::sqrt(var + n.epsilon) * n.gamma[c] + n.beta[c];
    if (relu) x[c] = std::max(0.0, x[c]);
  }
  return x;
}
std::vector<double> MlpRef(const Mlp2& m, const std::vector<double>& x) {
  return LinearRef(m.fc2, NormReluRef(m.norm, LinearRef(m.fc1, x), true));
}

TEST(LanePoolTest, MatchesExplicitLoops) {
  std::mt19937 rng(3);
  const int c = 8;
  LanePoolWeights w{RandomMlp(c + kPoseDim, c, c, rng), RandomMlp(c, c, c, rng)};
  RowMatrix sources(30, c);
  Fill(sources, rng);
  PoolPairs pairs;
  pairs.num_targets = 7;  // Target 6 has no neighbours: it gets M_b(0).
  std::uniform_int_distribution<int> pick(0, 29);
  for (int t = 0; t < 6; ++t) {
    for (int k = 0; k <= t; ++k) {
      pairs.target.push_back(t);
      pairs.source.push_back(pick(rng));
    }
  }
  pairs.pose.resize(static_cast<Eigen::Index>(pairs.size()), kPoseDim);
  Fill(pairs.pose, rng);
  // Unsorted targets take the sequential path; sorted the chunked one: both must agree.
  for (bool shuffle : {false, true}) {
    PoolPairs p = pairs;
    if (shuffle) {
      std::reverse(p.target.begin(), p.target.end());
      std::reverse(p.source.begin(), p.source.end());
      p.pose = p.pose.colwise().reverse().eval();
    }
    const RowMatrix got = LanePoolForward(w, sources, p);
    ASSERT_EQ(got.rows(), 7);
    for (int t = 0; t < 7; ++t) {
      std::vector<double> sum(c, 0.0);
      for (size_t k = 0; k < p.size(); ++k) {
        if (p.target[k] != t) continue;
        std::vector<double> in;
        for (int j = 0; j < c; ++j) in.push_back(sources(p.source[k], j));
        for (int j = 0; j < kPoseDim; ++j) in.push_back(p.pose(k, j));
        const std::vector<double> m = MlpRef(w.a, in);
        for (int j = 0; j < c; ++j) sum[j] += m[j];
      }
      const std::vector<double> expected = MlpRef(w.b, sum);
      for (int j = 0; j < c; ++j) EXPECT_NEAR(got(t, j), expected[j], 1e-4) << t << "," << j;
    }
  }
}

TEST(Conv1dTest, MatchesExplicitLoopsWithStrideAndPadding) {
  std::mt19937 rng(5);
  const int c = 4, k = 3, items = 2, length = 7;
  Conv1dLayer layer = Conv1dLayer::Allocate(c, k);
  Fill(layer.weight, rng, 0.5f);
  Fill(layer.bias, rng, 0.1f);
  RowMatrix x(items * length, c);
  Fill(x, rng);
  const RowMatrix got = Conv1dForward(layer, x, items, length);
  const int out_len = 4;  // ceil(7 / 2)
  ASSERT_EQ(got.rows(), items * out_len);
  for (int i = 0; i < items; ++i) {
    for (int o = 0; o < out_len; ++o) {
      std::vector<double> y(c);
      for (int oc = 0; oc < c; ++oc) {
        double s = layer.bias[oc];
        for (int j = 0; j < k; ++j) {
          const int t = 2 * o - 1 + j;  // stride 2, padding 1
          if (t < 0 || t >= length) continue;
          for (int ic = 0; ic < c; ++ic) s += x(i * length + t, ic) * layer.weight(j * c + ic, oc);
        }
        y[oc] = s;
      }
      y = NormReluRef(layer.norm, y, true);
      for (int oc = 0; oc < c; ++oc) EXPECT_NEAR(got(i * out_len + o, oc), y[oc], 1e-5);
    }
  }
}

TEST(ShortcutTest, MasksInvalidStepsAndTakesTheLastStep) {
  std::mt19937 rng(9);
  const int c = 6, items = 2, length = 5;
  ShortcutWeights w = ShortcutWeights::Allocate(c, 3, length);
  std::vector<ParamRef> refs;
  w.Collect("s", refs);
  for (ParamRef& p : refs) {
    if (p.vector) Fill(*p.vector, rng, 0.3f);
    if (p.matrix) Fill(*p.matrix, rng, 0.3f);
  }
  ASSERT_EQ(w.cnn.size(), 1u);  // 5 -> 3
  RowMatrix nodes(4, c);
  Fill(nodes, rng);
  PoolPairs pairs;
  pairs.num_targets = items * length;
  for (int t = 0; t < pairs.num_targets; ++t) {
    pairs.target.push_back(t);
    pairs.source.push_back(t % 4);
  }
  pairs.pose = RowMatrix::Zero(pairs.num_targets, kPoseDim);
  Fill(pairs.pose, rng);
  std::vector<uint8_t> valid(pairs.num_targets, 1);
  const RowMatrix all = ShortcutForward(w, nodes, pairs, valid, items, length);
  ASSERT_EQ(all.rows(), items);
  // Only the last output step (inputs 3, 4) counts: changing input 0 of item 0 does nothing...
  valid[0] = 0;
  const RowMatrix early = ShortcutForward(w, nodes, pairs, valid, items, length);
  EXPECT_EQ((all - early).cwiseAbs().maxCoeff(), 0.f);
  // ...while masking the most recent step of item 1 changes item 1 only.
  valid[0] = 1;
  valid[2 * length - 1] = 0;
  const RowMatrix late = ShortcutForward(w, nodes, pairs, valid, items, length);
  EXPECT_EQ((all.row(0) - late.row(0)).cwiseAbs().maxCoeff(), 0.f);
  EXPECT_GT((all.row(1) - late.row(1)).cwiseAbs().maxCoeff(), 1e-4f);
}

TEST(ParamLayoutTest, TorchLayoutRoundTrips) {
  NetworkWeights w = NetworkWeights::Random(ModelConfig{}, 11);
  NetworkWeights copy = NetworkWeights::Allocate(ModelConfig{});
  std::vector<ParamRef> from = w.Parameters(), to = copy.Parameters();
  ASSERT_EQ(from.size(), to.size());
  for (size_t i = 0; i < from.size(); ++i) {
    ASSERT_EQ(from[i].name, to[i].name);
    const std::vector<float> torch = WriteTorchLayout(from[i]);
    int64_t n = 1;
    for (int64_t d : from[i].torch_shape) n *= d;
    ASSERT_EQ(static_cast<int64_t>(torch.size()), n) << from[i].name;
    ReadTorchLayout(to[i], torch);
  }
  // A linear weight is [out, in] in torch: element (o, i) is engine (i, o).
  const Linear& l = w.input_fc1;
  const std::vector<float> t = WriteTorchLayout(from[0]);
  EXPECT_EQ(from[0].name, "input.fc1.weight");
  EXPECT_EQ(t[2 * l.in() + 5], l.weight(5, 2));
  // A conv weight is [out, in, k]: element (o, i, j) is engine (j * in + i, o).
  const Conv1dLayer& conv = w.encoder[0].shortcut.cnn[0];
  for (const ParamRef& p : from) {
    if (p.name != "encoder.block0.shortcut.cnn0.weight") continue;
    const std::vector<float> v = WriteTorchLayout(p);
    const int64_t in = p.torch_shape[1], k = p.torch_shape[2];
    EXPECT_EQ(v[(3 * in + 7) * k + 2], conv.weight(2 * in + 7, 3));
  }
  for (size_t i = 0; i < from.size(); ++i) {
    if (from[i].matrix) {
      EXPECT_EQ(*from[i].matrix, *to[i].matrix) << from[i].name;
    }
    if (from[i].vector) {
      EXPECT_EQ(*from[i].vector, *to[i].vector) << from[i].name;
    }
  }
  EXPECT_GT(w.NumParameters(), 500000);
}

}  // namespace
}  // namespace lanercnn::model
