#include "lanercnn/train/native_step.h"

#include <omp.h>

#include <algorithm>
#include <random>
#include <thread>
#include <vector>

#include "absl/strings/str_format.h"

namespace lanercnn::train {
namespace {

// What one window keeps between the forward and its backward.
struct WindowPass {
  model::NetworkTape<float> tape;
  model::NetworkOutput out;
  WindowTargets targets;
  absl::Status status;
};

// Runs `work(i)` for i in [0, n), cut into `threads` contiguous shares, one
// std::thread each (the caller's thread takes the first), each with
// single-threaded kernels; returns the share boundaries.
template <typename Work>
std::vector<size_t> ForShares(size_t n, int threads, Work work) {
  const size_t shares = std::max<size_t>(1, std::min<size_t>(threads, n));
  std::vector<size_t> bounds(shares + 1);
  for (size_t s = 0; s <= shares; ++s) bounds[s] = n * s / shares;
  auto run = [&](size_t s) {
    omp_set_num_threads(1);
    for (size_t i = bounds[s]; i < bounds[s + 1]; ++i) work(s, i);
  };
  std::vector<std::thread> workers;
  for (size_t s = 1; s < shares; ++s) workers.emplace_back(run, s);
  const int caller_threads = omp_get_max_threads();
  run(0);
  omp_set_num_threads(caller_threads);
  for (std::thread& t : workers) t.join();
  return bounds;
}

}  // namespace

void AddGradients(model::NetworkWeights& from, model::NetworkWeights& into) {
  std::vector<model::ParamRef> a = from.Parameters(), b = into.Parameters();
  for (size_t k = 0; k < a.size(); ++k) {
    if (a[k].vector != nullptr) {
      *b[k].vector += *a[k].vector;
    } else {
      *b[k].matrix += *a[k].matrix;
    }
  }
}

absl::StatusOr<NativeStepResult> NativeLossAndGradient(
    const model::NetworkWeights& w, std::span<const TrainingSample* const> batch,
    const LossOptions& options, uint64_t seed, int threads, model::NetworkWeights& grad) {
  const model::ModelConfig& config = w.config;
  int64_t labels = 0;
  for (const TrainingSample* s : batch) labels += static_cast<int64_t>(s->labels.size());
  if (labels == 0) return absl::FailedPreconditionError("batch has no supervised actor");
  const size_t n = batch.size();
  std::vector<WindowPass> passes(n);

  // Forward, keeping each window's tape.
  ForShares(n, threads, [&](size_t, size_t i) {
    auto out = model::NetworkForward(w, batch[i]->input, &passes[i].tape);
    if (!out.ok()) {
      passes[i].status = out.status();
      return;
    }
    passes[i].out = *std::move(out);
  });
  for (const WindowPass& p : passes) {
    if (!p.status.ok()) return p.status;
  }

  // The targets, in window order from one generator, as the libtorch
  // objective draws them.
  std::mt19937_64 rng(seed);
  NativeStepResult result;
  std::vector<WindowTargets> targets(n);
  for (size_t i = 0; i < n; ++i) {
    const WindowPass& p = passes[i];
    const std::span<const float> logits(p.out.goal_logits.data(),
                                        static_cast<size_t>(p.out.goal_logits.size()));
    targets[i] =
        ChooseWindowTargets(*batch[i], logits, p.out.goal_residuals, config, options, rng);
    result.nodes += batch[i]->input.num_nodes();
  }
  result.counts = CountTargets(targets);

  // Loss, refinement and backward, window by window, into per-worker holders.
  const size_t shares = std::max<size_t>(1, std::min<size_t>(threads, n));
  std::vector<model::NetworkWeights> partial;
  partial.reserve(shares);
  for (size_t s = 0; s < shares; ++s) partial.push_back(model::ZerosLike(w));
  std::vector<LossValues> values(n);
  ForShares(n, threads, [&](size_t share, size_t i) {
    WindowPass& p = passes[i];
    const WindowTargets& t = targets[i];
    const std::span<const float> logits(p.out.goal_logits.data(),
                                        static_cast<size_t>(p.out.goal_logits.size()));
    model::RefineTape<float> refine_tape;
    model::RowMatrix refined;
    if (t.refine_items > 0) {
      refined = model::RefineForward(w, p.out.node_features, t.refine_pairs, t.refine_items,
                                     &refine_tape);
    }
    const WindowLoss loss = ComputeWindowLoss(t, logits, p.out.goal_residuals, refined,
                                              result.counts, config.future_steps, options);
    values[i] = loss.values;
    model::RowMatrix d_features;
    if (t.refine_items > 0) {
      auto d = model::RefineBackward(w, p.out.node_features, t.refine_pairs, t.refine_items,
                                     refine_tape, loss.d_refined, partial[share]);
      if (!d.ok()) {
        p.status = d.status();
        return;
      }
      d_features = *std::move(d);
    }
    p.status = model::NetworkBackward(w, batch[i]->input, p.tape, loss.d_logits,
                                      loss.d_residuals, d_features, partial[share]);
    p.tape = {};  // This window's activations are no longer needed.
  });
  for (const WindowPass& p : passes) {
    if (!p.status.ok()) return p.status;
  }
  for (model::NetworkWeights& g : partial) AddGradients(g, grad);
  for (const LossValues& v : values) {
    result.loss.total += v.total;
    result.loss.cls += v.cls;
    result.loss.reg += v.reg;
    result.loss.refine += v.refine;
  }
  return result;
}

}  // namespace lanercnn::train
