#include "lanercnn/model/layers.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "gtest/gtest.h"
#include "lanercnn/model/network.h"
#include "model/gradient_check.h"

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

namespace gc = gradient_check;

TEST(LinearGradientTest, WithAndWithoutBias) {
  for (bool with_bias : {true, false}) {
    std::mt19937 rng(with_bias ? 71 : 72);
    LinearT<double> l = LinearT<double>::Allocate(6, 5, with_bias);
    std::vector<ParamRefT<double>> weights, grads;
    l.Collect("fc", weights);
    EXPECT_EQ(weights.size(), with_bias ? 2u : 1u);
    gc::RandomFill(weights, rng);
    // 1100 rows: the weight gradient sums two 1024-row chunks' partials.
    gc::Matrix x = gc::RandomMatrix(1100, 6, rng);
    const gc::Matrix r = gc::RandomMatrix(1100, 5, rng);
    const gc::Objective objective = [&] { return gc::Evaluation{gc::Dot(l.Apply(x), r), {}}; };
    LinearT<double> grad = ZerosLike(l);
    const gc::Matrix grad_x = LinearBackward(l, x, r, grad);
    grad.Collect("fc", grads);
    std::vector<gc::Tensor> tensors = gc::Of(weights, grads);
    tensors.push_back(gc::Of("x", x, grad_x));
    gc::ExpectGradientsMatch(objective, tensors, /*max_entries=*/100);
  }
}

TEST(ReluGradientTest, PassesTheGradientWhereTheOutputIsPositive) {
  std::mt19937 rng(73);
  gc::Matrix x = gc::RandomMatrix(20, 6, rng);
  const gc::Matrix r = gc::RandomMatrix(20, 6, rng);
  const gc::Objective objective = [&] {
    gc::Matrix y = x;
    ReluInPlace(y);
    gc::Evaluation e{gc::Dot(y, r), {}};
    gc::AppendPositive(y, e.relu_pattern);
    return e;
  };
  gc::Matrix y = x;
  ReluInPlace(y);
  gc::Matrix grad = r;
  ReluBackwardInPlace(y, grad);
  gc::ExpectGradientsMatch(objective, {gc::Of("x", x, grad)});
  gc::Matrix at_zero = gc::Matrix::Zero(1, 2), g = gc::Matrix::Ones(1, 2);
  ReluBackwardInPlace(at_zero, g);
  EXPECT_EQ(g.sum(), 0.0);  // PyTorch's subgradient at 0.
}

TEST(Mlp2GradientTest, MatchesCentralDifferences) {
  std::mt19937 rng(74);
  Mlp2T<double> m = Mlp2T<double>::Allocate(6, 7, 4);
  std::vector<ParamRefT<double>> weights, grads;
  m.Collect("mlp", weights);
  gc::RandomFill(weights, rng);
  // 1100 rows: two of Apply's 1024-row chunks.
  gc::Matrix x = gc::RandomMatrix(1100, 6, rng);
  const gc::Matrix r = gc::RandomMatrix(1100, 4, rng);
  const gc::Objective objective = [&] {
    Mlp2Tape<double> t;
    gc::Evaluation e{gc::Dot(m.Apply(x, &t), r), {}};
    gc::AppendPositive(t.hidden, e.relu_pattern);
    return e;
  };
  Mlp2Tape<double> tape;
  m.Apply(x, &tape);
  Mlp2T<double> grad = ZerosLike(m);
  const gc::Matrix grad_x = Mlp2Backward(m, tape, r, grad);
  grad.Collect("mlp", grads);
  std::vector<gc::Tensor> tensors = gc::Of(weights, grads);
  tensors.push_back(gc::Of("x", x, grad_x));
  gc::ExpectGradientsMatch(objective, tensors, /*max_entries=*/100);
}

// Sorted pairs, 0 .. max_per_target per target; targets in `lonely` get none.
PoolPairs RandomPairs(int targets, int sources, int max_per_target, std::mt19937& rng,
                      const std::vector<int>& lonely = {}) {
  PoolPairs p;
  p.num_targets = targets;
  std::uniform_int_distribution<int> pick(0, sources - 1), count(1, max_per_target);
  for (int t = 0; t < targets; ++t) {
    if (std::find(lonely.begin(), lonely.end(), t) != lonely.end()) continue;
    for (int k = count(rng); k > 0; --k) {
      p.target.push_back(t);
      p.source.push_back(pick(rng));
    }
  }
  p.pose.resize(static_cast<Eigen::Index>(p.size()), kPoseDim);
  Fill(p.pose, rng);
  return p;
}

PoolPairs Reversed(PoolPairs p) {
  std::reverse(p.target.begin(), p.target.end());
  std::reverse(p.source.begin(), p.source.end());
  p.pose = p.pose.colwise().reverse().eval();
  return p;
}

void AppendPoolPattern(const LanePoolTape<double>& t, std::vector<uint8_t>& pattern) {
  gc::AppendPositive(t.hidden, pattern);
  gc::AppendPositive(t.b.hidden, pattern);
}

void ExpectLanePoolGradientsMatch(int channels, int num_sources, const PoolPairs& pairs,
                                  uint32_t seed, int max_entries) {
  std::mt19937 rng(seed);
  LanePoolWeightsT<double> w = LanePoolWeightsT<double>::Allocate(channels);
  std::vector<ParamRefT<double>> weights, grads;
  w.Collect("pool", weights);
  gc::RandomFill(weights, rng);
  gc::Matrix sources = gc::RandomMatrix(num_sources, channels, rng);
  const gc::Matrix r = gc::RandomMatrix(pairs.num_targets, channels, rng);
  const gc::Objective objective = [&] {
    LanePoolTape<double> t;
    gc::Evaluation e{gc::Dot(LanePoolForward(w, sources, pairs, &t), r), {}};
    AppendPoolPattern(t, e.relu_pattern);
    return e;
  };
  LanePoolTape<double> tape;
  LanePoolForward(w, sources, pairs, &tape);
  LanePoolWeightsT<double> grad = ZerosLike(w);
  const gc::Matrix grad_sources = LanePoolBackward(w, pairs, tape, r, grad);
  grad.Collect("pool", grads);
  std::vector<gc::Tensor> tensors = gc::Of(weights, grads);
  tensors.push_back(gc::Of("sources", sources, grad_sources));
  gc::ExpectGradientsMatch(objective, tensors, max_entries);
}

TEST(LanePoolGradientTest, TargetsWithoutNeighboursSortedAndUnsorted) {
  std::mt19937 rng(75);
  const PoolPairs pairs = RandomPairs(9, 20, 3, rng, /*lonely=*/{4, 8});
  ExpectLanePoolGradientsMatch(5, 20, pairs, 76, 0);            // The chunked path.
  ExpectLanePoolGradientsMatch(5, 20, Reversed(pairs), 77, 0);  // The sequential one.
}

TEST(LanePoolGradientTest, SeveralTargetChunks) {
  // 600 targets: three 256-target chunks, run in parallel.
  std::mt19937 rng(78);
  ExpectLanePoolGradientsMatch(4, 300, RandomPairs(600, 300, 3, rng, {17, 300}), 79,
                               /*max_entries=*/100);
}

void ExpectConv1dGradientsMatch(int channels, int kernel, int items, int length, uint32_t seed) {
  std::mt19937 rng(seed);
  Conv1dLayerT<double> layer = Conv1dLayerT<double>::Allocate(channels, kernel);
  std::vector<ParamRefT<double>> weights, grads;
  layer.Collect("conv", weights);
  gc::RandomFill(weights, rng);
  gc::Matrix x = gc::RandomMatrix(items * length, channels, rng);
  const gc::Matrix r = gc::RandomMatrix(items * ((length + 1) / 2), channels, rng);
  const gc::Objective objective = [&] {
    Conv1dTape<double> t;
    gc::Evaluation e{gc::Dot(Conv1dForward(layer, x, items, length, &t), r), {}};
    gc::AppendPositive(t.output, e.relu_pattern);
    return e;
  };
  Conv1dTape<double> tape;
  Conv1dForward(layer, x, items, length, &tape);
  Conv1dLayerT<double> grad = ZerosLike(layer);
  const gc::Matrix grad_x = Conv1dBackward(layer, tape, r, items, length, grad);
  grad.Collect("conv", grads);
  std::vector<gc::Tensor> tensors = gc::Of(weights, grads);
  tensors.push_back(gc::Of("x", x, grad_x));
  gc::ExpectGradientsMatch(objective, tensors);
}

TEST(Conv1dGradientTest, StrideTwoWithPadding) {
  // Odd and even lengths (the last window half in the padding or not), a
  // one-step sequence, and a wider kernel.
  ExpectConv1dGradientsMatch(4, 3, 3, 7, 81);
  ExpectConv1dGradientsMatch(4, 3, 3, 6, 82);
  ExpectConv1dGradientsMatch(4, 3, 2, 1, 83);
  ExpectConv1dGradientsMatch(3, 5, 2, 9, 84);
}

void AppendShortcutPattern(const ShortcutTape<double>& t, std::vector<uint8_t>& pattern) {
  AppendPoolPattern(t.pool, pattern);
  for (const Conv1dTape<double>& c : t.cnn) gc::AppendPositive(c.output, pattern);
}

TEST(ShortcutGradientTest, InvalidRowsAndStepsWithoutPoolNeighbours) {
  std::mt19937 rng(85);
  const int c = 4, items = 3, length = 9, nodes = 15;  // Two CNN layers: 9 -> 5 -> 3.
  ShortcutWeightsT<double> w = ShortcutWeightsT<double>::Allocate(c, 3, length);
  ASSERT_EQ(w.cnn.size(), 2u);
  std::vector<ParamRefT<double>> weights, grads;
  w.Collect("shortcut", weights);
  gc::RandomFill(weights, rng);
  gc::Matrix node_features = gc::RandomMatrix(nodes, c, rng);
  const PoolPairs pairs = RandomPairs(items * length, nodes, 2, rng, /*lonely=*/{5, 13});
  std::vector<uint8_t> valid(items * length, 1);
  for (int r : {0, 3, 10, 2 * length + length - 1}) valid[r] = 0;  // Item 2's last step too.
  const gc::Matrix r = gc::RandomMatrix(items, c, rng);
  const gc::Objective objective = [&] {
    ShortcutTape<double> t;
    gc::Evaluation e{
        gc::Dot(ShortcutForward(w, node_features, pairs, valid, items, length, &t), r), {}};
    AppendShortcutPattern(t, e.relu_pattern);
    return e;
  };
  ShortcutTape<double> tape;
  ShortcutForward(w, node_features, pairs, valid, items, length, &tape);
  ShortcutWeightsT<double> grad = ZerosLike(w);
  const gc::Matrix grad_nodes =
      ShortcutBackward(w, pairs, valid, items, length, tape, r, grad);
  grad.Collect("shortcut", grads);
  std::vector<gc::Tensor> tensors = gc::Of(weights, grads);
  tensors.push_back(gc::Of("node features", node_features, grad_nodes));
  gc::ExpectGradientsMatch(objective, tensors);
}

TEST(LayersTrainingTest, TapedForwardsAreTheServingForwards) {
  std::mt19937 rng(91);
  const int c = 16;
  ShortcutWeights w = ShortcutWeights::Allocate(c, 3, 19);
  std::vector<ParamRef> refs;
  w.Collect("s", refs);
  for (ParamRef& p : refs) {
    if (p.vector) Fill(*p.vector, rng, 0.3f);
    if (p.matrix) Fill(*p.matrix, rng, 0.3f);
  }
  RowMatrix x(1500, c), sources(400, c);
  Fill(x, rng);
  Fill(sources, rng);
  Mlp2Tape<float> mlp_tape;
  EXPECT_TRUE(gc::SameBits(w.pool.b.Apply(x), w.pool.b.Apply(x, &mlp_tape)));
  for (const PoolPairs& pairs : {RandomPairs(600, 400, 3, rng, {9}), Reversed(RandomPairs(50, 400, 3, rng))}) {
    LanePoolTape<float> tape;
    EXPECT_TRUE(gc::SameBits(LanePoolForward(w.pool, sources, pairs),
                             LanePoolForward(w.pool, sources, pairs, &tape)));
  }
  Conv1dTape<float> conv_tape;
  EXPECT_TRUE(gc::SameBits(Conv1dForward(w.cnn[0], x, 75, 20),
                           Conv1dForward(w.cnn[0], x, 75, 20, &conv_tape)));
  const int items = 40, length = 19;
  const PoolPairs pairs = RandomPairs(items * length, 400, 2, rng, {3});
  std::vector<uint8_t> valid(items * length, 1);
  for (size_t i = 0; i < valid.size(); i += 7) valid[i] = 0;
  ShortcutTape<float> tape;
  const RowMatrix served = ShortcutForward(w, sources, pairs, valid, items, length);
  EXPECT_TRUE(gc::SameBits(served, ShortcutForward(w, sources, pairs, valid, items, length, &tape)));

  // The backward is the same bits run to run (fixed chunks, fixed-order sums).
  RowMatrix r(items, c);
  Fill(r, rng);
  std::vector<RowMatrix> grad_sources;
  std::vector<ShortcutWeights> grads;
  for (int run = 0; run < 2; ++run) {
    ShortcutWeights grad = ZerosLike(w);
    grad_sources.push_back(ShortcutBackward(w, pairs, valid, items, length, tape, r, grad));
    grads.push_back(std::move(grad));
  }
  EXPECT_TRUE(gc::SameBits(grad_sources[0], grad_sources[1]));
  std::vector<ParamRef> first, second;
  grads[0].Collect("s", first);
  grads[1].Collect("s", second);
  ASSERT_EQ(first.size(), refs.size());
  for (size_t i = 0; i < first.size(); ++i) {
    EXPECT_EQ(first[i].name, refs[i].name);
    if (first[i].matrix) {
      EXPECT_TRUE(gc::SameBits(*first[i].matrix, *second[i].matrix)) << first[i].name;
      EXPECT_GT(first[i].matrix->cwiseAbs().maxCoeff(), 0.f) << first[i].name;
    } else {
      EXPECT_EQ(*first[i].vector, *second[i].vector) << first[i].name;
    }
  }
}

}  // namespace
}  // namespace lanercnn::model
