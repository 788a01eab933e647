#!/usr/bin/env bash
# The test command: installs every dependency (Debian 12), configures, builds with warnings as
# errors, and runs all tests through ctest. Idempotent; safe to run again and again.
#   scripts/test.sh            (BUILD=build JOBS=2 by default)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
JOBS=${JOBS:-2}
scripts/install-deps.sh
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DAVD_WERROR=ON -DAVD_BUILD_TESTS=ON
ninja -C "$BUILD" -j"$JOBS"
cd "$BUILD"
ctest --output-on-failure -j"$JOBS"
