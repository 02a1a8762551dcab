// SPDX-License-Identifier: GPL-3.0-or-later
// Private pieces of the glTF loader (stage `load`): the container/URI pre-pass that runs before
// tinygltf sees anything, and the Draco / meshopt decoders. Not part of the public interface.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/result.h"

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
// against input.resources. Before the JSON document is built, one streaming pass counts node
// references (every entry of every scene's `nodes` and every node's `children`) and the objects
// tinygltf would hold: more references or nodes than limits.max_nodes fail with kTooManyNodes,
// objects whose tinygltf form exceeds 64 MiB + 8x the JSON size with kDecodedTooLarge (D-load-12).
// Members the loader never reads (extras, materials, textures, cameras, skins, ...) are skipped
// while parsing, unread extensions dropped after.
// Fails with kMalformedModel, kMissingResource or kForbiddenUri otherwise.
Result<PreparedModel> prepareModel(const ModelInput& input, const Limits& limits);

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

// One KHR_draco_mesh_compression primitive, with what its glTF accessors declare it decodes to.
struct DracoJob {
  ByteView data;             // the compressed bufferView
  int position_id = 0;       // Draco unique id of the POSITION attribute
  uint64_t max_points = 0;   // the POSITION accessor's count
  uint64_t max_faces = 0;    // triangles of the indices accessor (count / 3)
  std::string what;          // "mesh M primitive P", for messages
};

// The counts a Draco bitstream declares before its entropy-coded data (bitstream 2.2: header,
// then the sequential or Edgebreaker connectivity header). `counts_known` is false for other
// versions and when metadata precedes the connectivity: then only the decode itself checks them.
struct DracoHeader {
  uint8_t major = 0, minor = 0;
  uint8_t encoder_type = 0;  // 0 point cloud, 1 triangle mesh
  uint8_t method = 0;        // 0 sequential, 1 Edgebreaker
  bool counts_known = false;
  uint64_t vertices = 0;  // sequential: points; Edgebreaker: connectivity vertices (<= points)
  uint64_t faces = 0;
};
// Parses the header from the bytes (O(1)); fails with kMalformedModel when it is not a Draco
// triangle mesh.
Result<DracoHeader> readDracoHeader(ByteView data, const std::string& what);

// CPU time one isolated decode of `jobs` may use: 20 ms + 2 us per declared point and face +
// 0.5 us per compressed byte (about 10x what libdraco 1.5.5 needs on the corpus; D-load-11).
std::chrono::nanoseconds dracoCpuBudget(const std::vector<DracoJob>& jobs);

// Checks every job's header against its accessors (more faces or vertices than they declare:
// kMalformedModel), then decodes all jobs in one child process (isolated_run.h) that is killed
// when it passes dracoCpuBudget(jobs) or the deadline. Results are in job order, each with at most
// max_points points and max_faces faces, every face index < its point count. Fails with
// kMalformedModel (corrupt data, a missing or non-3-component POSITION, over its CPU budget or
// memory allowance, decoder crash), kDeadlineExceeded, or kDecodedTooLarge (no memory for the
// result mapping). The caller has charged the declared sizes against the decoded-bytes budget.
Result<std::vector<DracoMesh>> decodeDraco(const std::vector<DracoJob>& jobs,
                                           const Deadline& deadline);

}  // namespace bwthumb::engine::gltf
