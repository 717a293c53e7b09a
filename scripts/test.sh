#!/usr/bin/env bash
# The test command: installs dependencies, builds, and runs every GoogleTest
# suite through ctest. Real-data tests read $LANERCNN_DATA (default
# ../shared/data) and skip with a message when it is absent.
#
# Usage: scripts/test.sh [--sanitize] [--no-install]
#   --sanitize  also build build-asan/ with ASan+UBSan and run the suite there
set -euo pipefail
cd "$(dirname "$0")/.."
sanitize=0
install=1
for arg in "$@"; do
  case "$arg" in
    --sanitize) sanitize=1 ;;
    --no-install) install=0 ;;
    *) echo "unknown option $arg" >&2; exit 2 ;;
  esac
done
if [[ $install == 1 ]]; then scripts/install-deps.sh; fi
jobs="$(nproc)"

scripts/build.sh build
ctest --test-dir build --output-on-failure -j "$jobs" --timeout 600

if [[ $sanitize == 1 ]]; then
  # Sanitizer runs skip ISA tuning and optimise lightly so reports stay readable.
  scripts/build.sh build-asan -DLANERCNN_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug \
    -DLANERCNN_BUILD_BENCHMARKS=OFF
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure -j "$jobs" --timeout 1200
fi
