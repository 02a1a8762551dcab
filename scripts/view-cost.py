#!/usr/bin/env python3
"""The view=auto cost table of docs/perf/view.md from the ViewCost benchmarks.

    build/bin/bwthumb_bench --benchmark_filter=ViewCost --benchmark_min_time=0.01 \
        --benchmark_repetitions=3 --benchmark_format=json > build/view-cost.json
    python3 scripts/view-cost.py build/view-cost.json
"""
import json
import sys

rows = {}
for b in json.load(open(sys.argv[1]))["benchmarks"]:
    if b.get("aggregate_name") != "median":
        continue
    name = b["run_name"].split("/", 1)[1]
    rows[name] = b
print("| model | triangles | 256-px thumbnail, ms | view=auto, ms | ratio | view=auto&up=auto, ms | ratio |")
print("|---|---:|---:|---:|---:|---:|---:|")
view, both = [], []
for name, b in sorted(rows.items(), key=lambda kv: kv[1]["tris"]):
    view.append(b["view_pct"])
    both.append(b["view_up_pct"])
    print(f"| {name} | {int(b['tris'])} | {b['thumb_ms']:.1f} | {b['view_ms']:.2f} | {b['view_pct']:.1f}% "
          f"| {b['view_up_ms']:.2f} | {b['view_up_pct']:.1f}% |")
view.sort()
both.sort()
print()
print(f"{len(view)} models (medians of 3 repetitions): view=auto median {view[len(view) // 2]:.1f}%, "
      f"largest {view[-1]:.1f}%; view=auto&up=auto median {both[len(both) // 2]:.1f}%, largest {both[-1]:.1f}%.")
