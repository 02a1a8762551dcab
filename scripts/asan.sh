#!/usr/bin/env bash
# The unit and HTTP tests under AddressSanitizer + UndefinedBehaviorSanitizer (clang, build-asan,
# or $BWTHUMB_BUILD_DIR). CI phase 2 (.ci/run). Builds only the test binaries and the server.
# clang, with line tables only: g++ compiles the ASan+UBSan test sources 2.4x slower, and full
# debug info adds 25% (docs/reliability.md, section 2); reports keep file:line and inlined frames.
# LeakSanitizer checks the server at every clean exit (the tests that stop it with SIGTERM).
# Configured with BWTHUMB_FUZZ=ON (ASan+UBSan plus libFuzzer's coverage instrumentation, no other
# difference), so that CI's fuzz phase builds its targets in this same tree
# (BWTHUMB_FUZZ_BUILD_DIR=build-asan scripts/fuzz.sh) instead of compiling the engine a fourth time.
# BWTHUMB_TEST_SLOWDOWN scales the HTTP tests' deadlines and timeouts (tests/http/server_process.h).
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${BWTHUMB_BUILD_DIR:-build-asan}"
bash scripts/install-deps.sh
BWTHUMB_BUILD_DIR="$build_dir" BWTHUMB_TARGETS="bwthumb_unit_tests bwthumb-server bwthumb_http_tests" \
  bash scripts/build.sh -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -gline-tables-only -DNDEBUG" \
  -DBWTHUMB_FUZZ=ON -DBWTHUMB_BUILD_BENCH=OFF
cd "$build_dir"
ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}" \
UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}" \
BWTHUMB_TEST_SLOWDOWN="${BWTHUMB_TEST_SLOWDOWN:-4}" \
  ctest --output-on-failure -j"$(nproc)" -L 'unit|http' --timeout 900
