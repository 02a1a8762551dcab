// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `load`: glTF 2.0 bytes -> MeshSoup (world-space triangle soup).
//
// The loader never touches the filesystem or the network. External resources are handed in by the
// caller as a URI -> bytes map; a URI that is not supplied, contains "..", is absolute, or has a
// scheme other than data: is an error naming the URI. Images are never decoded or required.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "bwthumb/core/geometry.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/model_format.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

// Borrowed bytes: the caller keeps them alive for the duration of the call.
using ByteView = std::span<const uint8_t>;

struct ModelInput {
  ByteView model;                             // .glb or .gltf (JSON) bytes; format is sniffed
  std::map<std::string, ByteView> resources;  // external resources keyed by the URI exactly as
                                              // written in the model (and also its percent-decoded
                                              // form is accepted by the loader)
};

struct LoadOptions {
  std::optional<int> scene;  // glTF scene index; default: the file's `scene`, else 0
  Deadline deadline;         // Draco decoding is abandoned (kDeadlineExceeded) when it passes
  // loadModel only: what the media type or file extension says (modelFormatFromMediaType /
  // modelFormatFromFileName); the content decides where it can (D-format-1).
  ModelFormat format_hint = ModelFormat::kUnknown;
};

// Where one soup triangle came from.
struct TriangleSource {
  uint32_t instance = 0;   // index into MeshSoup::instances
  uint32_t primitive = 0;  // primitive index within the glTF mesh
};

// One placement of a glTF mesh in the scene: a node (times one EXT_mesh_gpu_instancing instance).
struct MeshInstance {
  int32_t node = -1;
  int32_t mesh = -1;
  int32_t gpu_instance = -1;  // index within EXT_mesh_gpu_instancing, -1 when not instanced
  std::string node_name;
  std::string mesh_name;
  Mat4 world;  // node world matrix (times instance TRS)
};

struct LoadReport {
  ModelFormat format = ModelFormat::kUnknown;  // the format that was read (its up-axis convention:
                                               // zUpByConvention)
  uint64_t triangles_in_meshes = 0;  // triangles counted once per glTF mesh (before instancing)
  uint64_t triangles_in_scene = 0;   // triangles emitted into the soup (after instancing)
  uint64_t nodes_in_file = 0;
  uint64_t node_instances = 0;  // node visits from the chosen scene; a node with
                                // EXT_mesh_gpu_instancing counts as its instance count
  int scene = 0;                // the scene that was loaded
  uint64_t scenes_in_file = 0;
  std::vector<std::string> extensions_used;
  std::vector<std::string> extensions_required;
  std::vector<std::string> warnings;  // human-readable, one line each, safe for clients;
                                      // deduplicated, at most 32 (docs/decisions/load.md D-load-9)
};

struct MeshSoup {
  std::vector<Vec3f> positions;           // world space, 3 consecutive entries per triangle
  std::vector<TriangleSource> triangles;  // one per triangle
  // Per corner (parallel to positions), or empty: a vertex id such that corners with equal ids have
  // bit-identical positions (the same accessor vertex of the same primitive and instance). Ids of
  // one instance form one contiguous range, in instance order. Lets the weld skip hashing.
  std::vector<uint32_t> corner_ids;
  std::vector<MeshInstance> instances;
  LoadReport report;

  size_t triangleCount() const { return triangles.size(); }
};

// Parses and flattens the model. Thread-safe (no shared state). Fails with kMalformedModel,
// kUnsupportedModel, kMissingResource, kForbiddenUri, kInvalidGeometry, kEmptyScene, or a limit
// code (kInputTooLarge, kTooManyTriangles, kTooManyNodes, kDecodedTooLarge), and with
// kInvalidParameter when options.scene does not exist. Limits are checked before the allocations
// they bound. Triangles keep the file's winding; under a mirroring world matrix (det < 0) two
// corners are swapped so that front faces stay front faces. Instances appear in depth-first scene
// order, soup triangles grouped by instance, then primitive, then file order. Tolerated spec
// violations and all other choices: docs/decisions/load.md D-load-1..9.
Result<MeshSoup> loadGltf(const ModelInput& input, const LoadOptions& options,
                          const Limits& limits);

// URIs of the buffers a .gltf JSON names (not images), in file order, without data: URIs, so that a
// front end (CLI) can read exactly those files. Fails with kMalformedModel when not parseable JSON.
// For .glb input returns the external buffer URIs of its JSON chunk.
// URIs are returned as written (use them as ModelInput::resources keys; percentDecode() gives the
// file name to open). Also fails with kForbiddenUri when a buffer URI is absolute, parent-relative
// or has a scheme, so that a front end never opens such a path. EXT_meshopt_compression fallback
// buffers are not listed: the loader never needs them.
Result<std::vector<std::string>> externalBufferUris(ByteView model);

// RFC 3986 percent-decoding ("Box%20With%20Spaces.bin" -> "Box With Spaces.bin"). Malformed
// escapes are kept literally. Pure function.
std::string percentDecode(std::string_view uri);

}  // namespace bwthumb::engine
