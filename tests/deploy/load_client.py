#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Bounded closed-loop load generator for tests/deploy/scale_out.sh (standard library only).

    load_client.py run --port P --path '/v1/thumbnails?size=64' --model M.glb --clients 6 --seconds 40 --out R.json
    load_client.py summary R.json [--events EVENTS] [--label TEXT] [--accept-503]

`run`: N threads, each on its own keep-alive connection, POST the model back to back until the
time is up (a 503 is not waited on: the next request follows at once, the harshest client);
every answer that is not 200 with a PNG body counts as a failure (as does any connection error
or timeout). Talks to 127.0.0.1 only. `summary` prints requests, failures, answers by status and
throughput, per phase when an events file (lines "EPOCH_SECONDS label") is given. With
--accept-503, a 503 that carries Retry-After is load shedding, not a failure (overload runs); a
503 without it still fails.
"""
import argparse
import http.client
import json
import sys
import threading
import time

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run(args):
    with open(args.model, "rb") as f:
        body = f.read()
    start = time.time()
    stop_at = start + args.seconds
    samples = []  # (t_start, t_end, status or 0, detail, Retry-After header or "")
    lock = threading.Lock()

    def client(n):
        conn = None
        while True:
            t0 = time.time()
            if t0 >= stop_at:
                break
            status, detail, retry_after = 0, "", ""
            try:
                if conn is None:
                    conn = http.client.HTTPConnection("127.0.0.1", args.port, timeout=args.timeout)
                conn.request("POST", args.path, body=body,
                             headers={"Content-Type": "model/gltf-binary", "X-Request-Id": f"load-{n}-{int(t0 * 1000)}"})
                r = conn.getresponse()
                data = r.read()
                status = r.status
                retry_after = r.getheader("Retry-After", "") or ""
                if status != 200:
                    detail = data[:200].decode("utf-8", "replace")
                elif not data.startswith(PNG_MAGIC):
                    status, detail = -1, "200 without a PNG body"
                if r.getheader("Connection", "").lower() == "close":
                    conn.close()
                    conn = None
            except (OSError, http.client.HTTPException) as e:
                detail = f"{type(e).__name__}: {e}"
                if conn is not None:
                    conn.close()
                conn = None
            with lock:
                samples.append((t0, time.time(), status, detail, retry_after))
        if conn is not None:
            conn.close()

    threads = [threading.Thread(target=client, args=(i,), daemon=True) for i in range(args.clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(args.seconds + args.timeout + 5)
    end = time.time()
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump({"start": start, "end": end, "seconds": args.seconds, "clients": args.clients, "port": args.port,
                   "samples": sorted(samples)}, f)
    failures = sum(1 for s in samples if s[2] != 200)
    print(f"load: {len(samples)} requests, {failures} failures in {end - start:.1f} s")
    return 0


def summary(args):
    with open(args.result, encoding="utf-8") as f:
        r = json.load(f)
    samples = r["samples"]
    dur = r["end"] - r["start"]
    ok = [s for s in samples if s[2] == 200]
    def has_retry_after(s):
        return s[2] == 503 and len(s) > 4 and bool(s[4])

    shed = [s for s in samples if args.accept_503 and has_retry_after(s)]
    bad = [s for s in samples if s[2] != 200 and not (args.accept_503 and has_retry_after(s))]
    by_status = {}
    for s in samples:
        key = str(s[2]) if s[2] > 0 else ("connection error" if s[2] == 0 else "bad body")
        by_status[key] = by_status.get(key, 0) + 1
    no_retry_after = sum(1 for s in samples if s[2] == 503 and not has_retry_after(s))
    lat = sorted(s[1] - s[0] for s in ok)

    def pct(p):
        return 1000 * lat[min(len(lat) - 1, int(p * len(lat)))] if lat else float("nan")

    # Throughput over the nominal window only: the requests still running when it closed finish
    # afterwards and would otherwise stretch the denominator.
    window = r.get("seconds", dur)
    in_window = sum(1 for s in ok if s[1] <= r["start"] + window)
    out = {"label": args.label, "requests": len(samples), "failures": len(bad), "seconds": round(dur, 2),
           "req_per_s": round(in_window / window, 2) if window > 0 else 0.0,
           "p50_ms": round(pct(0.50), 1), "p95_ms": round(pct(0.95), 1), "max_ms": round(pct(1.0), 1),
           "by_status": by_status, "shed_503": len(shed), "503_without_retry_after": no_retry_after}
    print(f"{args.label}: {out['requests']} requests, {out['failures']} failures, {window:g} s (+{dur - window:.1f} s "
          f"for the last answers), {out['req_per_s']:.2f} req/s, latency p50 {out['p50_ms']} ms p95 {out['p95_ms']} ms max {out['max_ms']} ms")
    print("  answers by status: " + ", ".join(f"{k} x{v}" for k, v in sorted(by_status.items())) +
          f"; 503 without Retry-After: {no_retry_after}")
    if args.events:
        marks = [(r["start"], "start")]
        with open(args.events, encoding="utf-8") as f:
            for line in f:
                t, _, label = line.strip().partition(" ")
                if t:
                    marks.append((float(t), label))
        marks.append((r["end"], "end"))
        marks.sort()
        out["phases"] = []
        for (a, la), (b, _) in zip(marks, marks[1:]):
            n = sum(1 for s in ok if a <= s[1] < b)
            f_ = sum(1 for s in bad if a <= s[1] < b)
            rate = n / (b - a) if b > a else 0.0
            out["phases"].append({"from": la, "t": round(a - r["start"], 1), "seconds": round(b - a, 1),
                                  "ok": n, "failures": f_, "req_per_s": round(rate, 2)})
            print(f"  t={a - r['start']:5.1f}s  {la:<28} {b - a:5.1f} s  {n:5d} ok  {f_:3d} failed  {rate:6.2f} req/s")
    for s in bad[:10]:
        print(f"  FAILED at t={s[1] - r['start']:.2f}s: status {s[2]} {s[3]}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=1)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--port", type=int, required=True)
    r.add_argument("--path", default="/v1/thumbnails?size=64")
    r.add_argument("--model", required=True)
    r.add_argument("--clients", type=int, default=6)
    r.add_argument("--seconds", type=float, default=40)
    r.add_argument("--timeout", type=float, default=30)
    r.add_argument("--out", required=True)
    s = sub.add_parser("summary")
    s.add_argument("result")
    s.add_argument("--events")
    s.add_argument("--label", default="load")
    s.add_argument("--json", help="also write the figures here")
    s.add_argument("--accept-503", action="store_true", help="a 503 with Retry-After is shedding, not a failure")
    args = ap.parse_args()
    return run(args) if args.cmd == "run" else summary(args)


if __name__ == "__main__":
    sys.exit(main())
