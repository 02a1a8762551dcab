#!/usr/bin/env bash
# Faults at scale: the Faults.* HTTP tests with JOBS failing jobs (default 5000; CI runs 300).
# Prints RSS before/after and the wrong-answer count. Usage: scripts/faults.sh [JOBS]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh -DBWTHUMB_BUILD_BENCH=OFF >/dev/null
build_dir="${BWTHUMB_BUILD_DIR:-build}"
FAULT_JOBS="${1:-5000}" exec "$build_dir/bin/bwthumb_http_tests" --gtest_filter='Faults.*'
