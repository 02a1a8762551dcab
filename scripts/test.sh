#!/usr/bin/env bash
# Quick start 2: install what is missing, build, and run the whole test suite (CTest).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh --tests
bash scripts/build.sh
cd "${BWTHUMB_BUILD_DIR:-build}"
ctest --output-on-failure -j"$(nproc)" --timeout 600
