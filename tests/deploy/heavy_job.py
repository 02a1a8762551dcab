#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""One asynchronous job of a heavy model, its progress followed to the end (docs/deploy.md, "The
1M-triangle job"). POSTs MODEL to --post (an instance's base URL), polls GET /v1/jobs/ID on --poll
(another instance sharing Redis, or the same) every 0.2 s, and prints each change of stage with
the time since the POST, then the stage timings and the result's size. Exit 1 if the job does not
end done. Standard library only.

    heavy_job.py --post http://127.0.0.1:8080 [--poll http://127.0.0.1:8090] --model dense.glb \
        [--query 'size=256&format=png'] [--timeout 600]
"""
import argparse
import json
import time
import urllib.error
import urllib.request


def call(method, url, body=None, headers=None):
    req = urllib.request.Request(url, data=body, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--post", required=True)
    ap.add_argument("--poll")
    ap.add_argument("--model", required=True)
    ap.add_argument("--query", default="size=256&format=png")
    ap.add_argument("--timeout", type=float, default=600)
    args = ap.parse_args()
    poll = args.poll or args.post
    body = open(args.model, "rb").read()
    t0 = time.time()
    st, out = call("POST", f"{args.post}/v1/jobs?{args.query}", body, {"Content-Type": "model/gltf-binary"})
    if st != 202:
        print(f"POST /v1/jobs: {st} {out[:300]!r}")
        return 1
    job = json.loads(out)
    print(f"{time.time() - t0:7.2f} s  POST {args.post}: 202, job {job['id']} ({len(body)} bytes uploaded)")
    last = None
    while time.time() - t0 < args.timeout:
        st, out = call("GET", f"{poll}/v1/jobs/{job['id']}")
        rec = json.loads(out) if st == 200 else {"status": f"HTTP {st}", "progress": {}}
        p = rec.get("progress", {})
        now = (rec["status"], p.get("stage"), p.get("stages_done"))
        if now != last:
            print(f"{time.time() - t0:7.2f} s  GET {poll}: {rec['status']}, stage {p.get('stage') or '-'}, "
                  f"{p.get('stages_done', 0)} stages, fraction {p.get('fraction', 0):.3f}")
            last = now
        if rec["status"] in ("done", "failed", "cancelled"):
            break
        time.sleep(0.2)
    if rec["status"] != "done":
        print(f"the job ended {rec['status']}: {rec.get('problem')}")
        return 1
    st, result = call("GET", f"{poll}/v1/jobs/{job['id']}/result")
    print(f"{time.time() - t0:7.2f} s  GET /result: {st}, {len(result)} bytes")
    print("stage timings (ms): " + ", ".join(f"{k} {v:.0f}" for k, v in rec.get("timings_ms", {}).items()))
    return 0 if st == 200 else 1


if __name__ == "__main__":
    raise SystemExit(main())
