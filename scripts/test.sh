#!/usr/bin/env bash
# The test command: installs dependencies, builds, and runs every GoogleTest
# suite through ctest, then the Python client's pytest suite. Real-data tests
# read $LANERCNN_DATA (default ../shared/data) and skip with a message when it
# is absent.
#
# Usage: scripts/test.sh [--sanitize] [--tsan] [--no-install]
#   --sanitize  also build build-asan/ (clang, ASan+UBSan, scripts/build-sanitized.sh)
#               and run the suite there
#   --tsan      also build build-tsan/ with ThreadSanitizer and run the concurrency
#               suites there: the server's unit tests and the engine's
#               concurrent-call test
set -euo pipefail
cd "$(dirname "$0")/.."
sanitize=0
tsan=0
install=1
for arg in "$@"; do
  case "$arg" in
    --sanitize) sanitize=1 ;;
    --tsan) tsan=1 ;;
    --no-install) install=0 ;;
    *) echo "unknown option $arg" >&2; exit 2 ;;
  esac
done
if [[ $install == 1 ]]; then
  if [[ $sanitize == 1 ]]; then scripts/install-deps.sh --fuzz; else scripts/install-deps.sh; fi
fi
jobs="$(nproc)"

scripts/build.sh build
ctest --test-dir build --output-on-failure -j "$jobs" --timeout 600

# The Python client (client/python, docs/python.md): installed into a venv that sees Debian's
# python3-* packages, then its pytest suite against build/'s lanercnn-server.
py_venv="${LANERCNN_PY_VENV:-build/python-venv}"
"${LANERCNN_PYTHON:-/usr/bin/python3}" -m venv --system-site-packages --clear "$py_venv"
"$py_venv/bin/pip" install --quiet --no-build-isolation --no-deps ./client/python
LANERCNN_BUILD_DIR="$PWD/build" "$py_venv/bin/python" -m pytest -q client/python/tests

if [[ $sanitize == 1 ]]; then
  scripts/build-sanitized.sh
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure -j "$jobs" --timeout 1200
fi

if [[ $tsan == 1 ]]; then
  cmake -S . -B build-tsan -G Ninja -DLANERCNN_TSAN=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DLANERCNN_BUILD_BENCHMARKS=OFF >/dev/null
  # The server's suites and the engine's concurrent-call test: our threads
  # (worker pools, region cache, map catalog, model registry, stats, engine).
  # The end-to-end suites are left out: Debian's gRPC is not built with TSan,
  # so every hand-off through its completion queues reads as a race.
  ninja -C build-tsan server_tests model_engine_tsan_tests
  # libgomp is not instrumented, so OpenMP teams would be reported as races;
  # one OpenMP thread per call keeps the engine's own loops on the calling
  # thread while every other thread is checked.
  export OMP_NUM_THREADS=1
  export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/tests/tsan.supp"
  ctest --test-dir build-tsan --output-on-failure -j "$jobs" --timeout 1200 -L '^server$'
  ctest --test-dir build-tsan --output-on-failure --timeout 1200 -L '^model_tsan$' -R '^EngineTest\.'
fi
