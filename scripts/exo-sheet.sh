#!/usr/bin/env bash
# The exoskeleton style over the corpus (issue #16): docs/perf/exoskeleton-table.md (measures and
# per-stage times), docs/perf/exoskeleton-simplify.md (the glb's coarse mesh against meshoptimizer,
# §5.3), docs/exoskeleton-sheet.png (64 and 256 px) and docs/exoskeleton-sheet-1024.png.
# Needs build/bin/bwthumb_exotool (BWTHUMB_TARGETS=bwthumb_exotool bash scripts/build.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
corpus="${BWTHUMB_CORPUS:-../shared/corpus}/valid"
out="${1:-/tmp/exo-sheet}"
mkdir -p "$out"
build/bin/bwthumb_exotool --corpus "$corpus" --out "$out" --sizes 64,256,1024 --formats png,svg \
  --table docs/perf/exoskeleton-table.md --simplify docs/perf/exoskeleton-simplify.md --sheet docs/exoskeleton-sheet.png \
  --sheet-large docs/exoskeleton-sheet-1024.png
