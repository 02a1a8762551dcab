#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Abuse runs against a real bwthumb-server on loopback (docs/reliability.md, "HTTP hardening").

Starts its own server (kernel-chosen ports, admin listener on), runs each scenario and prints a
Markdown table of what it measured. Talks to 127.0.0.1 only; every loop is bounded in time.

  python3 scripts/http-abuse.py [--server build/bin/bwthumb-server] [--only smuggle,slow,keepalive,rss,roots]

Scenarios:
  nginx      the same through deploy/nginx/bwthumb.conf (when nginx is installed): smuggled
             `GET /metrics` that reach the backend (must be 0)
  smuggle    a POST refused before its body is read (415, 400, 406, 413, 401) whose body is 50,000
             pipelined `GET /v1/openapi.json`: responses on that connection (must be 1)
  slow       200 sockets sending one header byte per second for 15 s: /healthz latency on the
             admin listener and on the main one, refused connections, how the slow ones end
  keepalive  40 keep-alive clients uploading Duck.glb in a loop for 15 s: /healthz latency on both
             listeners, uploads served
  rss        RSS of the idle server, after 40 concurrent uploads of the largest corpus models, and
             3 s later (idle_trim_ms 1000)
  roots      a 14 MB glTF whose scene lists one root node 7,000,000 times: status, time, peak RSS
"""
import argparse
import base64
import json
import os
import re
import socket
import statistics
import struct
import subprocess
import sys
import threading
import time
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CORPUS = os.environ.get("BWTHUMB_CORPUS", os.path.join(ROOT, "..", "shared", "corpus"))


class Server:
    def __init__(self, binary, args):
        cmd = [binary, "--host=127.0.0.1", "--port=0", "--admin_port=0", "--log_requests=false"] + args
        self.p = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
        line = self.p.stderr.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+) \(admin=http://127\.0\.0\.1:(\d+)", line)
        if not m:
            raise SystemExit("server did not start: " + line)
        self.port, self.admin = int(m.group(1)), int(m.group(2))
        threading.Thread(target=lambda: [None for _ in self.p.stderr], daemon=True).start()

    def status(self, field):
        with open(f"/proc/{self.p.pid}/status") as f:
            for line in f:
                if line.startswith(field):
                    return int(line.split()[1]) / 1024.0
        return -1

    def stop(self):
        self.p.kill()
        self.p.wait()


def raw(port, data, timeout=10.0):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    try:
        s.sendall(data)
    except OSError:
        pass
    got = b""
    end = time.monotonic() + timeout
    try:
        while time.monotonic() < end:
            d = s.recv(65536)
            if not d:
                break
            got += d
    except OSError:
        pass
    s.close()
    return got


def get_ms(port, path="/healthz", timeout=5.0):
    t0 = time.monotonic()
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=timeout) as r:
            r.read()
            code = r.status
    except Exception as e:  # timeouts, resets, 5xx
        code = getattr(e, "code", None) or type(e).__name__
    return (time.monotonic() - t0) * 1000, code


def model(name):
    path = os.path.join(CORPUS, "valid", name, "glTF-Binary", name + ".glb")
    with open(path, "rb") as f:
        return f.read()


def smuggle(binary, rows):
    key = "abuse-key-0123456789"
    srv = Server(binary, ["--workers=1", "--api_keys=" + key, "--max_body_bytes=8388608", "--max_input_bytes=8388608"])
    try:
        inner = b"GET /v1/openapi.json HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n" * 50000
        auth = f"Authorization: Bearer {key}\r\n".encode()
        cases = [
            ("415 (text/plain)", b"/v1/thumbnails", auth + b"Content-Type: text/plain\r\n", len(inner)),
            ("400 (bad parameter)", b"/v1/thumbnails?bogus=1", auth + b"Content-Type: model/gltf-binary\r\n", len(inner)),
            ("406 (Accept)", b"/v1/thumbnails", auth + b"Content-Type: model/gltf-binary\r\nAccept: text/html\r\n", len(inner)),
            ("413 (declared length)", b"/v1/thumbnails", auth + b"Content-Type: model/gltf-binary\r\n", 9 << 20),
            ("401 (no key)", b"/v1/thumbnails", b"Content-Type: model/gltf-binary\r\n", len(inner)),
        ]
        for name, target, headers, declared in cases:
            t0 = time.monotonic()
            got = raw(srv.port, b"POST " + target + b" HTTP/1.1\r\nHost: 127.0.0.1\r\n" + headers +
                      b"Content-Length: %d\r\n\r\n" % declared + inner, timeout=15)
            n = got.count(b"HTTP/1.1 ")
            status = got[9:12].decode(errors="replace")
            rows.append(("smuggle", name, f"{n} response(s), status {status}, smuggled answered: {n - 1}, "
                         f"closed after {(time.monotonic() - t0) * 1000:.0f} ms"))
    finally:
        srv.stop()


def nginx(binary, rows):
    """The smuggling payload through the shipped nginx config in front of one instance: how many
    smuggled `GET /metrics` reach the backend (nginx itself answers 404 for /metrics)."""
    import shutil
    import tempfile
    ngx = shutil.which("nginx") or "/usr/sbin/nginx"
    if not os.path.exists(ngx):
        rows.append(("nginx", "smuggling through deploy/nginx/bwthumb.conf", "skipped: nginx is not installed"))
        return
    srv = Server(binary, ["--workers=1"])
    tmp = tempfile.mkdtemp(prefix="bwthumb-abuse-")
    os.chmod(tmp, 0o755)
    listen = 18180
    try:
        conf = subprocess.check_output([sys.executable, os.path.join(ROOT, "tests", "deploy", "nginx_loopback.py"),
                                        "--conf", os.path.join(ROOT, "deploy", "nginx", "bwthumb.conf"), "--prefix", tmp,
                                        "--listen", str(listen), "--upstream", str(srv.port)], text=True).strip()
        subprocess.check_call([ngx, "-c", conf, "-p", tmp])
        time.sleep(0.5)
        inner = b"GET /metrics HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n" * 50000
        for ctype in (b"text/plain", b"model/gltf-binary"):
            got = raw(listen, b"POST /v1/thumbnails?" + (b"bogus=1" if ctype != b"text/plain" else b"size=32") +
                      b" HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: " + ctype + b"\r\nConnection: close\r\n"
                      b"Content-Length: %d\r\n\r\n" % len(inner) + inner, timeout=15)
            rows.append(("nginx", f"smuggled GET /metrics in a refused POST ({ctype.decode()}) through nginx",
                         f"client got {got.count(b'HTTP/1.1 ')} response(s), status {got[9:12].decode(errors='replace')}"))
        with urllib.request.urlopen(f"http://127.0.0.1:{srv.admin}/metrics", timeout=5) as r:
            text = r.read().decode()
        reached = sum(int(float(m.group(1))) for m in re.finditer(r'bwthumb_requests_total\{route="/metrics",status="\d+"\} (\S+)', text))
        rows.append(("nginx", "smuggled GET /metrics that reached the backend", str(reached)))
    finally:
        subprocess.call([ngx, "-c", os.path.join(tmp, "nginx.conf"), "-p", tmp, "-s", "stop"],
                        stderr=subprocess.DEVNULL)
        srv.stop()


def latency_probe(port, seconds, out, stop):
    end = time.monotonic() + seconds
    while time.monotonic() < end and not stop.is_set():
        out.append(get_ms(port, timeout=2.0))
        time.sleep(0.2)


def probe_under_load(srv, load_threads, stop):
    """Starts the load, then probes /healthz on both listeners for 14 s; returns their samples."""
    for t in load_threads:
        t.start()
    time.sleep(1.0)
    admin, main = [], []
    probes = [threading.Thread(target=latency_probe, args=(port, 14, out, stop))
              for port, out in ((srv.admin, admin), (srv.port, main))]
    for p in probes:
        p.start()
    for p in probes:
        p.join()
    stop.set()
    for t in load_threads:
        t.join()
    return admin, main


def summarise(samples):
    ok = [ms for ms, code in samples if code == 200]
    bad = len(samples) - len(ok)
    if not ok:
        return f"0 of {len(samples)} answered 200"
    return (f"{len(ok)} of {len(samples)} answered 200, p50 {statistics.median(ok):.1f} ms, "
            f"max {max(ok):.1f} ms" + (f", {bad} failed" if bad else ""))


def slow(binary, rows):
    srv = Server(binary, ["--workers=1"])
    try:
        stop = threading.Event()
        ended = {"408": 0, "closed": 0, "refused 503": 0, "open at end": 0}
        lock = threading.Lock()

        def slowloris():
            try:
                s = socket.create_connection(("127.0.0.1", srv.port), timeout=20)
            except OSError:
                with lock:
                    ended["closed"] += 1
                return
            s.settimeout(0.05)
            head = b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + b"a" * 100
            got = b""
            for ch in head:
                if stop.is_set():
                    break
                try:
                    s.send(bytes([ch]))
                except OSError:
                    break
                t_end = time.monotonic() + 1.0
                while time.monotonic() < t_end and not stop.is_set():
                    try:
                        d = s.recv(4096)
                        if not d:
                            break
                        got += d
                    except socket.timeout:
                        continue
                    except OSError:
                        break
                if got:
                    break
            with lock:
                if got.startswith(b"HTTP/1.1 408"):
                    ended["408"] += 1
                elif got.startswith(b"HTTP/1.1 503"):
                    ended["refused 503"] += 1
                elif stop.is_set():
                    ended["open at end"] += 1
                else:
                    ended["closed"] += 1
            s.close()

        threads = [threading.Thread(target=slowloris) for _ in range(200)]
        admin, main = probe_under_load(srv, threads, stop)
        rows.append(("slow", "/healthz on the admin listener, 200 slow sockets", summarise(admin)))
        rows.append(("slow", "/healthz on the main listener, 200 slow sockets", summarise(main)))
        rows.append(("slow", "how the 200 slow sockets ended", ", ".join(f"{k} {v}" for k, v in ended.items())))
    finally:
        srv.stop()


def keepalive(binary, rows):
    srv = Server(binary, ["--workers=2", "--cache_bytes=0"])
    try:
        body = model("Duck")
        stop = threading.Event()
        served = [0]
        codes = {}
        lock = threading.Lock()

        def uploader(i):
            import http.client
            c = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=30)
            k = 0
            while not stop.is_set():
                try:
                    c.request("POST", f"/v1/thumbnails?size=64&azimuth={(i * 7 + k) % 360}", body,
                              {"Content-Type": "model/gltf-binary"})
                    r = c.getresponse()
                    r.read()
                    with lock:
                        served[0] += 1
                        codes[r.status] = codes.get(r.status, 0) + 1
                except Exception:
                    c.close()
                    c = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=30)
                k += 1
            c.close()

        threads = [threading.Thread(target=uploader, args=(i,)) for i in range(40)]
        admin, main = probe_under_load(srv, threads, stop)
        rows.append(("keepalive", "/healthz on the admin listener, 40 keep-alive uploaders", summarise(admin)))
        rows.append(("keepalive", "/healthz on the main listener, 40 keep-alive uploaders", summarise(main)))
        rows.append(("keepalive", "uploads answered in 15 s", f"{served[0]} ({', '.join(f'{k}: {v}' for k, v in sorted(codes.items()))})"))
    finally:
        srv.stop()


def rss(binary, rows):
    srv = Server(binary, [])
    try:
        base = srv.status("VmRSS:")
        files = []
        for name in sorted(os.listdir(os.path.join(CORPUS, "valid"))):
            p = os.path.join(CORPUS, "valid", name, "glTF-Binary", name + ".glb")
            if os.path.exists(p):
                files.append(p)
        files = sorted(files, key=os.path.getsize)[-8:]
        bodies = [open(p, "rb").read() for p in files]

        def post(i):
            req = urllib.request.Request(f"http://127.0.0.1:{srv.port}/v1/thumbnails?size=256&azimuth={i}",
                                         data=bodies[i % len(bodies)], headers={"Content-Type": "model/gltf-binary"})
            try:
                urllib.request.urlopen(req, timeout=120).read()
            except Exception:
                pass

        threads = [threading.Thread(target=post, args=(i,)) for i in range(40)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        after = srv.status("VmRSS:")
        peak = srv.status("VmHWM:")
        time.sleep(3.0)
        idle = srv.status("VmRSS:")
        rows.append(("rss", "idle / after 40 uploads of the 8 largest corpus GLBs / 3 s later (peak)",
                     f"{base:.1f} / {after:.1f} / {idle:.1f} MiB (peak {peak:.1f} MiB)"))
    finally:
        srv.stop()


def roots(binary, rows):
    srv = Server(binary, ["--workers=1", "--deadline_ms=30000"])
    try:
        pos = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
        uri = "data:application/octet-stream;base64," + base64.b64encode(pos).decode()
        head = ('{"asset":{"version":"2.0"},"buffers":[{"uri":"' + uri + '","byteLength":36}],'
                '"bufferViews":[{"buffer":0,"byteLength":36}],'
                '"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",'
                '"min":[0,0,0],"max":[1,1,0]}],'
                '"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}],'
                '"scene":0,"scenes":[{"nodes":[')
        doc = (head + ",".join(["0"] * 7_000_000) + "]}]}").encode()
        before = srv.status("VmHWM:")
        t0 = time.monotonic()
        req = urllib.request.Request(f"http://127.0.0.1:{srv.port}/v1/thumbnails?size=64", data=doc,
                                     headers={"Content-Type": "model/gltf+json"})
        try:
            with urllib.request.urlopen(req, timeout=120) as r:
                status, detail = r.status, ""
        except urllib.error.HTTPError as e:
            status, detail = e.code, json.loads(e.read() or b"{}").get("code", "")
        secs = time.monotonic() - t0
        rows.append(("roots", f"scene with one root listed 7,000,000 times ({len(doc) / 1e6:.1f} MB)",
                     f"{status} {detail} after {secs:.2f} s, server peak RSS {before:.0f} -> "
                     f"{srv.status('VmHWM:'):.0f} MiB"))
    finally:
        srv.stop()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--server", default=os.path.join(ROOT, "build", "bin", "bwthumb-server"))
    ap.add_argument("--only", default="smuggle,nginx,slow,keepalive,rss,roots")
    a = ap.parse_args()
    rows = []
    for name in a.only.split(","):
        t0 = time.monotonic()
        globals()[name](a.server, rows)
        print(f"http-abuse: {name} done in {time.monotonic() - t0:.1f} s", file=sys.stderr)
    print("| scenario | measured | result |\n|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")


if __name__ == "__main__":
    main()
