#!/usr/bin/env bash
# Scale-out test (about 70 s, loopback only): installs what is missing, builds bwthumb-server, then
# runs tests/deploy/scale_out.sh -- three instances behind nginx under load while one is killed
# and one drains. Not part of CTest (too long). Extra environment: see tests/deploy/scale_out.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
build_dir="${BWTHUMB_BUILD_DIR:-build}"
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build_dir" --target bwthumb-server -j"$(nproc)"
exec bash tests/deploy/scale_out.sh "$build_dir"
