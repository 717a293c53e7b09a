// The network's matrix products in bf16 for training: bf16 operands, fp32
// accumulation, the fp32 weights staying the master copy (docs/training.md,
// "BF16 products").
//
// PackBf16Products gives every weight matrix of a NetworkWeights a bf16 copy
// in the kernel's layout (src/bf16_gemm.h); while a matrix has a copy made
// from its own storage, its forward product, its input gradient and its
// weight gradient run through the AVX-512 BF16 kernel, the rest of the
// arithmetic (gathers, LayerNorms, sums) in fp32 as before. The copies are
// a snapshot: whoever changes the fp32 weights in place (the optimiser,
// loading a checkpoint) packs again before the next step. A copy of the
// weights owns other storage, so its products ignore the packs it shares and
// run in fp32; ZerosLike drops them.
//
// Kept in fp32 on purpose: maps with fewer than 16 outputs (the goal logit
// and residual heads: a matrix-vector product gains nothing and the logits
// drive the OHEM draw), LanePool's 5 pose rows, and everything in double
// (the gradient checks). Serving never packs, so the engine's outputs do not
// change. On a CPU without AVX-512 BF16 nothing is packed.
#ifndef LANERCNN_MODEL_BF16_PRODUCTS_H_
#define LANERCNN_MODEL_BF16_PRODUCTS_H_

#include "lanercnn/model/network.h"

namespace lanercnn::model {

// This CPU runs the bf16 kernel (AVX-512 F, BW, VL and BF16).
bool Bf16ProductsSupported();

// (Re)makes every bf16 copy from the current fp32 weights. False, with
// nothing packed (and any old copies dropped), where !Bf16ProductsSupported().
bool PackBf16Products(NetworkWeights& w);

// Drops every bf16 copy: the products run in fp32 again.
void DropBf16Products(NetworkWeights& w);

// Matrices of `w` whose products the bf16 kernel would run now (the tests'
// and the log's view of what PackBf16Products did).
int CountBf16Products(const NetworkWeights& w);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_BF16_PRODUCTS_H_
