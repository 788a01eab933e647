#!/usr/bin/env bash
# The test command: installs every dependency (Debian 12), configures, builds with warnings as
# errors, and runs all tests through ctest. Idempotent; safe to run again and again.
#   scripts/test.sh              (BUILD=build JOBS=2 by default)
#   scripts/test.sh --sanitize   the same suite built with ASan + UBSan (BUILD=build-asan)
set -euo pipefail
cd "$(dirname "$0")/.."
SANITIZE=0
case "${1:-}" in
  "") ;;
  --sanitize) SANITIZE=1 ;;
  *) echo "usage: scripts/test.sh [--sanitize]" >&2; exit 2 ;;
esac
JOBS=${JOBS:-2}
scripts/install-deps.sh
if [ "$SANITIZE" -eq 0 ]; then
  BUILD=${BUILD:-build}
  # -O2 as RelWithDebInfo, with line tables only (-g1: file:line in every backtrace and perf
  # report, no variable info): 15 % less compile time on 2 cores (cli/parse_test.cc 31 -> 26 s).
  cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" \
    -DAVD_WERROR=ON -DAVD_BUILD_TESTS=ON
else
  BUILD=${BUILD:-build-asan}
  # GCC, as the normal build; AVD_SANITIZE adds -fsanitize=address,undefined everywhere.
  CC=gcc CXX=g++ cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DAVD_WERROR=ON \
    -DAVD_BUILD_TESTS=ON -DAVD_BUILD_BENCH=OFF -DAVD_SANITIZE=address,undefined
  # Stop at the first report of either sanitizer, with its stack; leaks fail the test too.
  # The CLI tests run the real (sanitized) tools as children, which inherit these.
  export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=1:check_initialization_order=1:strict_init_order=1:detect_stack_use_after_return=0}
  export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
  export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/scripts/lsan.supp:print_suppressions=0}
fi
ninja -C "$BUILD" -j"$JOBS"
cd "$BUILD"
if [ "$SANITIZE" -eq 0 ]; then
  # The Slurm test needs Slurm installed and daemons started: .ci/run runs it (ctest -L slurm).
  ctest --output-on-failure -j"$JOBS" -LE slurm
else
  # Python-only checks have nothing for the sanitizers to watch, nor have the kill tests (a
  # SIGKILLed tool reports nothing; what they check is the files left behind): the plain run
  # has both. The kill tests were a quarter of the sanitized suite's time (202 of 807 s).
  # The browser test drives Chromium over a report the plain run also checks.
  ctest --output-on-failure -j"$JOBS" -LE 'python-only|slurm|browser' -E '/kill_'
fi
