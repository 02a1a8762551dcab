#!/usr/bin/env bash
# docs/fill-contact-sheet.png: per corpus man-made model, input (B&W) | top-ranked fill pattern |
# crossed planes | Voronoi, each the B&W thumbnail at 256 px of what `bwthumb render` returns.
# Usage: scripts/fill-sheet.sh [OUT.png] (needs build/bin/bwthumb and bwthumb_benchtool).
set -euo pipefail
cd "$(dirname "$0")/.."
out_png="${1:-docs/fill-contact-sheet.png}"
corpus="${BWTHUMB_CORPUS:-../shared/corpus}/valid"
tmp="$(mktemp -d /tmp/bwthumb-fill-sheet.XXXXXX)"
trap 'rm -rf "$tmp"' EXIT
rows=()
for m in 2CylinderEngine SheenChair ToyCar TrafficLight CesiumMilkTruck LightsPunctualLamp; do
  f="$corpus/$m/glTF-Binary/$m.glb"
  [[ -f "$f" ]] || f="$corpus/$m/glTF/$m.gltf"
  build/bin/bwthumb render "$f" --size 256 -o "$tmp/$m-input.png" 2>/dev/null
  build/bin/bwthumb render "$f" --style fill --size 256 -o "$tmp/$m-auto.png" 2>/dev/null
  for p in crossed_planes voronoi; do
    build/bin/bwthumb render "$f" --style fill --pattern "$p" --size 256 -o "$tmp/$m-$p.png" 2>/dev/null
  done
  rows+=("$m|$tmp/$m-input.png|$tmp/$m-auto.png|$tmp/$m-crossed_planes.png|$tmp/$m-voronoi.png")
done
build/bin/bwthumb_benchtool montage "$out_png" 192 "${rows[@]}"
