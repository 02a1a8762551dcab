#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Picture-quality benchmark of the thumbnails (issue #12; definitions in docs/perf/quality.md).

Runs `bwthumb_benchtool quality` over the corpus, prints a table per model and size plus
corpus-wide figures, and optionally
  --check FILE    fails (exit 1) when a corpus-wide figure is worse than in FILE (the committed
                  docs/perf/quality.json); exit 77 (skipped) when the corpus is absent;
  --save FILE     writes the corpus-wide figures and the rows as JSON (to commit as the baseline);
  --sheet NAME    writes OUT/NAME.png, a contact sheet: shaded render, then each size; with
                  --before DIR also the PNGs of an earlier run (OUT of that run) beside them.
"""
import argparse
import json
import os
import subprocess
import sys


def run(args):
    cmd = [os.path.join(args.bin, "bwthumb_benchtool"), "quality", args.corpus, "--sizes", args.sizes,
           "--out", os.path.join(args.out, "img")]
    if args.only:
        cmd += ["--only", args.only]
    if args.paper:
        cmd += ["--paper"]
    cmd += args.param
    rows = []
    proc = subprocess.run(cmd, check=True, stdout=subprocess.PIPE, text=True)
    for line in proc.stdout.splitlines():
        rows.append(json.loads(line))
    return rows


def summary(rows):
    """Corpus-wide figures per size."""
    out = {}
    for size in sorted({r["size"] for r in rows}):
        rs = [r for r in rows if r["size"] == size and "error" not in r]
        large = sum(r["large"] for r in rs)
        nd = sum(r["not_distinct"] for r in rs)
        classes = sum(r["classes"] for r in rs)
        out[str(size)] = {
            "models": len(rs),
            "large": large,
            "not_distinct": nd,
            "not_distinct_share": nd / large if large else 0.0,
            "outline_min": min(r["outline"] for r in rs),
            "outline_mean": sum(r["outline"] for r in rs) / len(rs),
            "outline_below_095": sum(r["outline"] < 0.95 for r in rs),
            "classes": classes,
            "consistent_label": sum(r["consistent_label"] for r in rs),
            "consistent_pixels": sum(r["consistent_pixels"] for r in rs),
            "clarity_max": max(r["clarity"] for r in rs),
            "clarity_mean": sum(r["clarity"] for r in rs) / len(rs),
            "bytes": sum(r["bytes"] for r in rs),
            "halos": sum(r["halos"] for r in rs),
            "lines": sum(r["lines"] for r in rs),
            "ms": sum(r["ms"] for r in rs),
        }
    return out


def table(rows, summ):
    lines = ["| model | size | outline | not distinct / large | consistent label / pixels / classes | clarity | bytes | halos | lines |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["model"], r["size"])):
        if "error" in r:
            lines.append(f"| {r['model']} | {r['size']} | error: {r['error']} | | | | | | |")
            continue
        lines.append(f"| {r['model']} | {r['size']} | {r['outline']:.3f} | {r['not_distinct']} / {r['large']} | "
                     f"{r['consistent_label']} / {r['consistent_pixels']} / {r['classes']} | {100 * r['clarity']:.1f}% | "
                     f"{r['bytes']} | {r['halos']} | {r['lines']} |")
    lines += ["", "| size | not distinct | outline min / mean / models < 0.95 | consistent label / pixels of classes | clarity max / mean | bytes | halos | lines | engine ms |",
              "|---|---|---|---|---|---|---|---|---|"]
    for size, s in summ.items():
        lines.append(f"| {size} | {s['not_distinct']} / {s['large']} ({100 * s['not_distinct_share']:.1f}%) | "
                     f"{s['outline_min']:.3f} / {s['outline_mean']:.3f} / {s['outline_below_095']} | "
                     f"{s['consistent_label']} / {s['consistent_pixels']} of {s['classes']} | "
                     f"{100 * s['clarity_max']:.1f}% / {100 * s['clarity_mean']:.2f}% | {s['bytes']} | {s['halos']} | "
                     f"{s['lines']} | {s['ms']:.0f} |")
    return "\n".join(lines) + "\n"


def check(summ, baseline):
    """Corpus-wide figures must not get worse than the committed ones (small slack for rounding)."""
    bad = []
    for size, b in baseline["summary"].items():
        s = summ.get(size)
        if s is None:
            continue
        if s["not_distinct"] > b["not_distinct"]:
            bad.append(f"{size} px: not distinct {s['not_distinct']} > {b['not_distinct']}")
        if s["outline_min"] < b["outline_min"] - 0.005:
            bad.append(f"{size} px: outline min {s['outline_min']:.4f} < {b['outline_min']:.4f}")
        if s["outline_mean"] < b["outline_mean"] - 0.002:
            bad.append(f"{size} px: outline mean {s['outline_mean']:.4f} < {b['outline_mean']:.4f}")
        if s["classes"] - s["consistent_pixels"] > b["classes"] - b["consistent_pixels"]:
            bad.append(f"{size} px: inconsistent classes (pixels) {s['classes'] - s['consistent_pixels']} > "
                       f"{b['classes'] - b['consistent_pixels']}")
        if s["clarity_max"] > b["clarity_max"] + 0.002:
            bad.append(f"{size} px: clarity residue max {s['clarity_max']:.4f} > {b['clarity_max']:.4f}")
    return bad


def sheet(args, rows, name):
    models = sorted({r["model"] for r in rows})
    sizes = args.sizes.split(",")
    img = os.path.join(args.out, "img")
    specs = []
    for m in models:
        cells = [os.path.join(img, f"{m}-shaded.png")]
        for s in sizes:
            if args.before:
                cells.append(os.path.join(args.before, "img", f"{m}-{s}.png"))
            cells.append(os.path.join(img, f"{m}-{s}.png"))
        specs.append("|".join([m] + cells))
    path = os.path.join(args.out, name + ".png")
    subprocess.run([os.path.join(args.bin, "bwthumb_benchtool"), "montage", path, str(args.cell)] + specs, check=True)
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap.add_argument("--bin", default=os.path.join(root, "build", "bin"))
    ap.add_argument("--corpus", default=os.path.join(os.environ.get("BWTHUMB_CORPUS", os.path.join(root, "..", "shared", "corpus")), "valid"))
    ap.add_argument("--sizes", default="64,128,256,1024")
    ap.add_argument("--only", default="")
    ap.add_argument("--out", default=os.path.join(root, "build", "bench", "quality"))
    ap.add_argument("--check")
    ap.add_argument("--save")
    ap.add_argument("--sheet")
    ap.add_argument("--before")
    ap.add_argument("--cell", type=int, default=192)
    ap.add_argument("--paper", action="store_true", help="the paper's path (min_feature 5, no size policy)")
    ap.add_argument("param", nargs="*", help="request parameters key=value (e.g. scale=0)")
    args = ap.parse_args()
    if not os.path.isdir(args.corpus):
        print(f"quality: corpus {args.corpus} absent, skipped")
        return 77
    os.makedirs(args.out, exist_ok=True)
    rows = run(args)
    summ = summary(rows)
    text = table(rows, summ)
    with open(os.path.join(args.out, "quality.md"), "w") as f:
        f.write(text)
    with open(os.path.join(args.out, "quality.json"), "w") as f:
        json.dump({"summary": summ, "rows": rows}, f, indent=1)
    print(text)
    if args.save:
        with open(args.save, "w") as f:
            json.dump({"summary": summ, "rows": rows}, f, indent=1)
            f.write("\n")
    if args.sheet:
        print("contact sheet:", sheet(args, rows, args.sheet))
    if args.check:
        with open(args.check) as f:
            baseline = json.load(f)
        bad = check(summ, baseline)
        for b in bad:
            print("WORSE:", b)
        if bad:
            return 1
        print("quality: no corpus-wide figure worse than", args.check)
    return 0


if __name__ == "__main__":
    sys.exit(main())
