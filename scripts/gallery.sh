#!/usr/bin/env bash
# Renders the corpus gallery: build/gallery/index.html and build/gallery/montage.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
corpus="${BWTHUMB_CORPUS:-../shared/corpus}"
exec build/bin/bwthumb gallery "$corpus/valid" build/gallery "$@"
