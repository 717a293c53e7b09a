#!/usr/bin/env bash
# The engine's scaling report, from one run: engine_bench (BM_Engine at 1 to
# 128 actors, BM_PredictFromStore on one map vs every shared map,
# BM_EigenGemm at 8 000 rows) and, when it is built, twin_bench (the Eigen vs
# libtorch forward pass), 3 repetitions each; then the two charts
# docs/images/latency_vs_actors.svg and docs/images/latency_vs_map_size.svg
# and a markdown table of ratios on stdout.
#
# Usage: bench/perf_report.sh [BENCHMARK_FLAG...]
#   e.g. bench/perf_report.sh --benchmark_min_time=0.05   (a quick check; later
#   flags win, so --benchmark_repetitions=1 also works)
#   $LANERCNN_BUILD: the build folder (default build-train; twin_bench exists
#   only where it was configured with -DLANERCNN_BUILD_TRAINER=ON)
#   $LANERCNN_DATA: the data folder (default ../shared/data)
# Writes out/bench/engine.json and out/bench/twin.json. The ingest of every
# shared map takes about a minute. Keep numbers only from a quiet machine
# (pause the training job and builds first): busy runs are 4-10x off.
set -euo pipefail
cd "$(dirname "$0")/.."
build="${LANERCNN_BUILD:-build-train}"
engine="$build/bench/engine_bench"
twin="$build/bench/twin_bench"
if [[ ! -x $engine ]]; then
  echo "no $engine: build it first (ninja -C $build engine_bench)" >&2
  exit 1
fi
mkdir -p out/bench

read -r load _ < /proc/loadavg
if awk -v l="$load" -v n="$(nproc)" 'BEGIN { exit !(l > 0.5 * n) }'; then
  echo "warning: load average $load on $(nproc) cores: these timings are not comparable" >&2
fi

common=(--benchmark_repetitions=3 --benchmark_display_aggregates_only=true
        --benchmark_out_format=json)
"$engine" --benchmark_filter='^BM_(Engine/|PredictFromStore/|EigenGemm/rows:8000/)' \
  "${common[@]}" --benchmark_out=out/bench/engine.json "$@"

twin_args=()
if [[ -x $twin ]]; then
  "$twin" "${common[@]}" --benchmark_out=out/bench/twin.json "$@"
  twin_args=(--twin out/bench/twin.json)
else
  rm -f out/bench/twin.json
  echo "no $twin: the Eigen vs libtorch rows are left out" >&2
fi

echo
echo "## Ratios ($(date -u +%Y-%m-%dT%H:%MZ), $build)"
echo
python3 bench/scaling_plot.py out/bench/engine.json "${twin_args[@]}" --out-dir docs/images --table
