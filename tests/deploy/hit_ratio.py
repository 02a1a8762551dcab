#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Cache hit ratio of a fixed, seeded request mix (tests/deploy/scale_out.sh, SCALE_OUT_MODE=shared).

    hit_ratio.py --port P --model M.glb --distinct 40 --requests 400 --clients 6 --seed 1 --salt azimuth=10 --out R.json

Builds a sequence of `requests` POST /v1/thumbnails requests over `distinct` parameter sets
(size=24..24+distinct-1, plus `salt`, so that two runs with different salts share no ETag), in a
seeded random order, and sends it with `clients` keep-alive connections taking the next request
from one shared cursor. Counts the X-Cache header of every answer (miss, hit, hit-shared); an
answer that is not 200 with a PNG body is a failure. The ideal hit ratio of the mix (one miss per
parameter set) is 1 - distinct / requests. Talks to 127.0.0.1 only. Standard library only.
"""
import argparse
import http.client
import json
import random
import threading
import time

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--model", required=True)
    ap.add_argument("--distinct", type=int, default=40)
    ap.add_argument("--requests", type=int, default=400)
    ap.add_argument("--clients", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--salt", default="azimuth=10")
    ap.add_argument("--label", default="")
    ap.add_argument("--out")
    args = ap.parse_args()
    with open(args.model, "rb") as f:
        body = f.read()
    rng = random.Random(args.seed)
    paths = [f"/v1/thumbnails?size={24 + rng.randrange(args.distinct)}&{args.salt}" for _ in range(args.requests)]
    seen = set(p for p in paths)
    lock = threading.Lock()
    cursor = [0]
    counts = {"miss": 0, "hit": 0, "hit-shared": 0, "failures": 0}
    statuses = {}

    def client():
        conn = http.client.HTTPConnection("127.0.0.1", args.port, timeout=60)
        while True:
            with lock:
                if cursor[0] >= len(paths):
                    break
                path = paths[cursor[0]]
                cursor[0] += 1
            kind = "failures"
            try:
                conn.request("POST", path, body, {"Content-Type": "model/gltf-binary", "Accept": "image/png"})
                r = conn.getresponse()
                data = r.read()
                status = r.status
                if status == 200 and data.startswith(PNG_MAGIC):
                    kind = r.getheader("X-Cache", "miss")
                    if kind not in counts:
                        kind = "failures"
                if r.getheader("Connection", "").lower() == "close":
                    conn.close()
                    conn = http.client.HTTPConnection("127.0.0.1", args.port, timeout=60)
            except (OSError, http.client.HTTPException):
                status = 0
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", args.port, timeout=60)
            with lock:
                counts[kind] += 1
                statuses[status] = statuses.get(status, 0) + 1
        conn.close()

    t0 = time.time()
    threads = [threading.Thread(target=client) for _ in range(args.clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    hits = counts["hit"] + counts["hit-shared"]
    result = {
        "label": args.label,
        "requests": len(paths),
        "distinct": len(seen),
        "seconds": round(time.time() - t0, 2),
        "statuses": {str(k): v for k, v in sorted(statuses.items())},
        **counts,
        "hit_ratio": hits / len(paths),
        "ideal_hit_ratio": 1 - len(seen) / len(paths),
    }
    print(f"{args.label or 'hit ratio'}: {len(paths)} requests over {len(seen)} parameter sets in {result['seconds']} s: "
          f"{counts['miss']} miss, {counts['hit']} local hit, {counts['hit-shared']} shared hit, "
          f"{counts['failures']} failures (statuses {result['statuses']}); hit ratio {result['hit_ratio']:.3f} (ideal {result['ideal_hit_ratio']:.3f})")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f)
    return 1 if counts["failures"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
