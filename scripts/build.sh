#!/usr/bin/env bash
# Configures and builds bwthumb into build/ (or $BWTHUMB_BUILD_DIR). Extra args go to cmake.
# $BWTHUMB_TARGETS (space-separated) builds only those targets and what they depend on.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${BWTHUMB_BUILD_DIR:-build}"
werror=OFF
if [[ -n "${CI:-}" ]]; then werror=ON; fi
# ccache when the machine has it (not required; CI builds without): worktrees of one clone share
# hits because paths are rewritten relative to the source tree.
launcher=()
if command -v ccache >/dev/null 2>&1; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
fi
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBWTHUMB_WERROR="$werror" \
  "${launcher[@]}" "$@" >/dev/null
targets=()
for t in ${BWTHUMB_TARGETS:-}; do targets+=(--target "$t"); done
cmake --build "$build_dir" -j"$(nproc)" "${targets[@]}"
