// SPDX-License-Identifier: GPL-3.0-or-later
// Writes a test::SceneDesc (scenes.h) as a glTF 2.0 file in one of several encodings, so that the
// loader can be checked against toSoup() without any corpus. Deterministic: the same scene and
// options always give the same bytes.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "bwthumb/core/gltf_loader.h"
#include "scenes.h"

namespace bwthumb::test {

enum class GltfEncoding {
  kSeparate,   // .gltf JSON + "scene.bin" returned in resources
  kEmbedded,   // .gltf with a base64 data: URI buffer
  kGlb,        // binary container with a BIN chunk
  kQuantized,  // glb; KHR_mesh_quantization normalized int16 positions, dequantised by node scale
  kDraco,      // .gltf + bin; KHR_draco_mesh_compression (16-bit position quantisation)
  kMeshopt,    // .gltf + bin; EXT_meshopt_compression with an uri-less fallback buffer
  kSparse,     // glb; POSITION as a sparse accessor over a base view with wrong odd vertices
  kSparseNoView,  // glb; POSITION as a sparse accessor without bufferView (zeros + substitutions)
};

enum class GltfIndices { kU8, kU16, kU32, kNone };
enum class GltfTopology { kTriangles, kStrips, kFans };

struct GltfWriteOptions {
  GltfEncoding encoding = GltfEncoding::kGlb;
  GltfIndices indices = GltfIndices::kU32;  // kU8 needs meshes with <= 255 vertices
  GltfTopology topology =
      GltfTopology::kTriangles;  // strips/fans: one primitive per edge-
                                 // sharing triangle pair (same triangles, rotated)
  bool interleaved = false;      // POSITION and a dummy NORMAL interleaved, byteStride 24
  bool matrices = false;         // node `matrix` instead of translation/rotation/scale
  bool gpu_instancing = false;   // nodes sharing a mesh become one EXT_mesh_gpu_instancing node
};

struct GltfFile {
  std::vector<uint8_t> model;
  std::map<std::string, std::vector<uint8_t>> resources;
  // Borrows this file's bytes: keep the GltfFile alive while the input is used.
  engine::ModelInput input() const;
};

// Writes the scene. Only the encodings' own limits apply (kU8: <= 255 vertices per mesh).
GltfFile writeGltf(const SceneDesc& scene, const GltfWriteOptions& options);

// Packs a JSON text and an optional BIN chunk into a GLB container (for hand-made test files).
std::vector<uint8_t> packGlb(const std::string& json, const std::vector<uint8_t>& bin);

// Standard base64 (with padding), for data: URIs in hand-made test files.
std::string base64Encode(const std::vector<uint8_t>& bytes);

// Splits an affine matrix without shear into translation, rotation quaternion (x,y,z,w) and
// scale (a mirrored matrix gets a negative x scale).
void decomposeTrs(const engine::Mat4& m, double t[3], double q[4], double s[3]);

}  // namespace bwthumb::test
