// SPDX-License-Identifier: GPL-3.0-or-later
// Stage 1 for every input format: model bytes -> MeshSoup. Sniffs the format from the content
// (model_format.h, D-format-1) and dispatches to loadGltf or to the STL, OBJ, PLY, OFF or 3MF
// loader. Every loader keeps loadGltf's contract: no filesystem or network access, the limits
// (bytes, triangles, node instances, decoded bytes) checked before the allocations they bound,
// positions finite and within 1e16 (D-load-3), file winding kept (flipped under mirroring
// transforms), kDeadlineExceeded when options.deadline passes. Thread-safe (no shared state).
//
// How each format maps onto the soup (docs/decisions/formats.md D-format-*):
//   STL   one mesh instance per solid (binary: one); no vertex ids (the weld hashes positions).
//   OBJ   one instance per object/group (`o`, `g`), mesh index = its order; polygons fanned.
//   PLY   one instance; the `vertex` element's x, y, z and the `face` element's vertex_indices.
//   OFF   one instance; polygons fanned.
//   3MF   one instance per mesh object placed by a build item (through components, with their
//         transforms); mesh index = the object's resource id, so reused objects are congruent.
// LoadReport::format names the format read; its up axis convention is zUpByConvention(format).
#pragma once

#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/model_format.h"

namespace bwthumb::engine {

// Fails like loadGltf: kMalformedModel also when neither the content nor the hint names a format,
// kUnsupportedModel for a variant that is not read (binary OFF, PLY without faces, OBJ faces over
// 255 corners). ModelInput::resources
// are used by glTF only (OBJ material libraries are never read).
Result<MeshSoup> loadModel(const ModelInput& input, const LoadOptions& options, const Limits& limits);

}  // namespace bwthumb::engine
