// SPDX-License-Identifier: GPL-3.0-or-later
// The model file formats the loader reads, their names, media types and extensions, and the
// content sniffing that picks a loader (docs/decisions/formats.md D-format-1, D-format-2). Pure functions.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

namespace bwthumb::engine {

enum class ModelFormat {
  kUnknown,
  kGltf,       // glTF 2.0 JSON (.gltf)
  kGlb,        // glTF 2.0 binary container (.glb)
  kStlBinary,  // STL, 80-byte header + uint32 count + 50 bytes per triangle
  kStlAscii,   // STL, "solid ... facet normal ... endsolid"
  kObj,        // Wavefront OBJ (geometry only; mtllib is ignored)
  kPlyAscii,   // PLY "format ascii 1.0"
  kPlyBinary,  // PLY "format binary_little_endian 1.0" / "binary_big_endian 1.0"
  kOff,        // Object File Format (OFF, COFF, NOFF, CNOFF, STOFF; ASCII)
  k3mf,        // 3D Manufacturing Format (OPC/ZIP package)
};

// Stable lower-case name: "gltf", "glb", "stl-binary", "stl-ascii", "obj", "ply-ascii",
// "ply-binary", "off", "3mf", "unknown".
const char* modelFormatName(ModelFormat format);

// True for the formats whose ecosystems model +Z up (STL and 3MF: 3D printing and CAD); glTF is +Y
// up by its specification; OBJ, PLY and OFF have no convention and are treated as +Y up.
bool zUpByConvention(ModelFormat format);

// What a media type (parameters ignored, case-insensitive) or a file name's extension says;
// kUnknown when it says nothing (application/octet-stream, no extension). A format that has an
// ASCII and a binary variant maps to either (the content decides): model/stl -> kStlBinary,
// .ply -> kPlyBinary.
ModelFormat modelFormatFromMediaType(std::string_view media_type);
ModelFormat modelFormatFromFileName(std::string_view file_name);

// The format of `bytes` by content (D-format-1): magic numbers first (glTF, PK\3\4, ply, OFF),
// then the binary STL size rule (84 + 50 n bytes), then the text forms (glTF JSON, ASCII STL,
// OBJ). `hint` (media type or extension) decides only what the content leaves open (a binary STL
// whose count does not match its size, bytes that are nothing recognisable): then the hinted
// format's loader reports what is wrong. kUnknown when neither content nor hint names a format.
// O(min(size, 64 KiB)).
ModelFormat sniffModelFormat(std::span<const uint8_t> bytes, ModelFormat hint = ModelFormat::kUnknown);

}  // namespace bwthumb::engine
