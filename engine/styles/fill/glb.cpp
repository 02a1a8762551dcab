// SPDX-License-Identifier: GPL-3.0-or-later
// Outputs of the fill style: the stylized model as binary glTF (tinygltf's writer) and as a
// MeshSoup for the B&W thumbnail pipeline.
#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <sstream>

#include "bwthumb/styles/fill/fill.h"
#include "core/gltf_write.h"

namespace bwthumb::engine::fill {
namespace {

struct NamedMesh {
  std::string name;
  const Mesh* mesh;
};

std::vector<NamedMesh> meshesOf(const Stylized& s) {
  std::vector<NamedMesh> out;
  if (s.printable) {
    out.push_back({"printable", &s.combined});
    return out;
  }
  for (size_t i = 0; i < s.segments.size(); ++i)
    out.push_back({"segment " + std::to_string(i) + " " +
                       std::string(patternName(s.segments[i].params.pattern)),
                   &s.segments[i].mesh});
  return out;
}

// Area-weighted vertex normals, unit length; a vertex without area gets +Z (the validator requires
// unit normals).
std::vector<Vec3f> vertexNormals(const Mesh& m) {
  std::vector<Vec3> acc(m.vertices.size(), Vec3{0, 0, 0});
  for (const auto& t : m.triangles) {
    const Vec3 a = m.vertices[t[0]].toDouble(), b = m.vertices[t[1]].toDouble(),
               c = m.vertices[t[2]].toDouble();
    const Vec3 n = cross(b - a, c - a);
    for (uint32_t v : t) acc[v] += n;
  }
  std::vector<Vec3f> out;
  out.reserve(acc.size());
  for (const auto& n : acc) {
    const double l = length(n);
    out.push_back(l > 1e-30 && std::isfinite(l) ? Vec3f::from(n / l) : Vec3f{0, 0, 1});
  }
  return out;
}

}  // namespace

Result<std::vector<uint8_t>> writeGlb(const Stylized& stylized, const GlbOptions& options) {
  tinygltf::Model gltf;
  gltf.asset.version = "2.0";
  gltf.asset.generator = options.generator;
  tinygltf::Buffer buffer;
  tinygltf::Material material;
  material.name = "fill";
  material.pbrMetallicRoughness.baseColorFactor = {0.8, 0.8, 0.8, 1.0};
  material.pbrMetallicRoughness.metallicFactor = 0.0;
  material.pbrMetallicRoughness.roughnessFactor = 0.8;
  gltf.materials.push_back(material);
  tinygltf::Scene scene;
  scene.name = "stylized";

  auto addView = [&](const void* data, size_t bytes, int target) {
    return appendBufferView(&gltf, &buffer, data, bytes, target);
  };

  for (const auto& named : meshesOf(stylized)) {
    tinygltf::Node node;
    node.name = named.name;
    const Mesh& m = *named.mesh;
    if (!m.triangles.empty() && !m.vertices.empty()) {
      tinygltf::Mesh mesh;
      mesh.name = named.name;
      tinygltf::Primitive prim;
      prim.mode = TINYGLTF_MODE_TRIANGLES;
      prim.material = 0;

      tinygltf::Accessor pos;
      pos.bufferView = addView(m.vertices.data(), m.vertices.size() * sizeof(Vec3f),
                               TINYGLTF_TARGET_ARRAY_BUFFER);
      pos.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
      pos.type = TINYGLTF_TYPE_VEC3;
      pos.count = m.vertices.size();
      std::vector<double> lo(3, 1e300), hi(3, -1e300);
      for (const auto& v : m.vertices) {
        const float c[3] = {v.x, v.y, v.z};
        for (int a = 0; a < 3; ++a) {
          lo[static_cast<size_t>(a)] = std::min(lo[static_cast<size_t>(a)], double(c[a]));
          hi[static_cast<size_t>(a)] = std::max(hi[static_cast<size_t>(a)], double(c[a]));
        }
      }
      pos.minValues = lo;
      pos.maxValues = hi;
      gltf.accessors.push_back(pos);
      prim.attributes["POSITION"] = static_cast<int>(gltf.accessors.size() - 1);

      if (options.normals) {
        const auto normals = vertexNormals(m);
        tinygltf::Accessor nrm;
        nrm.bufferView = addView(normals.data(), normals.size() * sizeof(Vec3f),
                                 TINYGLTF_TARGET_ARRAY_BUFFER);
        nrm.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
        nrm.type = TINYGLTF_TYPE_VEC3;
        nrm.count = normals.size();
        gltf.accessors.push_back(nrm);
        prim.attributes["NORMAL"] = static_cast<int>(gltf.accessors.size() - 1);
      }

      tinygltf::Accessor idx;
      idx.bufferView = addView(m.triangles.data(), m.triangles.size() * sizeof(m.triangles[0]),
                               TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
      idx.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
      idx.type = TINYGLTF_TYPE_SCALAR;
      idx.count = m.triangles.size() * 3;
      gltf.accessors.push_back(idx);
      prim.indices = static_cast<int>(gltf.accessors.size() - 1);

      mesh.primitives.push_back(prim);
      gltf.meshes.push_back(mesh);
      node.mesh = static_cast<int>(gltf.meshes.size() - 1);
    }
    gltf.nodes.push_back(node);
    scene.nodes.push_back(static_cast<int>(gltf.nodes.size() - 1));
  }
  gltf.scenes.push_back(scene);
  gltf.defaultScene = 0;
  if (!buffer.data.empty()) gltf.buffers.push_back(std::move(buffer));

  std::ostringstream stream;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&gltf, stream, false, true))
    return makeError(ErrorCode::kInternal, "the stylized model could not be written",
                     "tinygltf WriteGltfSceneToStream failed");
  const std::string bytes = stream.str();
  return std::vector<uint8_t>(bytes.begin(), bytes.end());
}

MeshSoup toSoup(const Stylized& stylized) {
  MeshSoup soup;
  const auto meshes = meshesOf(stylized);
  size_t vertex_ids = 0;
  std::vector<uint32_t> local;  // mesh vertex -> id within the current piece
  for (size_t i = 0; i < meshes.size(); ++i) {
    const Mesh& m = *meshes[i].mesh;
    // D-fill-15: each pattern piece (slab, ring, tube, Voronoi wall) is an instance of its own, so
    // the weld keeps the pieces apart and the B&W style sees one component per piece: its colours
    // and halos then separate slabs that hide each other.
    const std::vector<uint32_t>* pieces =
        !stylized.printable && i < stylized.segments.size() &&
                stylized.segments[i].piece_of_triangle.size() == m.triangles.size()
            ? &stylized.segments[i].piece_of_triangle
            : nullptr;
    uint32_t piece_count = 1;
    if (pieces)
      for (uint32_t p : *pieces) piece_count = std::max(piece_count, p + 1);
    std::vector<std::vector<uint32_t>> by_piece(piece_count);
    for (uint32_t t = 0; t < m.triangles.size(); ++t) by_piece[pieces ? (*pieces)[t] : 0].push_back(t);
    for (uint32_t p = 0; p < piece_count; ++p) {
      if (by_piece[p].empty() && piece_count > 1) continue;
      MeshInstance inst;
      inst.node = static_cast<int32_t>(i);
      inst.mesh = static_cast<int32_t>(i);
      inst.node_name = meshes[i].name;
      inst.mesh_name = piece_count > 1 ? meshes[i].name + " piece " + std::to_string(p) : meshes[i].name;
      const auto instance = static_cast<uint32_t>(soup.instances.size());
      soup.instances.push_back(inst);
      // Corner ids: one contiguous range per instance (the weld then needs no hashing).
      local.assign(m.vertices.size(), UINT32_MAX);
      uint32_t next = 0;
      for (uint32_t t : by_piece[p]) {
        for (uint32_t v : m.triangles[t]) {
          if (local[v] == UINT32_MAX) local[v] = next++;
          soup.positions.push_back(m.vertices[v]);
          soup.corner_ids.push_back(static_cast<uint32_t>(vertex_ids) + local[v]);
        }
        soup.triangles.push_back({instance, 0});
      }
      vertex_ids += next;
    }
  }
  soup.report.triangles_in_meshes = soup.triangles.size();
  soup.report.triangles_in_scene = soup.triangles.size();
  soup.report.nodes_in_file = meshes.size();
  soup.report.node_instances = soup.instances.size();
  soup.report.scenes_in_file = 1;
  return soup;
}

}  // namespace bwthumb::engine::fill
