// LaneConv against a naive dense reference: explicit 0/1 adjacency matrices,
// separate products per relation, LayerNorm by explicit loops.
#include "lanercnn/model/lane_conv.h"

#include <random>
#include <set>

#include "gtest/gtest.h"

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

}  // namespace
}  // namespace lanercnn::model
