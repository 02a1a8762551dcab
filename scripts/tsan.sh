#!/usr/bin/env bash
# The HTTP (server) tests, and the unit tests of the threads a job starts itself (row bands, the
# stage-3 helper, feature-line chunks, weld groups, render threads, the Prepared model's shape-analysis
# worker), under ThreadSanitizer (g++, build-tsan, or $BWTHUMB_BUILD_DIR). CI phase 3 (.ci/run).
# Builds only the server, the HTTP tests and bwthumb_thread_tests (the six unit sources that hold
# those tests, tests/CMakeLists.txt), with -g1 (line tables and inlined frames, the same reports as -g, 40% less compile time). tests/tsan.supp suppresses reports from
# inside uninstrumented third-party libraries only (each entry says why); halt_on_error makes the
# server exit 66 on the first report, which the tests see as a failure.
# BWTHUMB_TEST_SLOWDOWN scales the HTTP tests' deadlines and timeouts (tests/http/server_process.h).
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${BWTHUMB_BUILD_DIR:-build-tsan}"
bash scripts/install-deps.sh
BWTHUMB_BUILD_DIR="$build_dir" BWTHUMB_TARGETS="bwthumb-server bwthumb_http_tests bwthumb_thread_tests" \
  bash scripts/build.sh -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" -DBWTHUMB_TSAN=ON -DBWTHUMB_BUILD_BENCH=OFF
cd "$build_dir"
export TSAN_OPTIONS="${TSAN_OPTIONS:-halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/../tests/tsan.supp}"
threaded='PatchGraph.BandCount|Engine.SideBySide|FeatureLinesPipeline.ThreadCount|Model.ThreadCount|Render.ThreadCount|Render.CompactBvh|Prepared\.'
ctest --output-on-failure -j"$(nproc)" -L threads -R "$threaded" --timeout 900
BWTHUMB_TEST_SLOWDOWN="${BWTHUMB_TEST_SLOWDOWN:-8}" \
  ctest --output-on-failure -j"$(nproc)" -L http --timeout 900
