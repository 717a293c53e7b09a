#include "lanercnn/train/native_step.h"

#include <malloc.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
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

// Runs `work(i)` for every i in `order` on min(threads, n) std::threads (the
// caller's thread is one), each with single-threaded kernels; a free worker
// takes the next index of `order`. What work(i) writes must depend on i only,
// so the result does not depend on which worker ran it.
template <typename Work>
void ForEachWindow(std::span<const size_t> order, int threads, Work work) {
  const size_t workers_wanted = std::max<size_t>(1, std::min<size_t>(threads, order.size()));
  std::atomic<size_t> next{0};
  auto run = [&] {
    omp_set_num_threads(1);
    for (size_t k; (k = next.fetch_add(1)) < order.size();) work(order[k]);
  };
  std::vector<std::thread> workers;
  for (size_t s = 1; s < workers_wanted; ++s) workers.emplace_back(run);
  const int caller_threads = omp_get_max_threads();
  run();
  omp_set_num_threads(caller_threads);
  for (std::thread& t : workers) t.join();
}

// The windows by decreasing cost (RoI nodes, then index): handing out the
// largest first keeps the workers' loads even (longest-processing-time first).
std::vector<size_t> LargestFirst(std::span<const TrainingSample* const> batch) {
  std::vector<size_t> order(batch.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return batch[a]->input.num_nodes() > batch[b]->input.num_nodes();
  });
  return order;
}

}  // namespace

void KeepFreedMemoryInHeap() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's largest: blocks below it come from the heap.
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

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
  const std::vector<size_t> order = LargestFirst(batch);

  // Forward, keeping each window's tape.
  ForEachWindow(order, threads, [&](size_t i) {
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

  // Loss, refinement and backward, window by window, each into its own
  // gradient holder; the holders are summed in window order, so the sum does
  // not depend on the thread count or on which worker ran which window. A
  // holder is small next to a window's tape (one copy of the weights).
  std::vector<model::NetworkWeights> partial(n);
  std::vector<LossValues> values(n);
  ForEachWindow(order, threads, [&](size_t i) {
    WindowPass& p = passes[i];
    partial[i] = model::ZerosLike(w);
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
                                     refine_tape, loss.d_refined, partial[i]);
      if (!d.ok()) {
        p.status = d.status();
        return;
      }
      d_features = *std::move(d);
    }
    p.status = model::NetworkBackward(w, batch[i]->input, p.tape, loss.d_logits,
                                      loss.d_residuals, d_features, partial[i]);
    p.tape = {};  // This window's activations are no longer needed.
  });
  for (const WindowPass& p : passes) {
    if (!p.status.ok()) return p.status;
  }
  for (model::NetworkWeights& g : partial) AddGradients(g, grad);  // Window order.
  for (const LossValues& v : values) {
    result.loss.total += v.total;
    result.loss.cls += v.cls;
    result.loss.reg += v.reg;
    result.loss.refine += v.refine;
  }
  return result;
}

}  // namespace lanercnn::train
