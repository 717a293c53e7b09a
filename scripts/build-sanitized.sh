#!/usr/bin/env bash
# Configures and builds build-asan/: clang with AddressSanitizer and
# UndefinedBehaviorSanitizer, libFuzzer coverage in every library, the test
# suites and the fuzz targets in one tree. scripts/test.sh --sanitize runs the
# suites from it and scripts/fuzz.sh the fuzzers, so the libraries are built
# once for both. Debug keeps assertions (Eigen's bounds checks among them)
# on; -O1 rather than -O0: on the 2-core VM it compiles in 24 min against 14,
# but the suites then take 3.5 min, against more than 15 at -O0.
# Usage: scripts/build-sanitized.sh [ninja targets...]
set -euo pipefail
cd "$(dirname "$0")/.."
CC=clang CXX=clang++ cmake -S . -B build-asan -G Ninja \
  -DLANERCNN_SANITIZE=ON -DLANERCNN_BUILD_FUZZERS=ON -DLANERCNN_BUILD_BENCHMARKS=OFF \
  -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-O1 -g" >/dev/null
ninja -C build-asan "$@"
