// SPDX-License-Identifier: GPL-3.0-or-later
// Input framings of fuzz_draco and fuzz_meshopt, shared with the regression test that replays
// their findings (tests/unit/fuzz_regression_test.cpp).
//   draco:   u32le max points, u32le max faces (each modulo 2^17), u8 POSITION id, Draco bytes
//   meshopt: u8 mode, u8 filter, u8 byteStride, u32le count, compressed bytes
#pragma once

#include <cstdint>
#include <optional>

#include "../../engine/core/gltf_internal.h"

namespace bwthumb::fuzz {

inline uint32_t readU32le(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 |
         static_cast<uint32_t>(p[2]) << 16 | static_cast<uint32_t>(p[3]) << 24;
}

// Borrows `data`.
inline std::optional<engine::gltf::DracoJob> dracoJob(const uint8_t* data, size_t size) {
  if (size < 9) return std::nullopt;
  engine::gltf::DracoJob job;
  job.max_points = readU32le(data) % (1u << 17);
  job.max_faces = readU32le(data + 4) % (1u << 17);
  job.position_id = data[8];
  job.data = engine::ByteView(data + 9, size - 9);
  job.what = "fuzz";
  return job;
}

// Borrows `data`. Views whose decoded size exceeds 64 MiB are dropped: the loader charges
// count * stride against max_decoded_bytes before decoding (64 MiB in the fuzz limits).
inline std::optional<engine::gltf::MeshoptView> meshoptView(const uint8_t* data, size_t size) {
  if (size < 7) return std::nullopt;
  static const char* const kModes[] = {"ATTRIBUTES", "TRIANGLES", "INDICES", "POINTS"};
  static const char* const kFilters[] = {"NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL", "X"};
  engine::gltf::MeshoptView v;
  v.mode = kModes[data[0] % 4];
  v.filter = kFilters[data[1] % 5];
  v.stride = data[2];
  v.count = readU32le(data + 3);
  v.source = engine::ByteView(data + 7, size - 7);
  if (v.count * v.stride > (64u << 20)) return std::nullopt;
  return v;
}

}  // namespace bwthumb::fuzz
