#!/usr/bin/env bash
# Configures and builds bwthumb into build/ (or $BWTHUMB_BUILD_DIR). Extra args go to cmake.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${BWTHUMB_BUILD_DIR:-build}"
werror=OFF
if [[ -n "${CI:-}" ]]; then werror=ON; fi
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBWTHUMB_WERROR="$werror" "$@" >/dev/null
cmake --build "$build_dir" -j"$(nproc)"
