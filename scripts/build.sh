#!/usr/bin/env bash
# Configures and builds bwthumb into build/ (or $BWTHUMB_BUILD_DIR). Extra args go to cmake.
# $BWTHUMB_TARGETS (space-separated) builds only those targets and what they depend on.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${BWTHUMB_BUILD_DIR:-build}"
werror=OFF
if [[ -n "${CI:-}" ]]; then werror=ON; fi
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBWTHUMB_WERROR="$werror" "$@" >/dev/null
targets=()
for t in ${BWTHUMB_TARGETS:-}; do targets+=(--target "$t"); done
cmake --build "$build_dir" -j"$(nproc)" "${targets[@]}"
