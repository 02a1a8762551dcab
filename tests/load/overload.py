#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Overload test: starts bwthumb-server on a kernel-chosen loopback port, drives it with
CLIENTS = 4 x workers closed-loop clients for SECONDS, and reports

  * responses by status (only 200 and 503-with-Retry-After are acceptable),
  * p50 / p99 latency of the 200s,
  * server RSS: idle before, peak during (sampled every 50 ms, and VmHWM), and after a settle pause.

Exit status 0 when every answer was a 200 or a 503 with Retry-After, no request failed at the
transport level, and the server is still alive and healthy afterwards. Python 3 stdlib only.

  tests/load/overload.py --server build/bin/bwthumb-server [--workers 2] [--seconds 60]
"""
import argparse
import base64
import http.client
import json
import os
import re
import signal
import struct
import subprocess
import sys
import threading
import time


def box_scene(count):
    """A glTF JSON with `count` boxes (one shared box mesh, one node each), embedded buffer."""
    p = [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1), (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]
    idx = [0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4, 2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 3, 0, 4, 3, 4, 7]
    pos = b"".join(struct.pack("<3f", *v) for v in p)
    ind = b"".join(struct.pack("<H", i) for i in idx)
    buf = pos + ind
    nodes = []
    for i in range(count):
        s = 0.3 + 0.15 * (i % 4)
        nodes.append({"mesh": 0, "translation": [2.2 * (i % 4), 1.5 * (i // 4), 0.4 * (i % 3)], "scale": [s, s * 1.5, s]})
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode(), "byteLength": len(buf)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
                        {"buffer": 0, "byteOffset": len(pos), "byteLength": len(ind)}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3",
                       "min": [-1, -1, -1], "max": [1, 1, 1]},
                      {"bufferView": 1, "componentType": 5123, "count": len(idx), "type": "SCALAR"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "nodes": nodes,
        "scenes": [{"nodes": list(range(count))}],
        "scene": 0,
    }
    return json.dumps(doc).encode()


def rss_kib(pid, field="VmRSS:"):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(field):
                    return int(line.split()[1])
    except OSError:
        pass
    return -1


def percentile(values, q):
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--server", default="build/bin/bwthumb-server")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--queue", type=int, default=4)
    ap.add_argument("--clients", type=int, default=0, help="default 4 x workers")
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--boxes", type=int, default=12)
    ap.add_argument("--size", default="256")
    ap.add_argument("--settle", type=float, default=5, help="seconds idle before the RSS-after reading")
    ap.add_argument("--json", help="also write the summary here")
    ap.add_argument("server_args", nargs="*", help="extra --key=value flags for the server")
    a = ap.parse_args()
    clients = a.clients or 4 * a.workers

    cmd = [a.server, "--host=127.0.0.1", "--port=0", "--admin_port=0", "--log_requests=false", f"--workers={a.workers}",
           f"--queue={a.queue}", "--cache_bytes=0"] + a.server_args
    srv = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    port = None
    for line in srv.stderr:
        m = re.search(r"http://127\.0\.0\.1:(\d+)", line)
        if m:
            port = int(m.group(1))
            break
    if port is None:
        print("overload: server did not start", file=sys.stderr)
        return 2
    threading.Thread(target=lambda: [None for _ in srv.stderr], daemon=True).start()

    body = box_scene(a.boxes)
    # Warm-up: one request so that lazily initialised state counts as idle.
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    c.request("POST", f"/v1/thumbnails?size={a.size}", body, {"Content-Type": "model/gltf+json"})
    r = c.getresponse()
    r.read()
    if r.status != 200:
        print(f"overload: warm-up request answered {r.status}", file=sys.stderr)
        return 2
    c.close()
    time.sleep(1)
    rss_idle = rss_kib(srv.pid)

    lock = threading.Lock()
    statuses, latencies_ok, errors = {}, [], {}
    missing_retry_after = [0]
    peak = [rss_idle]
    stop = threading.Event()

    def sampler():
        while not stop.is_set():
            v = rss_kib(srv.pid)
            if v > peak[0]:
                peak[0] = v
            time.sleep(0.05)

    def client(i):
        conn = None
        k = 0
        while not stop.is_set():
            k += 1
            if conn is None:
                conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
            t0 = time.monotonic()
            try:
                # Distinct azimuths: no two requests are the same job.
                conn.request("POST", f"/v1/thumbnails?size={a.size}&azimuth={(i * 7919 + k * 13) % 360}", body,
                             {"Content-Type": "model/gltf+json"})
                resp = conn.getresponse()
                resp.read()
                dt = time.monotonic() - t0
                with lock:
                    statuses[resp.status] = statuses.get(resp.status, 0) + 1
                    if resp.status == 200:
                        latencies_ok.append(dt)
                    elif resp.status == 503 and resp.getheader("Retry-After") is None:
                        missing_retry_after[0] += 1
                if resp.status == 503:
                    time.sleep(0.05)  # a polite client backs off a little (Retry-After says 1 s)
                if resp.getheader("Connection", "").lower() == "close":
                    conn.close()
                    conn = None
            except (OSError, http.client.HTTPException) as e:
                with lock:
                    errors[type(e).__name__] = errors.get(type(e).__name__, 0) + 1
                conn.close()
                conn = None

    threading.Thread(target=sampler, daemon=True).start()
    threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
    t_start = time.monotonic()
    for t in threads:
        t.start()
    time.sleep(a.seconds)
    stop.set()
    for t in threads:
        t.join()
    elapsed = time.monotonic() - t_start
    peak_hwm = rss_kib(srv.pid, "VmHWM:")
    time.sleep(a.settle)
    rss_after = rss_kib(srv.pid)
    alive = srv.poll() is None
    healthy = False
    if alive:
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
            c.request("GET", "/healthz")
            healthy = c.getresponse().status == 200
        except OSError:
            pass
    if alive:
        srv.send_signal(signal.SIGTERM)
        try:
            srv.wait(30)
        except subprocess.TimeoutExpired:
            srv.kill()

    total = sum(statuses.values())
    summary = {
        "workers": a.workers, "queue": a.queue, "clients": clients, "seconds": round(elapsed, 1),
        "responses": total, "by_status": {str(k): v for k, v in sorted(statuses.items())},
        "transport_errors": errors, "503_without_retry_after": missing_retry_after[0],
        "ok_per_second": round(statuses.get(200, 0) / elapsed, 2),
        "p50_ok_ms": round(1000 * percentile(latencies_ok, 0.50), 1),
        "p99_ok_ms": round(1000 * percentile(latencies_ok, 0.99), 1),
        "rss_idle_mib": round(rss_idle / 1024, 1), "rss_peak_mib": round(max(peak[0], peak_hwm) / 1024, 1),
        "rss_after_mib": round(rss_after / 1024, 1), "server_alive": alive, "healthy_after": healthy,
    }
    print(json.dumps(summary, indent=2))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(summary, f, indent=2)
    bad = [s for s in statuses if s not in (200, 503)]
    ok = alive and healthy and not bad and not errors and missing_retry_after[0] == 0 and statuses.get(200, 0) > 0
    print("overload: " + ("PASS" if ok else "FAIL"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
