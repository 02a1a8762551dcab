#!/usr/bin/env bash
# Overload: 4 x workers clients for SECONDS (default 60) against a release build of the server.
# Reports responses by status, p50/p99 of the 200s, and idle/peak/after RSS (tests/load/overload.py).
# Usage: scripts/overload.sh [SECONDS] [WORKERS] [-- extra server flags]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
workers="${2:-2}"
shift $(( $# >= 2 ? 2 : $# )) || true
[[ "${1:-}" == "--" ]] && shift
bash scripts/install-deps.sh
bash scripts/build.sh -DBWTHUMB_BUILD_BENCH=OFF >/dev/null
build_dir="${BWTHUMB_BUILD_DIR:-build}"
mkdir -p "$build_dir/load"
exec python3 tests/load/overload.py --server "$build_dir/bin/bwthumb-server" --workers "$workers" \
  --seconds "$seconds" --json "$build_dir/load/overload.json" "$@"
