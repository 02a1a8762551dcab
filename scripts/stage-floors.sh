#!/usr/bin/env bash
# Every 3D stage of every corpus model against its own floor (docs/perf/floor.md, "Per-stage
# floors"): one Markdown table, stage ÷ floor per stage and the worst stage per model named.
# Builds bwthumb_benchtool into build/ (or $BWTHUMB_BUILD_DIR) unless --no-build.
#
#   bash scripts/stage-floors.sh [--size 256] [--threads 2] [--reps 5] [--min-triangles N] [--cpu] [--no-build]
set -euo pipefail
cd "$(dirname "$0")/.."
size=256 threads=2 reps=5 build=1 min_tris=0 cpu=()
while (($#)); do
  case "$1" in
    --size) size="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --reps) reps="$2"; shift 2 ;;
    --min-triangles) min_tris="$2"; shift 2 ;;
    --no-build) build=0; shift ;;
    --cpu) cpu=(--cpu); shift ;;  # process CPU time (use with --threads 1 on a loaded machine)
    *) echo "stage-floors: unknown option $1" >&2; exit 2 ;;
  esac
done
corpus="${BWTHUMB_CORPUS:-$PWD/../shared/corpus}/valid"
[[ -d "$corpus" ]] || { echo "stage-floors: no corpus at $corpus (set BWTHUMB_CORPUS)" >&2; exit 2; }
build_dir="${BWTHUMB_BUILD_DIR:-build}"
((build)) && BWTHUMB_TARGETS=bwthumb_benchtool bash scripts/build.sh >/dev/null
# One file per model: .glb, else .gltf, else the Draco variant (Buggy and GearboxAssy have no other).
models=()
for d in "$corpus"/*/; do
  for sub in glTF-Binary glTF glTF-Draco; do
    [[ -d "$d$sub" ]] || continue
    f=$(find "$d$sub" -maxdepth 1 \( -name "*.glb" -o -name "*.gltf" \) | sort | head -1)
    if [[ -n "$f" ]]; then models+=("$f"); break; fi
  done
done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores; size $size px, $threads threads, median of $reps; ${cpu[*]:-wall time}"
"$build_dir/bin/bwthumb_benchtool" stages ${cpu[@]+"${cpu[@]}"} "$size" "$threads" "$reps" "${models[@]}" |
  awk -F'|' -v min="$min_tris" 'NR <= 2 || $3 + 0 >= min'
