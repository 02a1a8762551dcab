#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Writes the hand-made hostile inputs of tests/fuzz/regressions/ (the fuzzers' own finds are
checked in as they were found, not generated here). Each one is a case the loader once crashed
on, hung on or had to learn to refuse (docs/decisions/load.md); FuzzRegressions.* replays every
file of a folder and fails when a folder holds none.

    python3 tests/fuzz/make_regressions.py          # rewrites the files below; they are committed
"""
import json
import pathlib
import struct

ROOT = pathlib.Path(__file__).resolve().parent / "regressions"


def put(target, name, data):
    path = ROOT / target / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode())


def gltf(doc):
    return json.dumps(doc, separators=(",", ":"))


def frame(model, resources=(), scene=None):
    """fuzz_input.h framing: the model plus named resources."""
    out = b"BWFZ" + bytes([0xFF if scene is None else scene & 0x7F])
    for name, data in [("", model)] + list(resources):
        name, data = name.encode(), data if isinstance(data, bytes) else data.encode()
        out += struct.pack("<I", len(name)) + name + struct.pack("<I", len(data)) + data
    return out


def triangle(**extra):
    """One triangle over an external buffer b.bin (36 bytes of float positions)."""
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 3,
                       "min": [0, 0, 0], "max": [1, 1, 0]}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "buffers": [{"uri": "b.bin", "byteLength": 36}],
    }
    doc.update(extra)
    return doc


BIN = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)


def glb(json_bytes, chunks=()):
    body = b""
    for kind, data, declared in [(b"JSON", json_bytes, None)] + list(chunks):
        pad = (-len(data)) % 4
        data += (b" " if kind == b"JSON" else b"\0") * pad
        body += struct.pack("<I", len(data) if declared is None else declared) + kind + data
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


EXPECTED = {
    "gltf/cyclic-nodes": "malformed_model",
    "gltf/data-uri-declares-a-terabyte": "malformed_model",
    "gltf/forbidden-parent-uri": "forbidden_uri",
    "gltf/json-nested-200-deep": "malformed_model",
    "gltf/scene-lists-one-root-25000-times": "too_many_nodes",
    "gltf/index-out-of-range": "malformed_model",
    "gltf/nan-and-huge-coordinates": "invalid_geometry",
    "gltf/required-unknown-extension": "unsupported_model",
    "prepass/glb-chunk-length-overflow": "malformed_model",
    "prepass/glb-two-json-chunks": "malformed_model",
    "prepass/glb-truncated-header": "malformed_model",
    "prepass/json-truncated": "malformed_model",
    "prepass/json-number-beyond-double": "malformed_model",
    "accessors/stride-and-offset-past-the-buffer": "malformed_model",
    "accessors/sparse-count-over-count": "malformed_model",
    "accessors/no-buffer-view-65535-vertices": "ok",
    "accessors/index-count-not-a-multiple-of-three": "malformed_model",
    "accessors/triangle-fan-of-mat4": "malformed_model",
    "meshopt/attributes-header-only": "malformed_model",
    "meshopt/octahedral-filter-odd-stride": "malformed_model",
    "meshopt/triangles-count-not-a-multiple-of-three": "malformed_model",
    "meshopt/indices-huge-count-few-bytes": "malformed_model",
}


def main():
    # gltf/ (fuzz_gltf framing): whole models with their resources.
    cyclic = triangle()
    cyclic["nodes"] = [{"mesh": 0, "children": [1]}, {"children": [0]}]
    put("gltf", "cyclic-nodes", frame(gltf(cyclic), [("b.bin", BIN)]))  # kMalformedModel (D-load-1)
    lie = triangle(buffers=[{"uri": "data:application/octet-stream;base64,AAAA", "byteLength": 10**12}])
    put("gltf", "data-uri-declares-a-terabyte", frame(gltf(lie)))  # refused before allocating (D-load-2)
    put("gltf", "forbidden-parent-uri",
        frame(gltf(triangle(buffers=[{"uri": "..%2Fsecret.bin", "byteLength": 36}])),
              [("../secret.bin", BIN)]))  # kForbiddenUri even when supplied (D-load-5)
    deep = "[" * 200 + "]" * 200
    put("gltf", "json-nested-200-deep", frame('{"asset":{"version":"2.0"},"extras":' + deep + "}"))
    refs = triangle()
    refs["scenes"] = [{"nodes": [0] * 25000}]  # over the fuzz limit of 20,000 node references (D-load-12)
    put("gltf", "scene-lists-one-root-25000-times", frame(gltf(refs), [("b.bin", BIN)]))
    oob = triangle()
    oob["accessors"].append({"bufferView": 1, "componentType": 5123, "type": "SCALAR", "count": 3})
    oob["bufferViews"].append({"buffer": 0, "byteLength": 6})
    oob["meshes"][0]["primitives"][0]["indices"] = 1
    put("gltf", "index-out-of-range", frame(gltf(oob), [("b.bin", struct.pack("<3H", 0, 1, 999) + b"\0" * 30)]))
    nan = struct.pack("<9f", 0, 0, 0, float("nan"), 0, 0, 0, 1e30, 0)
    put("gltf", "nan-and-huge-coordinates", frame(gltf(triangle()), [("b.bin", nan)]))  # D-load-3
    put("gltf", "required-unknown-extension",
        frame(gltf(triangle(extensionsRequired=["EXT_future_geometry"], extensionsUsed=["EXT_future_geometry"])),
              [("b.bin", BIN)]))  # kUnsupportedModel (D-load-4)

    # prepass/: model files alone (the container and JSON pre-pass, D-load-2).
    j = gltf(triangle(buffers=[{"byteLength": 36}])).encode()
    put("prepass", "glb-chunk-length-overflow", glb(j, [(b"BIN\0", BIN, 0xFFFFFFF0)]))
    put("prepass", "glb-two-json-chunks", glb(j, [(b"JSON", j, None)]))
    put("prepass", "glb-truncated-header", b"glTF\x02\x00\x00\x00\xff\xff")
    put("prepass", "json-truncated", '{"asset":')
    put("prepass", "json-number-beyond-double", '{"asset":{"version":"2.0"},"buffers":[{"byteLength":1e309}]}')

    # accessors/ (accessor_input.h: a 20-byte header, then the buffer).
    def accessor(position_type=0, flags=0, shape=2, stride=0, count=0, offset=0, index_type=2,
                 index_count=0, index_offset=0, sparse_count=0, sparse_index_type=2,
                 sparse_index_offset=0, sparse_value_offset=0, buffer=b""):
        return struct.pack("<BBBBHHBHHHBHH", position_type, flags, shape, stride, count, offset, index_type,
                           index_count, index_offset, sparse_count, sparse_index_type,
                           sparse_index_offset, sparse_value_offset) + buffer
    put("accessors", "stride-and-offset-past-the-buffer", accessor(flags=0x40, stride=252, count=65535, offset=65535, buffer=BIN))
    put("accessors", "sparse-count-over-count",
        accessor(flags=0x44, count=3, sparse_count=65535, sparse_index_offset=40000, buffer=BIN))
    put("accessors", "no-buffer-view-65535-vertices", accessor(flags=0x48, count=65535))  # zero-filled (D-load-6): loads; the model stage drops it
    put("accessors", "index-count-not-a-multiple-of-three",
        accessor(flags=0x42, count=3, index_type=5, index_count=65534, index_offset=3, buffer=BIN))
    put("accessors", "triangle-fan-of-mat4", accessor(flags=0x60, shape=6, count=5, buffer=BIN))

    # meshopt/ (part_inputs.h: mode, filter, stride, u32le count, compressed bytes).
    def meshopt(mode, filt, stride, count, data):
        return bytes([mode, filt, stride]) + struct.pack("<I", count) + data
    put("meshopt", "attributes-header-only", meshopt(0, 0, 16, 4096, b"\xa0" + b"\0" * 15))
    put("meshopt", "octahedral-filter-odd-stride", meshopt(0, 1, 6, 64, b"\xa0" + bytes(range(64))))
    put("meshopt", "triangles-count-not-a-multiple-of-three", meshopt(1, 0, 4, 7, b"\xe1" + b"\xff" * 40))
    put("meshopt", "indices-huge-count-few-bytes", meshopt(2, 0, 4, 1 << 22, b"\xd1\x00\x00"))

    # The outcome FuzzRegressions.* expects of each file above (errorCodeName, or "ok").
    (ROOT / "expected.tsv").write_text("# target/file<TAB>outcome; written by tests/fuzz/make_regressions.py\n" + "".join(
        f"{k}\t{v}\n" for k, v in sorted(EXPECTED.items())))


if __name__ == "__main__":
    main()
