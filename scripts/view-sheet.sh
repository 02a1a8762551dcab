#!/usr/bin/env bash
# Contact sheet of the corpus for view=auto / up=auto (docs/perf/view.md, D-camera-9): per model the
# 128-px 1-bit thumbnail with the fixed default view, with view=auto, and with view=auto&up=auto,
# two models per row. The chosen views go to OUT/views.tsv.
#   scripts/view-sheet.sh [CORPUS] [OUT]   (defaults: ../shared/corpus, build/view-sheet)
set -euo pipefail
cd "$(dirname "$0")/.."
corpus="${1:-../shared/corpus}"
out="${2:-build/view-sheet}"
bin="${BWTHUMB_BIN:-build/bin}"
size="${SIZE:-128}"
mkdir -p "$out"
: > "$out/views.tsv"
# One variant per model, in pickModelVariants' order of preference.
mapfile -t models < <(python3 - "$corpus/valid" <<'PY'
import os, sys
root = sys.argv[1]
prefs = ["glTF-Binary", "glTF", "glTF-Embedded", "glTF-Draco", "glTF-Quantized"]
for name in sorted(os.listdir(root)):
    d = os.path.join(root, name)
    if not os.path.isdir(d): continue
    variants = sorted(v for v in os.listdir(d) if os.path.isdir(os.path.join(d, v)))
    for v in [p for p in prefs if p in variants] + [v for v in variants if v not in prefs]:
        files = sorted(f for f in os.listdir(os.path.join(d, v)) if f.endswith((".glb", ".gltf")))
        if files:
            print(os.path.join(d, v, files[0])); break
PY
)
cells=()
for m in "${models[@]}"; do
  name=$(basename "$(dirname "$(dirname "$m")")")
  safe=${name//[^A-Za-z0-9]/_}
  row="$name"
  for mode in fixed auto autoup; do
    opts=(--size "$size")
    case $mode in
      auto) opts+=(--view auto) ;;
      autoup) opts+=(--view auto --up auto) ;;
    esac
    png="$out/$safe-$mode.png"
    if view=$("$bin/bwthumb" render "$m" -o "$png" "${opts[@]}" 2>&1 >/dev/null | grep 'bwthumb: view:' | sed 's/.*: //'); then :; fi
    [[ -f "$png" ]] || png=""
    printf '%s\t%s\t%s\n' "$name" "$mode" "${view:-fixed}" >> "$out/views.tsv"
    row+="|$png"
  done
  cells+=("$row")
done
rows=()
for ((i = 0; i < ${#cells[@]}; i += 2)); do
  a=${cells[i]}
  if ((i + 1 < ${#cells[@]})); then
    b=${cells[i + 1]}
    rows+=("${a%%|*} / ${b%%|*}|${a#*|}|${b#*|}")
  else
    rows+=("$a")
  fi
done
"$bin/bwthumb_benchtool" montage "$out/sheet.png" "$size" "${rows[@]}"
echo "$out/sheet.png ($(( ${#cells[@]} )) models; columns: fixed | view=auto | view=auto&up=auto)"
