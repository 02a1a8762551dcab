#!/usr/bin/env bash
# The HTTP (server) tests under ThreadSanitizer (build-tsan). Not yet in CI: three tests still fail
# under TSan (see docs/reliability.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBWTHUMB_TSAN=ON -DBWTHUMB_BUILD_BENCH=OFF >/dev/null
cmake --build build-tsan -j"$(nproc)" --target bwthumb-server bwthumb_http_tests
cd build-tsan
TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/../tests/tsan.supp" \
  ctest --output-on-failure -j"$(nproc)" -L http --timeout 900
