#!/usr/bin/env bash
# Scale-out tests (loopback only): installs what is missing, builds bwthumb-server, then runs
# tests/deploy/scale_out.sh twice -- three instances behind nginx under load while one is killed
# and one drains (~70 s), then the Redis-backed setup: the cache hit ratio of three instances
# sharing a redis-server against one instance, and with redis-server killed (~40 s). Not part of
# CTest (too long). SCALE_OUT_MODE=failures|shared|overload runs only that one. Extra environment:
# see tests/deploy/scale_out.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
if ! command -v redis-server >/dev/null 2>&1; then bash scripts/install-deps.sh --tests; fi
build_dir="${BWTHUMB_BUILD_DIR:-build}"
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build_dir" --target bwthumb-server -j"$(nproc)"
if [[ -n ${SCALE_OUT_MODE:-} ]]; then exec bash tests/deploy/scale_out.sh "$build_dir"; fi
rc=0
SCALE_OUT_MODE=failures bash tests/deploy/scale_out.sh "$build_dir" || rc=1
SCALE_OUT_MODE=shared bash tests/deploy/scale_out.sh "$build_dir" || rc=1
exit $rc
