#include "lanercnn/model/bf16_products.h"

#include <memory>

#include "bf16_gemm.h"
#include "kernels.h"

namespace lanercnn::model {
namespace {

// Narrower maps stay fp32: one 16-lane register per row would be mostly
// padding, and the heads' logits choose OHEM's negatives.
constexpr Eigen::Index kMinBf16Outputs = 16;

// Calls v.OnLinear(map, rows) on every linear map (`rows`: the leading rows of
// its weight that its product multiplies by, LanePool's first layer leaving
// out the pose rows), v.OnConv(layer) on every 1-D convolution and
// v.OnLaneConv(block) on every LaneConv, of the layers the config runs.
template <typename Visitor>
void VisitProducts(NetworkWeights& w, Visitor& v) {
  const ModelConfig& c = w.config;
  auto mlp = [&](Mlp2& m) {
    v.OnLinear(m.fc1, m.fc1.weight.rows());
    v.OnLinear(m.fc2, m.fc2.weight.rows());
  };
  auto pool = [&](LanePoolWeights& p) {
    v.OnLinear(p.a.fc1, p.a.fc1.weight.rows() - kPoseDim);
    v.OnLinear(p.a.fc2, p.a.fc2.weight.rows());
    mlp(p.b);
  };
  auto shortcut = [&](ShortcutWeights& s) {
    pool(s.pool);
    for (Conv1dLayer& layer : s.cnn) v.OnConv(layer);
  };
  auto blocks = [&](std::vector<NetworkBlock>& list) {
    for (NetworkBlock& b : list) {
      for (LaneConvWeights& conv : b.convs) v.OnLaneConv(conv);
      if (c.use_shortcut) shortcut(b.shortcut);
    }
  };
  v.OnLinear(w.input_fc1, w.input_fc1.weight.rows());
  v.OnLinear(w.input_fc2, w.input_fc2.weight.rows());
  blocks(w.encoder);
  if (c.use_interactor) {
    pool(w.gather);
    for (LaneConvWeights& conv : w.interactor) v.OnLaneConv(conv);
    pool(w.scatter);
  }
  blocks(w.decoder);
  mlp(w.cls_head);
  mlp(w.reg_head);
  if (c.use_refinement) {
    shortcut(w.refine_shortcut);
    mlp(w.refine_head);
  }
}

std::shared_ptr<const Bf16Weights> Packed(const float* source, const RowMatrix& forward,
                                          const RowMatrix& transposed) {
  auto p = std::make_shared<Bf16Weights>();
  p->source = source;
  p->forward = Bf16Matrix::Pack(forward);
  p->transposed = Bf16Matrix::Pack(transposed);
  return p;
}

struct Packer {
  void OnLinear(Linear& l, Eigen::Index rows) {
    l.bf16 = nullptr;
    if (l.weight.cols() < kMinBf16Outputs) return;
    const RowMatrix used = l.weight.topRows(rows);
    l.bf16 = Packed(l.weight.data(), used, used.transpose());
  }
  void OnConv(Conv1dLayer& layer) {
    layer.bf16 = Packed(layer.weight.data(), layer.weight, layer.weight.transpose());
  }
  void OnLaneConv(LaneConvWeights& w) {
    // The input gradient multiplies the gathered gradients by each relation's
    // block transposed (lane_conv.cc), not by the stacked weight's transpose.
    w.stacked_bf16 = Packed(w.stacked.data(), w.stacked, BlocksTransposed(w.stacked, w.out.rows()));
    w.out_bf16 = Packed(w.out.data(), w.out, w.out.transpose());
  }
};

struct Dropper {
  void OnLinear(Linear& l, Eigen::Index) { l.bf16 = nullptr; }
  void OnConv(Conv1dLayer& layer) { layer.bf16 = nullptr; }
  void OnLaneConv(LaneConvWeights& w) { w.stacked_bf16 = w.out_bf16 = nullptr; }
};

struct Counter {
  int count = 0;
  void OnLinear(Linear& l, Eigen::Index rows) {
    count += Usable<float>(l.bf16, l.weight.topRows(rows)) != nullptr;
  }
  void OnConv(Conv1dLayer& layer) { count += Usable<float>(layer.bf16, layer.weight) != nullptr; }
  void OnLaneConv(LaneConvWeights& w) {
    count += (Usable<float>(w.stacked_bf16, w.stacked) != nullptr) +
             (Usable<float>(w.out_bf16, w.out) != nullptr);
  }
};

}  // namespace

bool Bf16ProductsSupported() { return Bf16CpuSupported(); }

bool PackBf16Products(NetworkWeights& w) {
  if (!Bf16ProductsSupported()) {
    DropBf16Products(w);
    return false;
  }
  Packer packer;
  VisitProducts(w, packer);
  return true;
}

void DropBf16Products(NetworkWeights& w) {
  Dropper dropper;
  VisitProducts(w, dropper);
}

int CountBf16Products(const NetworkWeights& w) {
  // The visitor takes the weights mutably; counting only reads.
  Counter counter;
  VisitProducts(const_cast<NetworkWeights&>(w), counter);
  return counter.count;
}

}  // namespace lanercnn::model
