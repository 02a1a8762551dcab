#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""End-to-end performance tables for bwthumb (run through scripts/bench.sh).

Everything is measured in one run, interleaved (bwthumb, floor, peer for one model, then the next),
repeated and reduced to medians, with the load average recorded, so that the ratios are same-run
comparisons on a shared machine. Writes build/bench/*.md, build/bench/growth.png and
build/bench/results.json. Python 3 standard library plus the bwthumb binaries only.
"""
import argparse
import json
import os
import re
import shutil
import signal
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import time
import math

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIZES = (64, 256, 1024)
QUICK_MODELS = ("Box", "Duck", "ToyCar", "2CylinderEngine", "GearboxAssy")
AGREE_SIZES = (64, 128, 256, 512, 1024)
AGREE_RES = (256, 320, 400, 512, 640, 800, 1024, 1200, 1600)


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def loadavg():
    return os.getloadavg()[0]


LAST_CPU = [0.0]  # CPU seconds (user + system, all threads) of the last run()


def run(cmd, env=None, timeout=600):
    """Runs a whole process; returns (wall_s, peak_rss_kb, rc, stderr); its CPU time in LAST_CPU."""
    # Peak RSS through /usr/bin/time: the child of a fork from Python starts as a copy of this
    # process, so wait4's ru_maxrss would report Python's own size for small children.
    timer = ["/usr/bin/time", "-f", "BWTHUMB_RSS_KB %M"] if os.path.exists("/usr/bin/time") else []
    t0 = time.perf_counter()
    p = subprocess.Popen(timer + cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    try:
        err = p.stderr.read()
    finally:
        p.stderr.close()
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    LAST_CPU[0] = ru.ru_utime + ru.ru_stime
    p.returncode = os.waitstatus_to_exitcode(status)
    text = err.decode("utf-8", "replace")
    rss = ru.ru_maxrss
    m = re.search(r"BWTHUMB_RSS_KB (\d+)", text)
    if m:
        rss = int(m.group(1))
        text = text[:m.start()]
        if "Command exited with non-zero status" in text:
            text = text[:text.rfind("Command exited with non-zero status")]
    return wall, rss, p.returncode, text


def out_of(cmd, timeout=600):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def med(v):
    v = [x for x in v if x is not None]
    return statistics.median(v) if v else None


def fmt(x, nd=1):
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def md_table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(fmt(c) if not isinstance(c, str) else c for c in r) + " |" for r in rows]
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------------------------------------
# corpus

def corpus_models(corpus, quick):
    models = []
    valid = os.path.join(corpus, "valid")
    for name in sorted(os.listdir(valid)):
        if quick and name not in QUICK_MODELS:
            continue
        d = os.path.join(valid, name)
        pick = None
        for sub, ext in (("glTF-Binary", ".glb"), ("glTF", ".gltf")):
            sd = os.path.join(d, sub)
            if os.path.isdir(sd):
                files = sorted(f for f in os.listdir(sd) if f.endswith(ext))
                if files:
                    pick = os.path.join(sd, files[0])
                    break
        if pick:
            models.append((name, pick))
    return models


def policy_res(size):
    """The default analysis long side bwthumb picks for a square output (parsed from --timings)."""
    return None


class Bw:
    def __init__(self, bindir):
        self.cli = os.path.join(bindir, "bwthumb")
        self.tool = os.path.join(bindir, "bwthumb_benchtool")
        self.server = os.path.join(bindir, "bwthumb-server")

    def render(self, model, out, size, extra=()):
        cmd = [self.cli, "render", model, "-o", out, "--size", str(size), "--timings", *extra]
        wall, rss, rc, err = run(cmd)
        self.last_cpu = LAST_CPU[0]
        info = None
        for line in err.splitlines():
            if line.startswith("{"):
                info = json.loads(line)
        return wall, rss, rc, info, err

    def pipeline(self, model, size, threads, repeats=3):
        """The whole engine pipeline in one warm process (what a running server does per request)."""
        r = out_of([self.tool, "pipeline", model, str(size), str(threads), str(repeats)])
        if r.returncode != 0:
            return None
        return json.loads(r.stdout)

    def floor(self, model, res, threads, repeats=3):
        r = out_of([self.tool, "floor", model, str(res), str(threads), str(repeats)])
        if r.returncode != 0:
            return None
        return json.loads(r.stdout)


def svg_anchors(path):
    """On-curve nodes of a bwthumb SVG, counted like engine::SvgStats."""
    text = open(path, encoding="utf-8").read()
    n = 0
    for d in re.findall(r' d="([^"]*)"', text):
        n += d.count("c") + 2 * d.count("l")
    return n


class Xvfb:
    """One X server for all f3d runs, so that f3d is timed without xvfb-run's start-up."""

    def __init__(self):
        self.proc = None
        self.display = None

    def __enter__(self):
        if not shutil.which("Xvfb"):
            return self
        for n in range(90, 120):
            if not os.path.exists(f"/tmp/.X11-unix/X{n}") and not os.path.exists(f"/tmp/.X{n}-lock"):
                self.display = f":{n}"
                break
        self.proc = subprocess.Popen(["Xvfb", self.display, "-screen", "0", "2200x2200x24", "-nolisten", "tcp"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.5)
        return self

    def __exit__(self, *a):
        if self.proc:
            self.proc.terminate()
            self.proc.wait()


def f3d_render(xvfb, model, out, size):
    if not shutil.which("f3d") or not xvfb.display:
        return None
    env = dict(os.environ, DISPLAY=xvfb.display)
    wall, rss, rc, err = run(["f3d", "--output=" + out, f"--resolution={size},{size}", model], env=env)
    if rc != 0 or not os.path.exists(out):
        return None
    return wall, rss, os.path.getsize(out), LAST_CPU[0]


def bench_corpus(bw, models, reps, tmp, threads, with_peer):
    rows = []
    with Xvfb() as xvfb:
        have_f3d = with_peer and shutil.which("f3d") is not None and xvfb.display is not None
        for name, path in models:
            for size in SIZES:
                res = {"model": name, "size": size, "load": loadavg(), "wall": [], "rss": [],
                       "stages": {}, "f3d_wall": [], "f3d_rss": [], "floor": [], "cpu": [], "f3d_cpu": []}
                ok = True
                for r in range(reps):
                    out = os.path.join(tmp, f"{name}-{size}.png")
                    wall, rss, rc, info, err = bw.render(path, out, size)
                    if rc != 0 or not info:
                        log(f"  {name} {size}: bwthumb failed ({err.strip()[:120]})")
                        ok = False
                        break
                    res["wall"].append(wall)
                    res["cpu"].append(bw.last_cpu)
                    res["rss"].append(rss)
                    res["bytes"] = os.path.getsize(out)
                    res["triangles"], res["patches"] = info["triangles"], info["patches"]
                    res["internal"] = info["internal"]
                    for k, v in info["timings_ms"].items():
                        res["stages"].setdefault(k, []).append(v)
                    res.setdefault("total", []).append(sum(info["timings_ms"].values()))
                    fl = bw.floor(path, max(info["internal"]), threads, repeats=1)
                    if fl:
                        res["floor"].append(fl["floor_ms"])
                    if have_f3d:
                        f = f3d_render(xvfb, path, os.path.join(tmp, f"{name}-{size}-f3d.png"), size)
                        if f:
                            res["f3d_wall"].append(f[0])
                            res["f3d_rss"].append(f[1])
                            res["f3d_cpu"].append(f[3])
                            res["f3d_bytes"] = f[2]
                if not ok:
                    continue
                pl = bw.pipeline(path, size, threads, repeats=max(3, reps))
                res["warm_total"] = [pl["total_ms"]] if pl else []
                if size == 256:
                    svg = os.path.join(tmp, f"{name}-256.svg")
                    _, _, rc, _, _ = bw.render(path, svg, 256)
                    res["svg_anchors"] = svg_anchors(svg) if rc == 0 else None
                    dbg = os.path.join(tmp, "dbg")
                    os.makedirs(dbg, exist_ok=True)
                    r = run([bw.cli, "render", path, "--debug-buffers", dbg, "--resolution", "256"])
                    stem = os.path.splitext(os.path.basename(path))[0]
                    normals = os.path.join(dbg, stem + "-normals.png")
                    if r[2] == 0 and os.path.exists(normals):
                        o = out_of([bw.tool, "dog-svg", normals, "256", os.path.join(tmp, f"{name}-dog.svg")])
                        if o.returncode == 0:
                            res["dog_anchors"] = json.loads(o.stdout)["anchors"]
                rows.append(res)
                log(f"  {name:24s} {size:5d}: bwthumb {med(res['wall'])*1e3:7.0f} ms"
                    f"  total/floor {fmt(ratio(med(res['total']), med(res['floor'])), 2)}"
                    f"  f3d {fmt(med(res['f3d_wall']) and med(res['f3d_wall'])*1e3, 0)} ms")
    return rows


def ratio(a, b):
    if a is None or b is None or b == 0:
        return None
    return a / b


STAGES = ("load", "weld", "congruence", "sharp_edges", "render", "patches", "optimise", "realise", "encode_png")


def corpus_tables(rows):
    head = ["model", "size", "tris", "patches", "internal"] + list(STAGES) + \
           ["total ms", "process ms", "peak RSS MB", "bytes", "load avg"]
    t = []
    for r in rows:
        t.append([r["model"], str(r["size"]), str(r["triangles"]), str(r["patches"]), str(max(r["internal"]))] +
                 [fmt(med(r["stages"].get(s, [])), 1) for s in STAGES] +
                 [fmt(med(r["total"]), 1), fmt(med(r["wall"]) * 1e3, 0), fmt(med(r["rss"]) / 1024, 1),
                  str(r["bytes"]), fmt(r["load"], 1)])
    return md_table(head, t)


def floor_table(rows):
    head = ["model", "size", "internal", "total ms (warm)", "floor ms", "total ÷ floor", "CLI stages ms (cold)",
            "cold ÷ floor"]
    t = [[r["model"], str(r["size"]), str(max(r["internal"])), fmt(med(r.get("warm_total", []))),
          fmt(med(r["floor"])), fmt(ratio(med(r.get("warm_total", [])), med(r["floor"])), 2),
          fmt(med(r["total"])), fmt(ratio(med(r["total"]), med(r["floor"])), 2)] for r in rows]
    return md_table(head, t)


def peer_table(rows):
    head = ["model", "size", "bwthumb process ms", "f3d process ms", "f3d ÷ bwthumb", "CPU ms bwthumb / f3d",
            "f3d ÷ bwthumb CPU", "bwthumb bytes",
            "f3d bytes", "bytes saved", "SVG anchors", "DoG+Potrace anchors", "anchors ratio"]
    t = []
    for r in rows:
        fw = med(r["f3d_wall"])
        saved = None
        if r.get("f3d_bytes"):
            saved = f"{100 * (1 - r['bytes'] / r['f3d_bytes']):.1f}%"
        ar = ratio(r.get("svg_anchors"), r.get("dog_anchors"))
        fc, bc = med(r["f3d_cpu"]), med(r["cpu"])
        t.append([r["model"], str(r["size"]), fmt(med(r["wall"]) * 1e3, 0), fmt(fw and fw * 1e3, 0),
                  fmt(ratio(fw, med(r["wall"])), 1), f"{fmt(bc and bc * 1e3, 0)} / {fmt(fc and fc * 1e3, 0)}",
                  fmt(ratio(fc, bc), 1), str(r["bytes"]), fmt(r.get("f3d_bytes")), saved or "–",
                  fmt(r.get("svg_anchors")), fmt(r.get("dog_anchors")), fmt(ar, 2)])
    return md_table(head, t)


# ---------------------------------------------------------------------------------------------
# resolution agreement

def bench_agreement(bw, models, tmp):
    agree = {}  # (size, res) -> list of (model, fraction)
    for name, path in models:
        outs = {}
        for res in AGREE_RES:
            sizes = [s for s in AGREE_SIZES if s <= res]
            if not sizes:
                continue
            base = os.path.join(tmp, "agree", f"{name}-r{res}.png")
            os.makedirs(os.path.dirname(base), exist_ok=True)
            cmd = [bw.cli, "render", path, "-o", base, "--size", ",".join(map(str, sizes)),
                   "--resolution", str(res)]
            wall, rss, rc, err = run(cmd)
            if rc != 0:
                log(f"  agreement {name} r{res}: failed {err.strip()[:100]}")
                continue
            for s in sizes:
                outs[(res, s)] = base[:-4] + f"-{s}.png" if len(sizes) > 1 else base
        for (res, s), f in outs.items():
            ref = outs.get((1600, s))
            if not ref or res == 1600:
                continue
            o = out_of([bw.tool, "agree", ref, f])
            if o.returncode == 0:
                agree.setdefault((s, res), []).append((name, float(o.stdout)))
        log(f"  agreement {name}: done")
    return agree


def choose_policy(agree):
    """Per output size: the lowest analysis side >= the size (and >= the choice for smaller sizes)
    whose layouts agree with the 1600-px ones on >= 99% of all output pixels of the corpus."""
    chosen, floor_res = {}, 0
    for s in AGREE_SIZES:
        pick = 1600
        for res in AGREE_RES:
            if res < s or res < floor_res or res == 1600:
                continue
            vals = [v for _, v in agree.get((s, res), [])]
            if vals and statistics.mean(vals) >= 0.99:
                pick = res
                break
        chosen[s] = pick
        floor_res = pick
    return chosen


def agreement_table(agree, chosen):
    head = ["output size"] + [str(r) for r in AGREE_RES if r != 1600] + ["chosen"]
    t = []
    for s in AGREE_SIZES:
        row = [str(s)]
        for res in AGREE_RES:
            if res == 1600:
                continue
            vals = [v for _, v in agree.get((s, res), [])]
            row.append(f"{100 * statistics.mean(vals):.2f} / {100 * min(vals):.1f} / {sum(v < 0.99 for v in vals)}"
                       if vals else "–")
        row.append(str(chosen[s]))
        t.append(row)
    n = max((len(v) for v in agree.values()), default=0)
    return (f"Share of output pixels (%) equal to the 1600-px layout over {n} corpus models, per analysis "
            "long side (columns): corpus mean / worst model / models below 99%. Chosen = lowest side ≥ the "
            "output size, non-decreasing, with a corpus mean ≥ 99.00 (the default of "
            "`api::defaultInternalLongSide`).\n\n" + md_table(head, t))


# ---------------------------------------------------------------------------------------------
# service under load

LUA = r"""
wrk.method = "POST"
wrk.headers["Content-Type"] = "model/gltf-binary"
local f = io.open(os.getenv("BWTHUMB_BENCH_BODY"), "rb")
wrk.body = f:read("*all")
f:close()
local threads = {}
function setup(thread) table.insert(threads, thread) end
function init(args) s503 = 0; s200 = 0 end
function response(status, headers, body)
  if status == 503 then s503 = s503 + 1 elseif status == 200 then s200 = s200 + 1 end
end
function done(summary, latency, requests)
  local n503, n200 = 0, 0
  for _, t in ipairs(threads) do n503 = n503 + t:get("s503"); n200 = n200 + t:get("s200") end
  io.write(string.format("RESULT %d %d %d %.1f %.1f %.1f %.1f\n", summary.requests, n200, n503,
           summary.duration / 1e6, latency:percentile(50) / 1e3, latency:percentile(95) / 1e3,
           latency:percentile(99) / 1e3))
end
"""


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def rss_kb(pid):
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None


def start_server(bw, workers):
    port = free_port()
    p = subprocess.Popen([bw.server, f"--port={port}", "--admin_port=-1", f"--workers={workers}", "--cache_bytes=0",
                          "--log_requests=false", "--queue=64", "--render_threads=1"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         # the server reads every BWTHUMB_* variable as a config option
                         env={k: v for k, v in os.environ.items() if not k.startswith("BWTHUMB_")})
    for _ in range(100):
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                break
        except OSError:
            time.sleep(0.1)
    time.sleep(0.5)
    return p, port


def bench_load(bw, body, duration, tmp):
    if not shutil.which("wrk"):
        return None
    lua = os.path.join(tmp, "post.lua")
    open(lua, "w").write(LUA)
    env = dict(os.environ, BWTHUMB_BENCH_BODY=body)
    results = []
    idle = None
    for workers, conns in ((2, 1), (2, 2), (2, 4), (1, 2), (1, 1)):
        p, port = start_server(bw, workers)
        if idle is None:
            idle = rss_kb(p.pid)
        la = loadavg()
        r = subprocess.run(["wrk", "-t", str(min(conns, 2)), "-c", str(conns), "-d", f"{duration}s",
                            "--timeout", "30s", "-s", lua, f"http://127.0.0.1:{port}/v1/thumbnails?size=256"],
                           capture_output=True, text=True, env=env)
        busy = rss_kb(p.pid)
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        m = re.search(r"RESULT (\d+) (\d+) (\d+) ([\d.]+) ([\d.]+) ([\d.]+) ([\d.]+)", r.stdout)
        if not m:
            log("  wrk failed:", r.stdout[-300:], r.stderr[-300:])
            continue
        req, ok, n503, dur, p50, p95, p99 = m.groups()
        results.append({"workers": workers, "clients": conns, "requests": int(req), "ok": int(ok),
                        "503": int(n503), "rps": int(ok) / float(dur), "p50": float(p50), "p95": float(p95),
                        "p99": float(p99), "load": la, "rss_after_mb": (busy or 0) / 1024})
        log(f"  load workers={workers} clients={conns}: {results[-1]['rps']:.2f} req/s")
    return {"runs": results, "idle_rss_mb": (idle or 0) / 1024}


def load_table(load):
    head = ["workers", "clients", "requests/s", "p50 ms", "p95 ms", "p99 ms", "200", "503", "RSS after MB",
            "load avg"]
    t = [[str(r["workers"]), str(r["clients"]), fmt(r["rps"], 2), fmt(r["p50"], 0), fmt(r["p95"], 0),
          fmt(r["p99"], 0), str(r["ok"]), str(r["503"]), fmt(r["rss_after_mb"], 1), fmt(r["load"], 1)]
         for r in load["runs"]]
    return md_table(head, t)


def load_scaling(load):
    by = {(r["workers"], r["clients"]): r["rps"] for r in load["runs"]}
    if (1, 2) in by and (2, 2) in by and by[(1, 2)] > 0:
        return by[(2, 2)] / by[(1, 2)]
    return None


# ---------------------------------------------------------------------------------------------
# growth

def write_glb(path, tris, copies=1):
    """A closed wavy torus of about `tris` triangles (one mesh), drawn by `copies` nodes in a row
    (so that 4M triangles fit the 64 MB input limit as 4 instances of 1M)."""
    v = max(4, int(round(math.sqrt(tris / 4))))
    u = max(8, int(tris // (2 * v)))
    pos = []
    R, r = 1.0, 0.35
    for i in range(u):
        a = 2 * math.pi * i / u
        ca, sa = math.cos(a), math.sin(a)
        for j in range(v):
            b = 2 * math.pi * j / v
            rr = r * (1 + 0.08 * math.sin(7 * a) * math.cos(5 * b))
            x = (R + rr * math.cos(b)) * ca
            y = rr * math.sin(b)
            z = (R + rr * math.cos(b)) * sa
            pos += (x, y, z)
    idx = []
    for i in range(u):
        i2 = (i + 1) % u
        for j in range(v):
            j2 = (j + 1) % v
            a, b, c, d = i * v + j, i2 * v + j, i2 * v + j2, i * v + j2
            idx += (a, c, b, a, d, c)
    import array
    pa = array.array("f", pos)
    ia = array.array("I", idx)
    pb, ib = pa.tobytes(), ia.tobytes()
    mn = [min(pa[k::3]) for k in range(3)]
    mx = [max(pa[k::3]) for k in range(3)]
    bin_ = pb + ib
    gl = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": list(range(copies))}],
          "nodes": [{"mesh": 0, "translation": [3.0 * k, 0.0, 0.0]} for k in range(copies)],
          "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
          "buffers": [{"byteLength": len(bin_)}],
          "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(pb)},
                          {"buffer": 0, "byteOffset": len(pb), "byteLength": len(ib)}],
          "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(pa) // 3, "type": "VEC3",
                         "min": mn, "max": mx},
                        {"bufferView": 1, "componentType": 5125, "count": len(ia), "type": "SCALAR"}]}
    js = json.dumps(gl).encode()
    js += b" " * (-len(js) % 4)
    bin_ += b"\0" * (-len(bin_) % 4)
    total = 12 + 8 + len(js) + 8 + len(bin_)
    with open(path, "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, total))
        f.write(struct.pack("<I4s", len(js), b"JSON") + js)
        f.write(struct.pack("<I4s", len(bin_), b"BIN\0") + bin_)
    return copies * (len(ia) // 3)


def bench_growth(bw, tmp, quick, reps):
    tri_counts = (1000, 4000, 16000, 64000, 256000, 1000000, 4000000)
    if quick:
        tri_counts = (1000, 16000, 256000, 1000000)
    sizes = (32, 64, 128, 256, 512, 1024, 2048)
    files = {}
    for n in tri_counts:
        p = os.path.join(tmp, f"torus-{n}.glb")
        files[n] = (p, write_glb(p, n) if n < 4000000 else write_glb(p, 1000000, copies=4))
    # Rows: (x, wall ms, peak RSS MB, CPU ms of the process, user + system): on a shared machine
    # the CPU time is the figure that does not depend on the load.
    by_tris, by_size = [], []
    for n, (p, real) in files.items():
        w, m, c = [], [], []
        for _ in range(reps):
            wall, rss, rc, info, err = bw.render(p, os.path.join(tmp, "g.png"), 256)
            if rc == 0:
                w.append(wall)
                m.append(rss)
                c.append(bw.last_cpu)
            else:
                log(f"  growth {n}: {err.strip()[:100]}")
        if w:
            by_tris.append((real, med(w) * 1e3, med(m) / 1024, med(c) * 1e3))
            log(f"  growth {real} tris @256: {med(w)*1e3:.0f} ms, {med(c)*1e3:.0f} ms CPU, {med(m)/1024:.0f} MB")
    p, real = files[1000000 if 1000000 in files else max(files)]
    for s in sizes:
        w, m, c = [], [], []
        for _ in range(reps):
            wall, rss, rc, info, err = bw.render(p, os.path.join(tmp, "g.png"), s)
            if rc == 0:
                w.append(wall)
                m.append(rss)
                c.append(bw.last_cpu)
        if w:
            by_size.append((s, med(w) * 1e3, med(m) / 1024, med(c) * 1e3))
            log(f"  growth {real} tris @{s}: {med(w)*1e3:.0f} ms, {med(c)*1e3:.0f} ms CPU, {med(m)/1024:.0f} MB")
    return {"by_tris": by_tris, "by_size": by_size, "size_model_tris": real}


def growth_cpu(row):
    return fmt(row[3], 0) if len(row) > 3 else "–"  # rows of runs before the CPU column


def growth_table(g):
    t1 = md_table(["triangles", "process ms @256", "process CPU ms @256", "peak RSS MB @256"],
                  [[str(r[0]), fmt(r[1], 0), growth_cpu(r), fmt(r[2], 1)] for r in g["by_tris"]])
    t2 = md_table(["size px", f"process ms ({g['size_model_tris']} tris)", "process CPU ms", "peak RSS MB"],
                  [[str(r[0]), fmt(r[1], 0), growth_cpu(r), fmt(r[2], 1)] for r in g["by_size"]])
    return t1 + "\n" + t2


def plot_growth(g, outdir, title):
    if not shutil.which("gnuplot"):
        return None
    d1 = os.path.join(outdir, "growth_tris.dat")
    d2 = os.path.join(outdir, "growth_size.dat")
    def rows(v):
        return "".join(f"{r[0]} {r[1]} {r[2]} {r[3] if len(r) > 3 else 'NaN'}\n" for r in v)
    open(d1, "w").write(rows(g["by_tris"]))
    open(d2, "w").write(rows(g["by_size"]))
    png = os.path.join(outdir, "growth.png")
    script = f"""
set terminal pngcairo size 1400,620 font "DejaVu Sans,12" noenhanced
set output "{png}"
set multiplot layout 1,2 title "{title}"
set grid
set key outside bottom center horizontal
set logscale x 10
set logscale y 10
set logscale y2 10
set ytics nomirror
set y2tics
set format x "%.0s%c"
set xlabel "triangles (output 256 px)"
set ylabel "time per process (ms)"
set y2label "peak RSS (MB)"
set title "growth with triangles"
plot "{d1}" using 1:2 with linespoints lw 2 pt 7 title "time (ms)", \\
     "{d1}" using 1:4 with linespoints lw 2 pt 9 title "CPU time (ms)", \\
     "{d1}" using 1:3 axes x1y2 with linespoints lw 2 pt 5 dt 2 title "peak RSS (MB)", \\
     300 axes x1y2 with lines lc rgb "red" lw 1.5 dt 3 title "300 MB"
set logscale x 2
set format x "%g"
set xlabel "output size (px, {g['size_model_tris']} triangles)"
set title "growth with output size"
plot "{d2}" using 1:2 with linespoints lw 2 pt 7 title "time (ms)", \\
     "{d2}" using 1:4 with linespoints lw 2 pt 9 title "CPU time (ms)", \\
     "{d2}" using 1:3 axes x1y2 with linespoints lw 2 pt 5 dt 2 title "peak RSS (MB)"
unset multiplot
"""
    r = subprocess.run(["gnuplot"], input=script, text=True, capture_output=True)
    if r.returncode != 0:
        log("gnuplot:", r.stderr)
        return None
    return png


# ---------------------------------------------------------------------------------------------

def machine():
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = "?"
    try:
        mem = f"{int(open('/proc/meminfo').readline().split()[1]) / 1048576:.1f} GiB"
    except (OSError, ValueError):
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs, {mem} RAM, {os.uname().sysname} {os.uname().release}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--corpus", default=os.environ.get("BWTHUMB_CORPUS", os.path.join(ROOT, "..", "shared", "corpus")))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--only", default="corpus,agreement,load,growth")
    ap.add_argument("--agreement-from", help="reuse the agreement data of an earlier results.json")
    args = ap.parse_args()
    only = set(args.only.split(","))
    os.makedirs(args.out, exist_ok=True)
    bw = Bw(args.bin)
    threads = os.cpu_count() or 1
    models = corpus_models(args.corpus, args.quick) if os.path.isdir(args.corpus) else []
    if not models:
        log(f"no corpus at {args.corpus}: corpus, floor, peer and agreement tables skipped")
    tmp = tempfile.mkdtemp(prefix="bwthumb-bench-")
    results = {"machine": machine(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               "load_start": loadavg()}
    md = {}
    summary = []
    try:
        if "corpus" in only and models:
            log("corpus, floor and peers ...")
            rows = bench_corpus(bw, models, args.reps, tmp, threads, True)
            results["corpus"] = rows
            md["corpus"] = corpus_tables(rows)
            md["floor"] = floor_table(rows)
            md["peers"] = peer_table(rows)
            # Both in a warm process (benchtool pipeline vs benchtool floor); the CLI's cold
            # per-process stage sum is in the floor table beside it.
            r256 = [ratio(med(r.get("warm_total", [])), med(r["floor"])) for r in rows if r["size"] == 256]
            r256 = [x for x in r256 if x is not None]
            m = med(r256)
            summary.append(("median total ÷ floor at 256 px (warm pipeline ÷ warm floor)", "≤ 1.5", fmt(m, 2),
                            "met" if m is not None and m <= 1.5 else f"missed by {fmt(m - 1.5, 2)}" if m else "–"))
            c256 = [ratio(med(r["total"]), med(r["floor"])) for r in rows if r["size"] == 256]
            c256 = [x for x in c256 if x is not None]
            if c256:
                summary.append(("median CLI stage sum ÷ floor at 256 px (cold process, informative)", "–",
                                fmt(med(c256), 2), "–"))
            sp = [(r["model"], r["size"], ratio(med(r["f3d_wall"]), med(r["wall"]))) for r in rows]
            sp = [x for x in sp if x[2] is not None]
            if sp:
                worst = min(sp, key=lambda x: x[2])
                summary.append(("f3d ÷ bwthumb process time, every model and size", "≥ 5×",
                                f"median {med([x[2] for x in sp]):.1f}×, worst {worst[2]:.1f}× ({worst[0]} @{worst[1]})",
                                "met" if worst[2] >= 5 else f"missed: worst is {worst[2]:.1f}× (short by {5 - worst[2]:.1f}×)"))
                spc = [(r["model"], r["size"], ratio(med(r["f3d_cpu"]), med(r["cpu"]))) for r in rows]
                spc = [x for x in spc if x[2] is not None]
                if spc:
                    worst = min(spc, key=lambda x: x[2])
                    summary.append(("f3d ÷ bwthumb process CPU time (user+sys), every model and size", "≥ 5×",
                                    f"median {med([x[2] for x in spc]):.1f}×, worst {worst[2]:.1f}× ({worst[0]} @{worst[1]})",
                                    "met" if worst[2] >= 5 else f"missed: worst is {worst[2]:.1f}×"))
            else:
                summary.append(("f3d ÷ bwthumb", "≥ 5×", "f3d not installed", "skipped"))
            sv = [(r["model"], r["size"], 1 - r["bytes"] / r["f3d_bytes"]) for r in rows if r.get("f3d_bytes")]
            if sv:
                worst = min(sv, key=lambda x: x[2])
                summary.append(("PNG bytes saved against f3d, every model and size", "≥ 91%",
                                f"median {100 * med([x[2] for x in sv]):.1f}%, worst {100 * worst[2]:.1f}% ({worst[0]} @{worst[1]})",
                                "met" if worst[2] >= 0.91 else f"missed by {100 * (0.91 - worst[2]):.1f} points"))
            an = [(r["model"], ratio(r.get("svg_anchors"), r.get("dog_anchors"))) for r in rows if r["size"] == 256]
            an = [x for x in an if x[1] is not None]
            if an:
                worst = max(an, key=lambda x: x[1])
                summary.append(("SVG anchors ÷ DoG+Potrace anchors at 256 px, every model", "≤ 0.33",
                                f"median {med([x[1] for x in an]):.2f}, worst {worst[1]:.2f} ({worst[0]})",
                                "met" if worst[1] <= 1 / 3 else f"missed: worst {worst[1]:.2f}"))
        if "agreement" in only and models:
            log("resolution agreement ...")
            if args.agreement_from:
                old = json.load(open(args.agreement_from))["agreement"]
                agree = {tuple(map(int, k.split("@"))): [tuple(x) for x in v] for k, v in old.items()}
            else:
                agree = bench_agreement(bw, models, tmp)
            chosen = choose_policy(agree)
            results["agreement"] = {f"{s}@{r}": v for (s, r), v in agree.items()}
            results["chosen_policy"] = chosen
            md["agreement"] = agreement_table(agree, chosen)
        if "load" in only:
            body = None
            for name, path in models:
                if name == "Duck" and path.endswith(".glb"):
                    body = path
            if body is None:
                body = os.path.join(tmp, "torus-load.glb")
                write_glb(body, 20000)
            log(f"service under load ({os.path.basename(body)}) ...")
            load = bench_load(bw, body, 8 if args.quick else 15, tmp)
            if load:
                results["load"] = load
                md["load"] = (f"Body: `{os.path.basename(body)}`, `size=256`, cache off, render_threads=1, "
                              f"loopback; idle server RSS {load['idle_rss_mb']:.1f} MB.\n\n" + load_table(load))
                sc = load_scaling(load)
                summary.append(("requests/s, 2 workers ÷ 1 worker (2 clients)", "≥ 1.8×", fmt(sc, 2),
                                "met" if sc and sc >= 1.8 else f"missed by {fmt(1.8 - sc, 2)}" if sc else "–"))
                summary.append(("idle server RSS", "< 60 MB", f"{load['idle_rss_mb']:.1f} MB",
                                "met" if load["idle_rss_mb"] < 60 else "missed"))
            else:
                md["load"] = "wrk is not installed: skipped.\n"
        if "growth" in only:
            log("growth ...")
            g = bench_growth(bw, tmp, args.quick, max(1, args.reps - 1))
            results["growth"] = g
            md["growth"] = growth_table(g)
            png = plot_growth(g, args.out, f"bwthumb render, whole process — {results['date']}")
            one_m = [r[2] for r in g["by_tris"] if 900000 <= r[0] <= 1100000]
            if one_m:
                summary.append(("peak RSS, 1M triangles at 256 px", "< 300 MB", f"{one_m[0]:.0f} MB",
                                "met" if one_m[0] < 300 else f"missed by {one_m[0] - 300:.0f} MB"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    results["load_end"] = loadavg()
    # Sections not run this time keep their rows from the previous results.json in --out.
    prev_path = os.path.join(args.out, "results.json")
    if os.path.exists(prev_path):
        try:
            prev = json.load(open(prev_path))
            names = {s[0] for s in summary}
            summary = [tuple(s) for s in prev.get("summary", []) if s[0] not in names] + summary
            for k in ("corpus", "agreement", "chosen_policy", "load", "growth"):
                if k not in results and k in prev:
                    results[k] = prev[k]
        except (OSError, ValueError):
            pass
    results["summary"] = summary
    head = (f"Machine: {results['machine']}. Run: {results['date']}, load average "
            f"{results['load_start']:.1f} at start, {results['load_end']:.1f} at end "
            f"(other jobs share the cores: compare ratios, not absolute times).\n\n")
    md["summary"] = head + md_table(["target", "goal", "measured", "status"], [list(s) for s in summary])
    for k, v in md.items():
        with open(os.path.join(args.out, f"{k}.md"), "w") as f:
            f.write(v)
    with open(os.path.join(args.out, "results.json"), "w") as f:
        json.dump(results, f, indent=1, default=str)
    order = ["summary", "corpus", "floor", "peers", "agreement", "load", "growth"]
    for k in order:
        if k in md:
            print(f"\n## {k}\n\n{md[k]}")


if __name__ == "__main__":
    main()
