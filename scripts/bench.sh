#!/usr/bin/env bash
# The performance benchmark: builds Release into build-release/ (or $BWTHUMB_BENCH_BUILD_DIR), runs
# the Google Benchmark stage suites and the end-to-end tables (corpus stages, Embree floor, f3d
# peer, bytes and SVG anchors, resolution agreement, service under load, growth plot), and writes
# build/bench/*.md, build/bench/growth.png and build/bench/results.json.
#
#   bash scripts/bench.sh            # everything (13 min on 2 cores on 2026-12-14; up to ~30 when loaded)
#   bash scripts/bench.sh --quick    # a few models, shorter load runs, smaller growth sweep
#   bash scripts/bench.sh --no-stages  # skip the Google Benchmark suites
#   bash scripts/bench.sh --quality    # only the picture-quality table (scripts/quality.py, ~30 s)
#   other options go to scripts/bench.py, e.g. --reps 2 or --agreement-from build/bench/results.json
# Peers and tools that are not installed (f3d, Xvfb, wrk, gnuplot) are skipped with a message;
# `bash scripts/install-deps.sh --extras` installs them.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${BWTHUMB_BENCH_BUILD_DIR:-build-release}"
out_dir="${BWTHUMB_BENCH_OUT:-build/bench}"
quick=() stages=1 quality_only=0 extra=()
for a in "$@"; do
  case "$a" in
    --quick) quick=(--quick) ;;
    --no-stages) stages=0 ;;
    --quality) quality_only=1 ;;
    *) extra+=("$a") ;;  # passed to scripts/bench.py (--reps N, --only LIST, --agreement-from FILE)
  esac
done
bash scripts/install-deps.sh
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DBWTHUMB_BUILD_TESTS=ON >/dev/null
if ((quality_only)); then cmake --build "$build_dir" -j2 --target bwthumb_benchtool
else cmake --build "$build_dir" -j2 --target bwthumb bwthumb-server bwthumb_bench bwthumb_benchtool; fi
mkdir -p "$out_dir"
# Picture quality per model and size (docs/perf/quality.md), with a contact sheet beside a shaded
# render; the performance tables below do not depend on it.
python3 scripts/quality.py --bin "$build_dir/bin" --out "$out_dir/quality" --sheet sheet | tee "$out_dir/quality.md"
if ((quality_only)); then exit 0; fi
if ((stages)); then
  filter='.*'
  if ((${#quick[@]})); then filter='Load/2/20|WeldComponents/20|DistanceTransform/800|EndToEnd/.*/8|EncodePng/256|RenderBuildOnly'; fi
  "$build_dir/bin/bwthumb_bench" --benchmark_filter="$filter" --benchmark_min_time=0.2 \
    --benchmark_repetitions=3 --benchmark_report_aggregates_only=true \
    --benchmark_out="$out_dir/stages.json" --benchmark_out_format=json | tee "$out_dir/stages.txt"
fi
python3 scripts/bench.py --bin "$build_dir/bin" --out "$out_dir" ${quick[@]+"${quick[@]}"} ${extra[@]+"${extra[@]}"} | tee "$out_dir/report.md"
