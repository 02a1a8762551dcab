// SPDX-License-Identifier: GPL-3.0-or-later
// Private pieces of the glTF loader (stage 1): the container/URI pre-pass that runs before
// tinygltf sees anything, and the Draco / meshopt decoders. Not part of the public interface.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "bwthumb/gltf_loader.h"
#include "bwthumb/result.h"

namespace bwthumb::engine::gltf {

// Where a buffer's bytes come from after the pre-pass.
struct BufferSource {
  enum class Kind { kResource, kGlbBin, kDataUri, kAbsent };
  Kind kind = Kind::kAbsent;
  ByteView bytes;            // kResource / kGlbBin: exactly byte_length bytes of caller memory
  uint64_t byte_length = 0;  // as declared in the file
  bool meshopt_fallback = false;
  std::string uri;  // as written (empty for the GLB BIN chunk)
};

// Result of the pre-pass: a rewritten JSON document that tinygltf may parse without any file
// access (external and GLB buffers are replaced by one-byte internal placeholders served by the
// in-memory callbacks, images and animations are removed), plus the real buffer bytes.
struct PreparedModel {
  std::string json;
  std::vector<BufferSource> buffers;
  std::vector<std::string> warnings;
};

// Splits GLB / reads JSON, checks the nesting depth, validates and resolves every buffer URI
// against input.resources. Fails with kMalformedModel, kMissingResource or kForbiddenUri.
Result<PreparedModel> prepareModel(const ModelInput& input);

// Primitive extension entry {"accessor": i} that carries the primitive's `indices` through
// tinygltf.
inline constexpr const char* kIndicesKey = "BWTHUMB_internal_indices";

// Name under which the pre-pass hands buffer `index` to tinygltf's (in-memory) file callbacks.
std::string internalBufferName(size_t index);

// Returns an empty string when `uri` (a non-data URI) is an acceptable relative reference, else
// the reason it is forbidden. Checks the URI as written and its percent-decoded form.
std::string forbiddenUriReason(std::string_view uri);

// Meshopt-decoded bufferView bytes (EXT_meshopt_compression), validated parameters.
struct MeshoptView {
  ByteView source;  // compressed bytes
  uint64_t count = 0;
  uint64_t stride = 0;
  std::string mode;    // ATTRIBUTES, TRIANGLES, INDICES
  std::string filter;  // NONE, OCTAHEDRAL, QUATERNION, EXPONENTIAL
};
// Decodes into count*stride bytes. Fails with kMalformedModel (bad parameters or corrupt data).
// The caller has checked count*stride against the decoded-bytes budget.
Result<std::vector<uint8_t>> decodeMeshopt(const MeshoptView& view, const std::string& what);

// A Draco-decoded triangle mesh: positions of the POSITION attribute, faces as point indices.
struct DracoMesh {
  std::vector<float> positions;   // 3 per point
  std::vector<uint32_t> indices;  // 3 per face
};
// Decodes `data` and extracts the attribute with unique id `position_id`. Fails with
// kMalformedModel on corrupt data or a missing attribute, kDecodedTooLarge when the decoded
// mesh exceeds `max_bytes`.
Result<DracoMesh> decodeDraco(ByteView data, int position_id, uint64_t max_bytes,
                              const std::string& what);

}  // namespace bwthumb::engine::gltf
