// SPDX-License-Identifier: GPL-3.0-or-later
// Input format of fuzz_accessors, shared with the seed generator: a fixed 20-byte header that
// chooses the accessors' parameters, then the bytes of the one buffer. toGltf() writes the small
// .gltf JSON (one mesh, one node) that those parameters describe.
#pragma once

#include <cstdint>
#include <string>

namespace bwthumb::fuzz {

inline constexpr size_t kAccessorHeaderSize = 20;

struct AccessorHeader {
  uint8_t position_type = 0;  // componentType selector: float, short, ushort, byte, ubyte, uint, int
  uint8_t flags = 0;  // 1 normalized, 2 indices, 4 sparse, 8 no bufferView, 0x70 mode, 0x80 morph
  uint8_t position_shape = 2;  // SCALAR, VEC2, VEC3, VEC4, MAT2, MAT3, MAT4
  uint8_t stride = 0;          // POSITION bufferView byteStride (0: none)
  uint16_t count = 0, offset = 0;
  uint8_t index_type = 2;
  uint16_t index_count = 0, index_offset = 0;
  uint16_t sparse_count = 0;
  uint8_t sparse_index_type = 2;
  uint16_t sparse_index_offset = 0, sparse_value_offset = 0;
};

inline std::string encodeHeader(const AccessorHeader& h) {
  std::string out;
  auto u8 = [&](uint8_t v) { out.push_back(static_cast<char>(v)); };
  auto u16 = [&](uint16_t v) {
    u8(static_cast<uint8_t>(v & 0xff));
    u8(static_cast<uint8_t>(v >> 8));
  };
  u8(h.position_type), u8(h.flags), u8(h.position_shape), u8(h.stride), u16(h.count),
      u16(h.offset), u8(h.index_type), u16(h.index_count), u16(h.index_offset);
  u16(h.sparse_count), u8(h.sparse_index_type), u16(h.sparse_index_offset),
      u16(h.sparse_value_offset);
  return out;
}

inline AccessorHeader decodeHeader(const uint8_t* p) {
  auto u16 = [p](size_t at) { return static_cast<uint16_t>(p[at] | (p[at + 1] << 8)); };
  AccessorHeader h;
  h.position_type = p[0];
  h.flags = p[1];
  h.position_shape = p[2];
  h.stride = p[3];
  h.count = u16(4);
  h.offset = u16(6);
  h.index_type = p[8];
  h.index_count = u16(9);
  h.index_offset = u16(11);
  h.sparse_count = u16(13);
  h.sparse_index_type = p[15];
  h.sparse_index_offset = u16(16);
  h.sparse_value_offset = u16(18);
  return h;
}

// The .gltf JSON for `h` over a buffer of `buffer_bytes` bytes named "b.bin".
inline std::string toGltf(const AccessorHeader& h, size_t buffer_bytes) {
  static const int kTypes[] = {5126, 5122, 5123, 5120, 5121, 5125, 5124};
  static const char* const kShapes[] = {"SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"};
  const std::string len = std::to_string(buffer_bytes);
  std::string pos = "{\"componentType\":" + std::to_string(kTypes[h.position_type % 7]) +
                    ",\"type\":\"" + kShapes[h.position_shape % 7] +
                    "\",\"count\":" + std::to_string(h.count) +
                    ((h.flags & 1) ? ",\"normalized\":true" : "");
  if (!(h.flags & 8)) pos += ",\"bufferView\":0,\"byteOffset\":" + std::to_string(h.offset);
  if (h.flags & 4)
    pos += ",\"sparse\":{\"count\":" + std::to_string(h.sparse_count) +
           ",\"indices\":{\"bufferView\":1,\"byteOffset\":" + std::to_string(h.sparse_index_offset) +
           ",\"componentType\":" + std::to_string(kTypes[h.sparse_index_type % 7]) +
           "},\"values\":{\"bufferView\":1,\"byteOffset\":" + std::to_string(h.sparse_value_offset) +
           "}}";
  pos += "}";
  std::string accessors = "[" + pos;
  std::string prim = "{\"attributes\":{\"POSITION\":0},\"mode\":" + std::to_string((h.flags >> 4) & 7);
  if (h.flags & 2) {
    accessors += ",{\"bufferView\":1,\"componentType\":" + std::to_string(kTypes[h.index_type % 7]) +
                 ",\"type\":\"SCALAR\",\"count\":" + std::to_string(h.index_count) +
                 ",\"byteOffset\":" + std::to_string(h.index_offset) + "}";
    prim += ",\"indices\":1";
  }
  if (h.flags & 0x80) prim += ",\"targets\":[{\"POSITION\":0}]";
  prim += "}";
  accessors += "]";
  const std::string stride = h.stride ? ",\"byteStride\":" + std::to_string(h.stride) : "";
  return "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0]}],"
         "\"nodes\":[{\"mesh\":0}],\"meshes\":[{\"primitives\":[" + prim + "]" +
         ((h.flags & 0x80) ? ",\"weights\":[0.5]" : "") + "}],\"accessors\":" + accessors +
         ",\"bufferViews\":[{\"buffer\":0,\"byteLength\":" + len + stride +
         "},{\"buffer\":0,\"byteLength\":" + len + "}],\"buffers\":[{\"uri\":\"b.bin\","
         "\"byteLength\":" + len + "}]}";
}

}  // namespace bwthumb::fuzz
