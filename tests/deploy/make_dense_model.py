#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Writes a binary glTF (.glb) with about N triangles for heavy-model runs (the 1M-triangle async
job of docs/deploy.md): a UV sphere of radius 1 on a box pedestal, rings x segments chosen so that
at least N triangles, 32-bit indices, positions only. Standard library only.

    python3 tests/deploy/make_dense_model.py OUT.glb [N=1000000]
"""
import array
import json
import math
import struct
import sys


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    n = int(sys.argv[2]) if len(sys.argv) == 3 else 1_000_000
    rings = max(4, int(math.sqrt(n / 4)))
    segments = max(8, math.ceil((n - 12) / (2 * (rings - 1))))  # 2 x segments x (rings - 1) + 12 >= n
    pos = array.array("f")
    for r in range(rings + 1):
        theta = math.pi * r / rings
        y, s = math.cos(theta), math.sin(theta)
        for k in range(segments):
            phi = 2 * math.pi * k / segments
            pos.extend((s * math.cos(phi), 1.2 + y, s * math.sin(phi)))
    idx = array.array("I")
    for r in range(rings):
        a0, b0 = r * segments, (r + 1) * segments
        for k in range(segments):
            k1 = (k + 1) % segments
            if r > 0:
                idx.extend((a0 + k, a0 + k1, b0 + k))
            if r < rings - 1:
                idx.extend((a0 + k1, b0 + k1, b0 + k))
    base = len(pos) // 3  # pedestal: a box from (-0.6, 0, -0.6) to (0.6, 0.2, 0.6)
    for x in (-0.6, 0.6):
        for y in (0.0, 0.2):
            for z in (-0.6, 0.6):
                pos.extend((x, y, z))
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    for a, b, c, d in quads:
        idx.extend((base + a, base + b, base + c, base + a, base + c, base + d))
    if sys.byteorder != "little":
        pos.byteswap()
        idx.byteswap()
    pos_bytes, idx_bytes = pos.tobytes(), idx.tobytes()
    binary = pos_bytes + idx_bytes
    xs, ys, zs = pos[0::3], pos[1::3], pos[2::3]
    gltf = {
        "asset": {"version": "2.0", "generator": "bwthumb tests/deploy/make_dense_model.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(pos_bytes), "target": 34962},
            {"buffer": 0, "byteOffset": len(pos_bytes), "byteLength": len(idx_bytes), "target": 34963},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(pos) // 3, "type": "VEC3",
             "min": [min(xs), min(ys), min(zs)], "max": [max(xs), max(ys), max(zs)]},
            {"bufferView": 1, "componentType": 5125, "count": len(idx), "type": "SCALAR"},
        ],
    }
    js = json.dumps(gltf, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    with open(sys.argv[1], "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, total))
        f.write(struct.pack("<I4s", len(js), b"JSON") + js)
        f.write(struct.pack("<I4s", len(binary), b"BIN\0") + binary)
    print(f"{sys.argv[1]}: {len(idx) // 3} triangles, {len(pos) // 3} vertices, {total} bytes")


if __name__ == "__main__":
    main()
