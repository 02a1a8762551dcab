#!/usr/bin/env python3
"""Whole-process timing of two bwthumb CLI binaries on every corpus model, interleaved.

  python3 scripts/compare-binaries.py OLD_BWTHUMB NEW_BWTHUMB [--size 256] [--reps 3]
      [--corpus ../shared/corpus/valid]

For each model (the glTF-Binary variant, else glTF) runs `bwthumb render MODEL --size S` with both
binaries, alternating which goes first, and prints the median wall time of each, their ratio, and
the median ratio over the corpus. Python 3 standard library only.
"""
import argparse
import glob
import os
import statistics
import subprocess
import sys
import tempfile
import time


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--size", default="256")
    ap.add_argument("--reps", type=int, default=3)
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--corpus", default=os.environ.get(
        "BWTHUMB_CORPUS", os.path.join(here, "..", "..", "shared", "corpus", "valid")))
    a = ap.parse_args()
    if not os.path.isdir(a.corpus):
        sys.exit(f"compare-binaries: no corpus at {a.corpus}")
    models = []
    for d in sorted(os.listdir(a.corpus)):
        fs = sorted(glob.glob(os.path.join(a.corpus, d, "glTF-Binary", "*.glb"))) or \
            sorted(glob.glob(os.path.join(a.corpus, d, "glTF", "*.gltf")))
        if fs:
            models.append((d, fs[0]))
    out = os.path.join(tempfile.mkdtemp(prefix="bwthumb-compare-"), "out.png")
    rows = []
    for name, f in models:
        t = ([], [])  # old, new
        for rep in range(a.reps):
            for k in ((0, 1) if rep % 2 == 0 else (1, 0)):
                t0 = time.perf_counter()
                r = subprocess.run([(a.old, a.new)[k], "render", f, "-o", out, "--size", a.size],
                                   capture_output=True)
                if r.returncode == 0:
                    t[k].append(time.perf_counter() - t0)
        if t[0] and t[1]:
            o, n = statistics.median(t[0]) * 1e3, statistics.median(t[1]) * 1e3
            rows.append((name, o, n, o / n))
    print(f"| model | old ms | new ms | old ÷ new |\n|---|---|---|---|")
    for r in rows:
        print("| %s | %.1f | %.1f | %.2f |" % r)
    if rows:
        print("\nmedian %.2f× over %d models; sum %.0f → %.0f ms (size %s, %d reps)" % (
            statistics.median(r[3] for r in rows), len(rows), sum(r[1] for r in rows),
            sum(r[2] for r in rows), a.size, a.reps))


if __name__ == "__main__":
    main()
