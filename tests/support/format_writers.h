// SPDX-License-Identifier: GPL-3.0-or-later
// Test-only writers of the non-glTF input formats from a MeshSoup (world-space triangles): the
// format-parity test converts corpus models with them, the hostile-input tests start from their
// output. Positions are written exactly (binary float, or 9 significant digits in text, which
// round-trips a float). Instances become OBJ groups and 3MF objects with one build item each;
// STL, PLY and OFF hold one mesh.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bwthumb/core/gltf_loader.h"

namespace bwthumb::test {

std::vector<uint8_t> writeStlBinary(const engine::MeshSoup& soup);
std::vector<uint8_t> writeStlAscii(const engine::MeshSoup& soup);
std::vector<uint8_t> writeObj(const engine::MeshSoup& soup);
std::vector<uint8_t> writePly(const engine::MeshSoup& soup, bool binary, bool big_endian = false);
std::vector<uint8_t> writeOff(const engine::MeshSoup& soup);
// With `instance_transforms`, each build item carries a translation by (instance index, 0, 0)
// applied to positions shifted back by it, so that the loader's transform path is exercised while
// the world geometry stays the same.
std::vector<uint8_t> write3mf(const engine::MeshSoup& soup, bool instance_transforms = false);
// A ZIP archive of stored (uncompressed) entries, for hand-made 3MF packages.
std::vector<uint8_t> zipStored(const std::vector<std::pair<std::string, std::string>>& entries);
// The 3MF package around a 3D/3dmodel.model document.
std::vector<uint8_t> package3mf(const std::string& model_xml);

// A soup of `boxes` unit cubes side by side along x (one instance each), for synthetic tests.
engine::MeshSoup boxRowSoup(int boxes);

}  // namespace bwthumb::test
