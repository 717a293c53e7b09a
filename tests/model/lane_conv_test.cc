// LaneConv against a naive dense reference: explicit 0/1 adjacency matrices,
// separate products per relation, LayerNorm by explicit loops.
#include "lanercnn/model/lane_conv.h"

#include <random>
#include <set>
#include <tuple>

#include <omp.h>

#include "gtest/gtest.h"
#include "lanercnn/model/layers.h"
#include "model/gradient_check.h"

namespace lanercnn::model {
namespace {

using Dense = Eigen::MatrixXd;

GraphRelations RandomGraph(int nodes, int relations, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> pick(0, nodes - 1);
  GraphRelations g;
  g.num_nodes = nodes;
  g.relations.resize(relations);
  for (auto& e : g.relations) {
    std::set<std::pair<int, int>> pairs;
    for (int i = 0; i < nodes; ++i) pairs.insert({pick(rng), pick(rng)});
    for (const auto& [u, v] : pairs) {
      e.u.push_back(u);
      e.v.push_back(v);
    }
  }
  return g;
}

Dense ToDense(const RowMatrix& m) { return m.cast<double>(); }

void DenseLayerNorm(Dense& x, const LayerNormWeights& w) {
  for (int r = 0; r < x.rows(); ++r) {
    double mean = 0, var = 0;
    for (int c = 0; c < x.cols(); ++c) mean += x(r, c);
    mean /= x.cols();
    for (int c = 0; c < x.cols(); ++c) var += (x(r, c) - mean) * (x(r, c) - mean);
    var /= x.cols();
    for (int c = 0; c < x.cols(); ++c) {
      x(r, c) = (x(r, c) - mean) / std::sqrt(var + w.epsilon) * w.gamma[c] + w.beta[c];
    }
  }
}

Dense Reference(const LaneConvWeights& w, const GraphRelations& g, const RowMatrix& f) {
  const int c = w.channels();
  const Dense F = ToDense(f);
  Dense y = F * ToDense(w.stacked.topRows(c));
  for (int r = 0; r < w.relations(); ++r) {
    Dense A = Dense::Zero(g.num_nodes, g.num_nodes);
    for (size_t i = 0; i < g.relations[r].size(); ++i) A(g.relations[r].u[i], g.relations[r].v[i]) = 1;
    y += A * F * ToDense(w.stacked.middleRows((r + 1) * c, c));
  }
  DenseLayerNorm(y, w.norm1);
  y = y.cwiseMax(0.0);
  Dense z = y * ToDense(w.out);
  DenseLayerNorm(z, w.norm2);
  return (z + F).cwiseMax(0.0);
}

TEST(LaneConvTest, MatchesDenseReference) {
  // 600 nodes span several of the kernel's 256-row chunks (run in parallel).
  for (uint32_t seed : {1u, 2u, 3u, 4u}) {
    const int nodes = seed == 4 ? 600 : 9, channels = 8, relations = 14;
    const GraphRelations g = RandomGraph(nodes, relations, seed);
    const LaneConvWeights w = LaneConvWeights::Random(channels, relations, seed + 10);
    std::mt19937 rng(seed + 20);
    std::normal_distribution<float> normal;
    RowMatrix f(nodes, channels);
    for (int i = 0; i < f.size(); ++i) f.data()[i] = normal(rng);
    const Dense expected = Reference(w, g, f);
    RowMatrix got = f;
    ASSERT_TRUE(LaneConvForward(w, g, got).ok());
    double worst = 0;
    for (int r = 0; r < nodes; ++r)
      for (int c = 0; c < channels; ++c) worst = std::max(worst, std::abs(got(r, c) - expected(r, c)));
    EXPECT_LT(worst, 1e-4) << "seed " << seed;
  }
}

TEST(LaneConvTest, AggregatesAreScatterAddsNotMeans) {
  GraphRelations g;
  g.num_nodes = 3;
  g.relations.resize(1);
  g.relations[0].u = {0, 0};
  g.relations[0].v = {1, 2};
  RowMatrix f(3, 2);
  f << 1, 2, 10, 20, 100, 200;
  RowMatrix agg;
  AggregateRelations(f, g, agg);
  ASSERT_EQ(agg.cols(), 4);
  EXPECT_FLOAT_EQ(agg(0, 2), 110);
  EXPECT_FLOAT_EQ(agg(0, 3), 220);
  EXPECT_FLOAT_EQ(agg(1, 2), 0);
  EXPECT_FLOAT_EQ(agg(2, 0), 100);
}

TEST(LaneConvTest, RejectsMismatchedInput) {
  const GraphRelations g = RandomGraph(5, 14, 4);
  const LaneConvWeights w = LaneConvWeights::Random(4, 14, 5);
  RowMatrix wrong_width = RowMatrix::Zero(5, 3);
  EXPECT_FALSE(LaneConvForward(w, g, wrong_width).ok());
  GraphRelations fewer = g;
  fewer.relations.pop_back();
  RowMatrix f = RowMatrix::Zero(5, 4);
  EXPECT_FALSE(LaneConvForward(w, fewer, f).ok());
  GraphRelations bad = g;
  bad.relations[0].u.push_back(7);
  bad.relations[0].v.push_back(0);
  EXPECT_FALSE(LaneConvForward(w, bad, f).ok());
}

TEST(LaneConvTest, PermutingNodesPermutesOutputs) {
  const int nodes = 6, channels = 4;
  const GraphRelations g = RandomGraph(nodes, 14, 8);
  const LaneConvWeights w = LaneConvWeights::Random(channels, 14, 9);
  RowMatrix f = RowMatrix::Random(nodes, channels);
  const std::vector<int> perm = {3, 0, 5, 1, 4, 2};  // new index of old node i
  GraphRelations pg = g;
  for (auto& e : pg.relations) {
    for (auto& u : e.u) u = perm[u];
    for (auto& v : e.v) v = perm[v];
  }
  RowMatrix pf(nodes, channels);
  for (int i = 0; i < nodes; ++i) pf.row(perm[i]) = f.row(i);
  RowMatrix out = f, pout = pf;
  ASSERT_TRUE(LaneConvForward(w, g, out).ok());
  ASSERT_TRUE(LaneConvForward(w, pg, pout).ok());
  for (int i = 0; i < nodes; ++i) {
    for (int c = 0; c < channels; ++c) EXPECT_NEAR(pout(perm[i], c), out(i, c), 1e-5);
  }
}

namespace gc = gradient_check;

TEST(LayerNormGradientTest, MatchesCentralDifferences) {
  // 1100 rows: more than one of LayerNormRows' 1024-row chunks.
  std::mt19937 rng(31);
  const int rows = 1100, c = 7;
  LayerNormWeightsT<double> w = AllocateLayerNorm<double>(c);
  std::vector<ParamRefT<double>> weights;
  CollectLayerNorm("norm", w, weights);
  gc::RandomFill(weights, rng);
  gc::Matrix x = gc::RandomMatrix(rows, c, rng);
  const gc::Matrix r = gc::RandomMatrix(rows, c, rng);
  const gc::Objective objective = [&] {
    gc::Matrix y = x;
    LayerNormRows(y, w);
    return gc::Evaluation{gc::Dot(y, r), {}};
  };
  LayerNormTape<double> tape;
  gc::Matrix y = x;
  LayerNormRows(y, w, &tape);
  gc::Matrix grad_x = r;
  LayerNormWeightsT<double> grad = ZerosLike(w);
  LayerNormBackward(w, tape, grad_x, grad);
  std::vector<ParamRefT<double>> grads;
  CollectLayerNorm("norm", grad, grads);
  std::vector<gc::Tensor> tensors = gc::Of(weights, grads);
  tensors.push_back(gc::Of("x", x, grad_x));
  gc::ExpectGradientsMatch(objective, tensors, /*max_entries=*/100);
}

// Checks every weight of a LaneConv block on `g` (the stacked weight one
// relation block at a time) and up to `max_entries` entries of its input.
void ExpectLaneConvGradientsMatch(const GraphRelations& g, int channels, uint32_t seed,
                                  int max_entries) {
  const int relations = static_cast<int>(g.relations.size());
  LaneConvWeightsT<double> w = LaneConvWeightsT<double>::Random(channels, relations, seed);
  std::mt19937 rng(seed + 1);
  gc::Matrix f = gc::RandomMatrix(g.num_nodes, channels, rng);
  const gc::Matrix r = gc::RandomMatrix(g.num_nodes, channels, rng);
  const gc::Objective objective = [&] {
    gc::Matrix out = f;
    LaneConvTape<double> tape;
    EXPECT_TRUE(LaneConvForward(w, g, out, &tape).ok());
    gc::Evaluation e{gc::Dot(out, r), {}};
    gc::AppendPositive(tape.hidden, e.relu_pattern);
    gc::AppendPositive(tape.output, e.relu_pattern);
    return e;
  };
  gc::Matrix out = f;
  LaneConvTape<double> tape;
  ASSERT_TRUE(LaneConvForward(w, g, out, &tape).ok());
  gc::Matrix grad_f = r;
  LaneConvWeightsT<double> grad = ZerosLike(w);
  ASSERT_TRUE(LaneConvBackward(w, g, tape, grad_f, grad).ok());

  const Eigen::Index block = static_cast<Eigen::Index>(channels) * channels;
  std::vector<gc::Tensor> tensors;
  for (int b = 0; b <= relations; ++b) {
    tensors.push_back({"stacked block " + std::to_string(b), w.stacked.data() + b * block,
                       grad.stacked.data() + b * block, block});
    if (b > 0 && g.relations[b - 1].size() == 0) {
      EXPECT_EQ(grad.stacked.middleRows(b * channels, channels).cwiseAbs().maxCoeff(), 0.0)
          << "empty relation " << b - 1;
    }
  }
  std::vector<ParamRefT<double>> weights, grads;
  CollectLaneConv("conv", w, weights);
  CollectLaneConv("conv", grad, grads);
  const std::vector<gc::Tensor> rest = gc::Of(weights, grads);
  tensors.insert(tensors.end(), rest.begin() + 1, rest.end());  // [0] is the stacked weight.
  tensors.push_back(gc::Of("features", f, grad_f));
  gc::ExpectGradientsMatch(objective, tensors, max_entries);
}

TEST(LaneConvGradientTest, EmptyRelationsAndIsolatedNodes) {
  GraphRelations g = RandomGraph(12, 14, 41);
  g.relations[2] = {};
  g.relations[9] = {};
  // Nodes 10 and 11 neither send nor receive.
  for (mapdb::NodeEdges& e : g.relations) {
    mapdb::NodeEdges kept;
    for (size_t i = 0; i < e.size(); ++i) {
      if (e.u[i] >= 10 || e.v[i] >= 10) continue;
      kept.u.push_back(e.u[i]);
      kept.v.push_back(e.v[i]);
    }
    e = kept;
  }
  ExpectLaneConvGradientsMatch(g, 6, 42, 0);
}

TEST(LaneConvGradientTest, OneNodeGraph) {
  GraphRelations alone;
  alone.num_nodes = 1;
  alone.relations.resize(3);
  ExpectLaneConvGradientsMatch(alone, 5, 43, 0);
  GraphRelations self_loop = alone;
  self_loop.relations[1].u = {0};
  self_loop.relations[1].v = {0};
  ExpectLaneConvGradientsMatch(self_loop, 5, 44, 0);
}

TEST(LaneConvGradientTest, SeveralRowChunks) {
  // 600 nodes: three of the kernels' 256-row chunks, the weight gradients
  // summed over the chunks' partials.
  ExpectLaneConvGradientsMatch(RandomGraph(600, 14, 45), 4, 46, /*max_entries=*/100);
}

TEST(LaneConvGradientTest, ReverseEdgesTransposesEveryRelation) {
  const GraphRelations g = RandomGraph(40, 5, 47);
  auto incoming = CompileIncoming(g);
  ASSERT_TRUE(incoming.ok());
  const IncomingEdges reversed = ReverseEdges(*incoming);
  ASSERT_EQ(reversed.offsets.size(), incoming->offsets.size());
  std::multiset<std::tuple<int, int, int>> forward, backward;  // (relation, receiver, sender)
  for (int u = 0; u < g.num_nodes; ++u) {
    for (int e = incoming->offsets[u]; e < incoming->offsets[u + 1]; ++e) {
      forward.insert({incoming->relation[e], u, incoming->source[e]});
    }
    for (int e = reversed.offsets[u]; e < reversed.offsets[u + 1]; ++e) {
      backward.insert({reversed.relation[e], reversed.source[e], u});
    }
  }
  EXPECT_EQ(forward, backward);
}

TEST(LaneConvTrainingTest, TapedForwardIsTheServingForwardAndBackwardIsDeterministic) {
  const GraphRelations g = RandomGraph(700, 14, 51);
  const LaneConvWeights w = LaneConvWeights::Random(16, 14, 52);
  std::mt19937 rng(53);
  std::normal_distribution<float> normal;
  RowMatrix f(700, 16), r(700, 16);
  for (int i = 0; i < f.size(); ++i) f.data()[i] = normal(rng);
  for (int i = 0; i < r.size(); ++i) r.data()[i] = normal(rng);
  RowMatrix served = f, taped = f;
  LaneConvTape<float> tape;
  ASSERT_TRUE(LaneConvForward(w, g, served).ok());
  ASSERT_TRUE(LaneConvForward(w, g, taped, &tape).ok());
  EXPECT_TRUE(gc::SameBits(served, taped));
  EXPECT_TRUE(gc::SameBits(tape.output, served));

  // The same bits run to run, and on one thread as on all of them.
  std::vector<RowMatrix> grad_inputs;
  std::vector<LaneConvWeights> grads;
  const int threads = omp_get_max_threads();
  for (int run_threads : {threads, threads, 1}) {
    omp_set_num_threads(run_threads);
    RowMatrix grad_f = r;
    LaneConvWeights grad = ZerosLike(w);
    ASSERT_TRUE(LaneConvBackward(w, g, tape, grad_f, grad).ok());
    grad_inputs.push_back(grad_f);
    grads.push_back(grad);
  }
  omp_set_num_threads(threads);
  for (int run : {1, 2}) {
    EXPECT_TRUE(gc::SameBits(grad_inputs[0], grad_inputs[run])) << run;
    EXPECT_TRUE(gc::SameBits(grads[0].stacked, grads[run].stacked)) << run;
    EXPECT_TRUE(gc::SameBits(grads[0].out, grads[run].out)) << run;
    EXPECT_EQ(grads[0].norm1.gamma, grads[run].norm1.gamma) << run;
    EXPECT_EQ(grads[0].norm2.beta, grads[run].norm2.beta) << run;
  }

  // The float instantiation computes the double one's gradients, to float precision.
  LaneConvWeightsT<double> wd{w.stacked.cast<double>(),
                              {w.norm1.gamma.cast<double>(), w.norm1.beta.cast<double>()},
                              w.out.cast<double>(),
                              {w.norm2.gamma.cast<double>(), w.norm2.beta.cast<double>()}};
  RowMatrixT<double> fd = f.cast<double>();
  LaneConvTape<double> tape_d;
  ASSERT_TRUE(LaneConvForward(wd, g, fd, &tape_d).ok());
  RowMatrixT<double> grad_fd = r.cast<double>();
  LaneConvWeightsT<double> grad_d = ZerosLike(wd);
  ASSERT_TRUE(LaneConvBackward(wd, g, tape_d, grad_fd, grad_d).ok());
  const auto relative = [](const RowMatrixT<double>& a, const RowMatrixT<double>& b) {
    return (a - b).norm() / (a.norm() + b.norm());
  };
  EXPECT_LT(relative(grad_inputs[0].cast<double>(), grad_fd), 1e-4);
  EXPECT_LT(relative(grads[0].stacked.cast<double>(), grad_d.stacked), 1e-4);
  EXPECT_LT(relative(grads[0].out.cast<double>(), grad_d.out), 1e-4);
}

TEST(LaneConvTrainingTest, BackwardRejectsATapeOfAnotherShape) {
  const GraphRelations g = RandomGraph(8, 14, 61);
  const LaneConvWeights w = LaneConvWeights::Random(4, 14, 62);
  RowMatrix f = RowMatrix::Random(8, 4);
  LaneConvTape<float> tape;
  ASSERT_TRUE(LaneConvForward(w, g, f, &tape).ok());
  const GraphRelations other = RandomGraph(9, 14, 63);
  RowMatrix grad_f = RowMatrix::Ones(9, 4);
  LaneConvWeights grad = ZerosLike(w);
  EXPECT_FALSE(LaneConvBackward(w, other, tape, grad_f, grad).ok());
  grad_f = RowMatrix::Ones(8, 4);
  LaneConvWeights wrong = AllocateLaneConv(4, 13);
  EXPECT_FALSE(LaneConvBackward(w, g, tape, grad_f, wrong).ok());
  EXPECT_TRUE(LaneConvBackward(w, g, tape, grad_f, grad).ok());
}

}  // namespace
}  // namespace lanercnn::model
