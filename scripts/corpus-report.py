#!/usr/bin/env python3
"""Per-model figures over the corpus: triangles, components, patches, solver, per-stage times.

Runs `bwthumb render --format json` on one variant of every model (the same pick as the gallery)
and prints a Markdown table. Usage: scripts/corpus-report.py [--size 256] [--resolution 1600]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PREFERENCE = ["glTF-Binary", "glTF", "glTF-Embedded", "glTF-Draco", "glTF-Quantized"]


def pick_models(valid):
    best = {}
    for dirpath, _, files in os.walk(valid):
        for f in files:
            if not f.endswith((".gltf", ".glb")):
                continue
            variant = os.path.basename(dirpath)
            model = os.path.basename(os.path.dirname(dirpath))
            rank = PREFERENCE.index(variant) if variant in PREFERENCE else len(PREFERENCE)
            if model not in best or rank < best[model][0]:
                best[model] = (rank, os.path.join(dirpath, f))
    return [(m, best[m][1]) for m in sorted(best)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--resolution", type=int, default=0, help="analysis long side (0: default policy)")
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "bin", "bwthumb"))
    ap.add_argument("--corpus", default=os.environ.get("BWTHUMB_CORPUS", os.path.join(ROOT, "..", "shared", "corpus")))
    args = ap.parse_args()
    stages = ["load", "weld", "congruence", "sharp_edges", "render", "patches", "optimise", "realise"]
    print(f"size {args.size} px, analysis {'default' if not args.resolution else args.resolution} px; times in ms\n")
    print("| model | triangles | components | classes | patches | boundaries | solver | halos | lines | "
          + " | ".join(stages) + " | total |")
    print("|" + "---|" * (10 + len(stages)))
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in pick_models(os.path.join(args.corpus, "valid")):
            out = os.path.join(tmp, "o.json")
            cmd = [args.bin, "render", path, "-o", out, "--size", str(args.size)]
            if args.resolution:
                cmd += ["--resolution", str(args.resolution)]
            r = subprocess.run(cmd, capture_output=True, text=True)
            if r.returncode != 0:
                print(f"| {name} | failed: {r.stderr.strip()} |")
                continue
            j = json.load(open(out))
            a, t = j["analysis"], j["timings_ms"]
            times = [t.get(s, 0.0) for s in stages]
            print(f"| {name} | {a['triangles_in_scene']} | {a['components']} | {a['congruence_classes']} | "
                  f"{a['patches']} | {a['boundaries']} | {j['solver']['name']} | {j['output']['halos_drawn']} | "
                  f"{j['output']['feature_lines_drawn']} | " + " | ".join(f"{x:.1f}" for x in times)
                  + f" | {sum(times):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
