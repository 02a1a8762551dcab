#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""The work-queue backfill end to end: a real redis-server on loopback, two `bwthumb batch --queue`
workers, one of them SIGKILLed while it holds a model; every output must then exist and be
byte-identical to a one-process `bwthumb batch --list` run, and a rerun must render nothing.

    queue_backfill.py --cli build/bin/bwthumb --corpus ../shared/corpus [--subset] [--keep]

Models: every model of $CORPUS/valid (61 in 31 folders: every variant, so file names repeat across
folders; paths with spaces and non-ASCII) and one missing file (a recorded failure), at sizes
32,64 in PNG and SVG (about 30 s in all on the 2-core development host); --subset takes the 13
smallest folders (28 models). redis-server runs on a free port of 127.0.0.1, without persistence,
in a temp dir, and is killed at the end.
Exit 0 pass, 1 fail, 77 skip (no redis-server, no corpus).
"""
import argparse
import filecmp
import os
import pathlib
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

SUBSET = ["BoxMeshopt", "BoxInterleaved", "Cameras", "SimpleMeshes", "SimpleSparseAccessor",
          "TriangleWithoutIndices", "MeshPrimitiveModes", "MultipleScenes", "SimpleInstancing",
          "Unicode❤♻Test", "Box", "Box With Spaces", "AnimatedMorphCube"]
RENDER = ["--sizes", "32,64", "--formats", "png,svg"]
KEY = "bwthumb:test"


def skip(why):
    print(f"SKIP: {why}")
    sys.exit(77)


class Redis:
    """Just enough RESP for the test's own look-ups."""

    def __init__(self, port):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=10)
        self.buf = b""

    def _line(self):
        while b"\r\n" not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("redis closed the connection")
            self.buf += chunk
        line, self.buf = self.buf.split(b"\r\n", 1)
        return line

    def _reply(self):
        line = self._line()
        kind, rest = line[:1], line[1:]
        if kind in (b"+", b"-"):
            if kind == b"-":
                raise RuntimeError(rest.decode())
            return rest.decode()
        if kind == b":":
            return int(rest)
        if kind == b"$":
            n = int(rest)
            if n < 0:
                return None
            while len(self.buf) < n + 2:
                self.buf += self.sock.recv(65536)
            data, self.buf = self.buf[:n], self.buf[n + 2:]
            return data.decode()
        if kind == b"*":
            n = int(rest)
            return None if n < 0 else [self._reply() for _ in range(n)]
        raise RuntimeError(f"bad reply {line!r}")

    def __call__(self, *args):
        out = b"*%d\r\n" % len(args)
        for a in args:
            a = str(a).encode()
            out += b"$%d\r\n%s\r\n" % (len(a), a)
        self.sock.sendall(out)
        return self._reply()


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def tree(root):
    """Files under root, relative, without the .part temporaries (which must not exist anyway)."""
    return sorted(str(p.relative_to(root)) for p in pathlib.Path(root).rglob("*") if p.is_file())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", required=True, type=pathlib.Path)
    ap.add_argument("--corpus", type=pathlib.Path, default=os.environ.get("BWTHUMB_CORPUS", "../shared/corpus"))
    ap.add_argument("--subset", action="store_true", help="the 13 smallest folders only")
    ap.add_argument("--keep", action="store_true", help="keep the temp dir")
    args = ap.parse_args()
    redis_bin = shutil.which("redis-server")
    if not redis_bin:
        skip("redis-server is not installed (bash scripts/install-deps.sh --tests)")
    valid = args.corpus.resolve() / "valid"
    if not valid.is_dir():
        skip(f"no corpus at {valid}")
    folders = [valid / f for f in SUBSET if (valid / f).is_dir()] if args.subset else sorted(p for p in valid.iterdir() if p.is_dir())
    models = sorted(str(p) for f in folders for p in f.rglob("*") if p.suffix in (".glb", ".gltf") and p.is_file())
    if not models:
        skip("no models in the corpus")
    # One model that cannot be read: it must fail the same way in both runs and be recorded.
    missing = str(valid / "NoSuchModel" / "missing.glb")
    models.append(missing)
    failures = []

    def check(ok, what):
        print(("ok:   " if ok else "FAIL: ") + what)
        if not ok:
            failures.append(what)
        return ok

    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bwthumb-queue-"))
    procs = []
    try:
        (tmp / "models.txt").write_text("".join(m + "\n" for m in models), encoding="utf-8")
        port = free_port()
        redis = subprocess.Popen([redis_bin, "--port", str(port), "--bind", "127.0.0.1", "--save", "",
                                  "--appendonly", "no", "--dir", str(tmp)], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
        procs.append(redis)
        r = None
        for _ in range(100):
            try:
                r = Redis(port)
                if r("PING") == "PONG":
                    break
            except OSError:
                time.sleep(0.1)
        if not check(r is not None, f"redis-server up on 127.0.0.1:{port}"):
            return 1
        url = f"redis://127.0.0.1:{port}/{KEY}"
        cli = str(args.cli)

        t0 = time.time()
        ref = subprocess.run([cli, "batch", "--list", str(tmp / "models.txt"), "--root", str(valid), str(tmp / "ref"),
                              *RENDER], capture_output=True, text=True)
        t_ref = time.time() - t0
        print(f"one process: {len(models)} models in {t_ref:.1f} s, exit {ref.returncode}: {ref.stderr.strip().splitlines()[-1]}")
        ref_failed = sorted(line for line in ref.stderr.splitlines() if line.startswith("failed: "))

        push = subprocess.run([cli, "queue", "push", url, "--list", str(tmp / "models.txt"), "--root", str(valid)],
                              capture_output=True, text=True)
        check(push.returncode == 0 and r("LLEN", KEY) == len(models), f"queue push: {push.stderr.strip()}")

        def worker(name, log):
            p = subprocess.Popen([cli, "batch", "--queue", url, "--root", str(valid), str(tmp / "out"), *RENDER,
                                  "-j", "1", "--worker-id", name, "--lease-seconds", "2", "--progress-every", "1"],
                                 stdout=subprocess.DEVNULL, stderr=open(tmp / log, "w"))
            procs.append(p)
            return p

        t0 = time.time()
        a = worker("a", "a.log")
        b = worker("b", "b.log")
        # SIGKILL a while it holds a model and after it has finished at least one.
        held = []
        deadline = time.time() + 300
        while time.time() < deadline and a.poll() is None:
            finished = (tmp / "a.log").read_text(encoding="utf-8").count("batch: ")
            held = r("LRANGE", f"{KEY}:processing:a", 0, -1)
            if finished >= 2 and held:  # the start line and one progress line
                break
            time.sleep(0.02)
        killed = a.poll() is None and bool(held)
        if killed:
            a.send_signal(signal.SIGKILL)
            a.wait()
        check(killed, f"worker a SIGKILLed while holding {held}")
        b_rc = b.wait(timeout=600)
        t_queue = time.time() - t0
        b_log = (tmp / "b.log").read_text(encoding="utf-8")
        print(f"queue: worker b exit {b_rc} after {t_queue:.1f} s: {b_log.strip().splitlines()[-1]}")
        check(b_rc == 0, "the surviving worker drains the queue and exits 0")
        check(r("LLEN", KEY) == 0, "the queue is empty")
        check(r("LLEN", f"{KEY}:processing:a") == 0, "the killed worker's models were taken back (reaped)")
        check(r("LLEN", f"{KEY}:processing:b") == 0, "the surviving worker holds nothing")
        check(r("SMEMBERS", f"{KEY}:workers") == [], "no worker is registered any more")
        failed = r("HGETALL", f"{KEY}:failed")
        check(len(ref_failed) >= 1 and len(failed) // 2 == len(ref_failed) and missing in failed,
              f"failures recorded in {KEY}:failed as in the one-process run ({failed})")
        status = subprocess.run([cli, "queue", "status", url], capture_output=True, text=True)
        check(status.returncode == 0 and "pending 0\nprocessing 0\n" in status.stdout and
              f"failed: {missing}: " in status.stdout, f"bwthumb queue status lists the failure ({status.stdout.strip()})")

        ref_files, out_files = tree(tmp / "ref"), tree(tmp / "out")
        check(not [f for f in out_files if ".part" in f], "no temporaries left")
        check(ref_files == out_files, f"the same {len(ref_files)} files as one process "
                                      f"(missing {sorted(set(ref_files) - set(out_files))[:5]}, extra {sorted(set(out_files) - set(ref_files))[:5]})")
        differ = [f for f in ref_files if f in out_files and not filecmp.cmp(tmp / "ref" / f, tmp / "out" / f, shallow=False)]
        check(not differ, f"every output and manifest byte-identical to one process ({len(differ)} differ: {differ[:5]})")
        outputs = [f for f in ref_files if not f.endswith(".manifest.json")]
        check(len(outputs) >= 4 * (len(models) - len(ref_failed)), f"{len(outputs)} outputs for {len(models)} models")

        # A rerun renders nothing: every manifest matches.
        subprocess.run([cli, "queue", "push", url, "--list", str(tmp / "models.txt"), "--root", str(valid)],
                       capture_output=True, check=True)
        c = worker("c", "c.log")
        c_rc = c.wait(timeout=300)
        c_last = (tmp / "c.log").read_text(encoding="utf-8").strip().splitlines()[-1]
        print(f"rerun: {c_last}")
        check(c_rc == 0 and c_last.startswith(f"batch: 0 done, {len(ref_failed)} failed, {len(models) - len(ref_failed)} skipped"),
              "a rerun renders nothing (only failed models are tried again)")
        print(f"figures: {len(models)} models, one process {t_ref:.1f} s, two queue workers (one killed) {t_queue:.1f} s")
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"queue_backfill: {len(failures)} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
