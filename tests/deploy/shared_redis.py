#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Three bwthumb-server instances sharing one real redis-server on loopback (redis_url), end to end:

  1. result cache: a thumbnail rendered on A is answered by B and C from Redis (X-Cache: hit-shared,
     bwthumb_shared_cache_total{result="hit"}), byte-identical;
  2. models: a model PUT on A is listed and rendered by B (GET /v1/models/SHA, .../thumbnail.png);
  3. jobs: a job POSTed to A is visible on B and its result served by C; of several jobs posted to
     A at once, B and C run some (their bwthumb_jobs{status="done"} records); a DELETE on B cancels
     a job queued through A;
  4. redis-server SIGKILLed mid-run: every request still succeeds (local-only), each instance
     writes exactly ONE shared_store_down warning line, bwthumb_shared_store_up is 0, jobs still run;
  5. redis-server restarted on the same port: each instance writes one shared_store_up line,
     bwthumb_shared_store_up is 1 again, and a new result rendered on C is a hit-shared on A;
  6. the instance running a job (a 300k-triangle model) is SIGTERMed: it exits 0 and hands the
     job back, and another instance runs it to the end (a rolling update cancels no job).

    shared_redis.py --server build/bin/bwthumb-server [--keep]

redis-server runs without persistence in a temp dir on a free port of 127.0.0.1 and is killed at
the end, as are the servers. About 15 s. Exit 0 pass, 1 fail, 77 skip (no redis-server).
"""
import argparse
import hashlib
import json
import os
import pathlib
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

HERE = pathlib.Path(__file__).resolve().parent
GLB = "model/gltf-binary"


def skip(why):
    print(f"SKIP: {why}")
    sys.exit(77)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Failures:
    def __init__(self):
        self.items, self.passed = [], 0

    def check(self, ok, what):
        if ok:
            self.passed += 1
            print(f"ok: {what}")
        else:
            self.items.append(what)
            print(f"FAIL: {what}")
        return ok


def http(method, url, body=None, headers=None, timeout=30):
    """(status, headers dict lower-cased, body bytes); never raises on HTTP errors."""
    req = urllib.request.Request(url, data=body, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, {k.lower(): v for k, v in r.headers.items()}, r.read()
    except urllib.error.HTTPError as e:
        return e.code, {k.lower(): v for k, v in e.headers.items()}, e.read()


def metric(admin_url, name, labels=""):
    _, _, body = http("GET", admin_url + "/metrics")
    pat = re.compile(r"^" + re.escape(name) + (re.escape("{" + labels + "}") if labels else "") + r" (\S+)$", re.M)
    m = pat.search(body.decode())
    return float(m.group(1)) if m else None


class Redis:
    def __init__(self, binary, port, workdir):
        self.binary, self.port, self.dir, self.proc = binary, port, workdir, None

    def start(self):
        self.proc = subprocess.Popen(
            [self.binary, "--port", str(self.port), "--bind", "127.0.0.1", "--save", "", "--appendonly", "no",
             "--dir", str(self.dir), "--maxmemory", "64mb", "--maxmemory-policy", "volatile-lru"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 10
        while time.time() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=1) as s:
                    s.sendall(b"PING\r\n")
                    if s.recv(16).startswith(b"+PONG"):
                        return
            except OSError:
                time.sleep(0.05)
        raise SystemExit("redis-server did not start")

    def kill(self):
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait()


class Server:
    def __init__(self, binary, name, redis_port, workdir):
        self.name = name
        self.port, self.admin_port = free_port(), free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.admin = f"http://127.0.0.1:{self.admin_port}"
        self.err_path = workdir / f"{name}.stderr"
        self.proc = subprocess.Popen(
            [binary, f"--port={self.port}", f"--admin_port={self.admin_port}", "--workers=1", "--job_workers=1",
             f"--redis_url=redis://127.0.0.1:{redis_port}", "--redis_prefix=bwtest", "--log_requests=false"],
            stdout=subprocess.DEVNULL, stderr=open(self.err_path, "w"))

    def wait_ready(self):
        deadline = time.time() + 20
        while time.time() < deadline:
            try:
                if http("GET", self.admin + "/readyz", timeout=2)[0] == 200:
                    return
            except OSError:
                pass
            time.sleep(0.1)
        raise SystemExit(f"{self.name} did not become ready; stderr: {self.err_path.read_text()}")

    def stderr_events(self, event):
        n = 0
        for line in self.err_path.read_text(errors="replace").splitlines():
            try:
                if json.loads(line).get("event") == event:
                    n += 1
            except ValueError:
                pass
        return n

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def render(server, model, query):
    return http("POST", f"{server.url}/v1/thumbnails?{query}", model, {"Content-Type": GLB, "Accept": "image/png"})


def wait_job(server, job_id, states=("done", "failed", "cancelled"), timeout=60):
    deadline = time.time() + timeout
    while time.time() < deadline:
        st, _, body = http("GET", f"{server.url}/v1/jobs/{job_id}")
        if st == 200 and json.loads(body)["status"] in states:
            return json.loads(body)
        time.sleep(0.1)
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--server", required=True)
    ap.add_argument("--keep", action="store_true")
    args = ap.parse_args()
    redis_bin = shutil.which("redis-server") or ("/usr/bin/redis-server" if os.path.exists("/usr/bin/redis-server") else None)
    if not redis_bin:
        skip("redis-server is not installed (bash scripts/install-deps.sh --tests installs it)")
    if not os.access(args.server, os.X_OK):
        skip(f"{args.server} is not built")

    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bwthumb-shared-redis-"))
    model_path = tmp / "model.glb"
    subprocess.run([sys.executable, str(HERE / "make_model.py"), str(model_path)], check=True)
    model = model_path.read_bytes()
    f = Failures()
    redis = Redis(redis_bin, free_port(), tmp)
    servers = []
    try:
        redis.start()
        servers = [Server(args.server, n, redis.port, tmp) for n in ("A", "B", "C")]
        for s in servers:
            s.wait_ready()
        a, b, c = servers
        for s in servers:
            f.check(metric(s.admin, "bwthumb_shared_store_up") == 1, f"{s.name}: bwthumb_shared_store_up 1 at start")

        # 1. A result rendered on A is a hit on B and C.
        st, h, png_a = render(a, model, "size=64")
        f.check(st == 200 and h.get("x-cache") == "miss", f"A renders size=64: 200, X-Cache miss (got {st}, {h.get('x-cache')})")
        for s in (b, c):
            st, h, body = render(s, model, "size=64")
            f.check(st == 200 and h.get("x-cache") == "hit-shared" and body == png_a,
                    f"{s.name}: the same request is a shared hit, byte-identical (got {st}, {h.get('x-cache')})")
            f.check(metric(s.admin, "bwthumb_shared_cache_total", 'result="hit"') == 1,
                    f"{s.name}: bwthumb_shared_cache_total{{result=\"hit\"}} 1")
        st, h, _ = render(b, model, "size=64")
        f.check(h.get("x-cache") == "hit", f"B again: now a local hit (got {h.get('x-cache')})")

        # 2. A model PUT on A is served by B.
        sha = hashlib.sha256(model).hexdigest()
        st, _, _ = http("PUT", f"{a.url}/v1/models/{sha}", model, {"Content-Type": GLB})
        f.check(st == 201, f"PUT /v1/models/SHA on A: 201 (got {st})")
        st, _, body = http("GET", f"{b.url}/v1/models/{sha}")
        f.check(st == 200 and json.loads(body).get("bytes") == len(model), f"GET /v1/models/SHA on B: 200 (got {st})")
        st, h, body = http("GET", f"{b.url}/v1/models/{sha}/thumbnail.png?size=40")
        f.check(st == 200 and body[:8] == b"\x89PNG\r\n\x1a\n", f"GET .../thumbnail.png?size=40 on B: a PNG (got {st})")
        f.check(metric(b.admin, "bwthumb_shared_models_total", 'result="hit"') == 1, "B: bwthumb_shared_models_total{result=\"hit\"} 1")

        # 3. Jobs: POSTed to A, visible on B, result from C; several at once are run by B and C too.
        st, h, body = http("POST", f"{a.url}/v1/jobs?size=80", model, {"Content-Type": GLB, "Accept": "image/png"})
        f.check(st == 202, f"POST /v1/jobs on A: 202 (got {st})")
        job_id = json.loads(body)["id"] if st == 202 else "0" * 24
        done = wait_job(b, job_id)
        f.check(done is not None and done["status"] == "done" and done["progress"]["fraction"] == 1.0,
                f"GET /v1/jobs/ID on B: done with progress 1 (got {done and done['status']})")
        st, h, job_png = http("GET", f"{c.url}/v1/jobs/{job_id}/result")
        _, _, sync_png = render(c, model, "size=80")
        f.check(st == 200 and job_png == sync_png and h.get("etag") == (done or {}).get("etag"),
                f"GET /v1/jobs/ID/result on C: 200, the synchronous route's bytes and ETag (got {st})")
        before = {s.name: metric(s.admin, "bwthumb_jobs", 'status="done"') or 0 for s in servers}
        ids = []
        for i in range(6):
            st, _, body = http("POST", f"{a.url}/v1/jobs?size={300 + 20 * i}&resolution=1024", model,
                               {"Content-Type": GLB, "Accept": "image/png"})
            if st == 202:
                ids.append(json.loads(body)["id"])
        f.check(len(ids) == 6, f"6 jobs posted to A at once: 202 each (got {len(ids)})")
        ends = [wait_job(c, i) for i in ids]
        f.check(all(e and e["status"] == "done" for e in ends), "all 6 done, as seen from C")
        ran = {s.name: (metric(s.admin, "bwthumb_jobs", 'status="done"') or 0) - before[s.name] for s in servers}
        f.check(sum(ran.values()) == 6 and ran["B"] + ran["C"] >= 1,
                f"the 6 jobs ran on several instances (records per instance: {ran})")
        # Cancel through B a job queued through A: A's and the others' workers are kept busy first.
        busy = [http("POST", f"{s.url}/v1/jobs?size={600 + k}&resolution=2048", model, {"Content-Type": GLB, "Accept": "image/png"})
                for k, s in enumerate(servers * 2)]
        st, _, body = http("POST", f"{a.url}/v1/jobs?size=33", model, {"Content-Type": GLB, "Accept": "image/png"})
        victim = json.loads(body)["id"] if st == 202 else "0" * 24
        st, _, body = http("DELETE", f"{b.url}/v1/jobs/{victim}")
        f.check(st in (202, 204), f"DELETE /v1/jobs/ID on B of a job posted to A: {st}")
        end = wait_job(a, victim, timeout=60)
        f.check(end is not None and end["status"] == "cancelled", f"A sees it cancelled (got {end and end['status']})")
        for _, _, body in busy:
            try:
                wait_job(a, json.loads(body)["id"])
            except (ValueError, KeyError):
                pass

        # 4. redis-server dies mid-run: local-only, one warning each, requests still succeed.
        redis.kill()
        statuses = []
        for i in range(4):
            for s in servers:
                st, h, _ = render(s, model, f"size={50 + i}")
                statuses.append(st)
        f.check(all(x == 200 for x in statuses), f"12 renders with redis-server dead: all 200 (got {statuses})")
        st, _, body = http("POST", f"{b.url}/v1/jobs?size=90", model, {"Content-Type": GLB, "Accept": "image/png"})
        jd = wait_job(b, json.loads(body)["id"]) if st == 202 else None
        f.check(jd is not None and jd["status"] == "done", f"a job on B with redis-server dead: done locally (got {st})")
        st, _, _ = http("PUT", f"{c.url}/v1/models/{hashlib.sha256(model + b' ').hexdigest()}", model + b" ",
                        {"Content-Type": GLB})
        f.check(st in (200, 201, 400), f"PUT a model on C with redis-server dead: answered ({st})")
        for s in servers:
            f.check(metric(s.admin, "bwthumb_shared_store_up") == 0, f"{s.name}: bwthumb_shared_store_up 0")
            n = s.stderr_events("shared_store_down")
            f.check(n == 1, f"{s.name}: exactly one shared_store_down warning line (got {n})")

        # 5. redis-server is back: every instance reconnects and sharing resumes.
        redis.start()
        deadline = time.time() + 30
        while time.time() < deadline and not all(metric(s.admin, "bwthumb_shared_store_up") == 1 for s in servers):
            time.sleep(0.2)
        for s in servers:
            f.check(metric(s.admin, "bwthumb_shared_store_up") == 1, f"{s.name}: bwthumb_shared_store_up 1 again")
            f.check(s.stderr_events("shared_store_up") == 1, f"{s.name}: one shared_store_up line")
        st, h, png_c = render(c, model, "size=72")
        f.check(st == 200 and h.get("x-cache") == "miss", f"C renders size=72 after the restart: miss ({h.get('x-cache')})")
        st, h, body = render(a, model, "size=72")
        f.check(st == 200 and h.get("x-cache") == "hit-shared" and body == png_c,
                f"A: the same is a shared hit again ({h.get('x-cache')})")
        st, _, body = http("POST", f"{b.url}/v1/jobs?size=88", model, {"Content-Type": GLB, "Accept": "image/png"})
        jid = json.loads(body)["id"] if st == 202 else "0" * 24
        jd = wait_job(a, jid)
        f.check(jd is not None and jd["status"] == "done", "a job posted to B after the restart is seen done on A")

        # 6. SIGTERM of the instance running a job hands it back to the queue.
        dense_path = tmp / "dense.glb"
        subprocess.run([sys.executable, str(HERE / "make_dense_model.py"), str(dense_path), "300000"], check=True,
                       stdout=subprocess.DEVNULL)
        dense = dense_path.read_bytes()
        st, _, body = http("POST", f"{a.url}/v1/jobs?size=256&resolution=1024", dense,
                           {"Content-Type": GLB, "Accept": "image/png"})
        hid = json.loads(body)["id"] if st == 202 else "0" * 24
        owner = None
        deadline = time.time() + 30
        while owner is None and time.time() < deadline:
            for s in servers:
                if (metric(s.admin, "bwthumb_jobs", 'status="running"') or 0) >= 1:
                    owner = s
            time.sleep(0.05)
        f.check(owner is not None, f"the 300k-triangle job runs on {owner.name if owner else 'no instance'}")
        if owner:
            rest = [s for s in servers if s is not owner]
            done_before = sum(metric(s.admin, "bwthumb_jobs", 'status="done"') or 0 for s in rest)
            owner.proc.send_signal(signal.SIGTERM)
            try:
                rc = owner.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                rc = None
            f.check(rc == 0, f"{owner.name} drained and exited 0 after SIGTERM (got {rc})")
            other = next(s for s in servers if s is not owner)
            hd = wait_job(other, hid, timeout=120)
            f.check(hd is not None and hd["status"] == "done",
                    f"the job handed back by {owner.name} ends done on another instance (got {hd and hd['status']})")
            done_after = sum(metric(s.admin, "bwthumb_jobs", 'status="done"') or 0 for s in rest)
            f.check(done_after - done_before == 1, f"... and it ran there: one more done record on the others "
                                                   f"({done_before:.0f} -> {done_after:.0f})")
    finally:
        for s in servers:
            s.stop()
        redis.kill()
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"shared_redis: {f.passed} checks passed, {len(f.items)} failed")
    return 1 if f.items else 0


if __name__ == "__main__":
    sys.exit(main())
