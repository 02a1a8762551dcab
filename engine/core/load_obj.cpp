// SPDX-License-Identifier: GPL-3.0-or-later
// Wavefront OBJ -> MeshSoup (D-format-4): tinyobjloader (Debian libtinyobjloader-dev) parses from
// memory, behind a pre-scan that bounds what it will allocate: its intermediate structures cost up
// to ~20x the text of a face line, so the pre-scan counts statements and polygon corners and
// refuses, before the parse, models over the triangle limit or whose estimated parse memory
// exceeds the decoded-bytes budget. Triangulation is ours (a fan per polygon): tinyobjloader's
// reads vertex positions through unchecked indices. Material libraries are never opened.
#define TINYOBJLOADER_IMPLEMENTATION
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#endif
#include <tiny_obj_loader.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include <algorithm>
#include <istream>
#include <streambuf>
#include <string>

#include "format_loaders.h"
#include "soup_builder.h"

namespace bwthumb::engine::formats {
namespace {

constexpr ModelFormat kF = ModelFormat::kObj;

// Read-only stream buffer over borrowed bytes (no copy).
class MemoryBuffer : public std::streambuf {
 public:
  explicit MemoryBuffer(ByteView b) {
    char* p = const_cast<char*>(reinterpret_cast<const char*>(b.data()));
    setg(p, p, p + b.size());
  }
};

struct Scan {
  uint64_t vertices = 0;     // v statements
  uint64_t attributes = 0;   // vn, vt, vp statements
  uint64_t statements = 0;   // f, l, p, vw, t statements
  uint64_t corners = 0;      // their index tokens
  uint64_t triangles = 0;    // sum over faces of (corners - 2)
  uint64_t groups = 0;       // g, o statements
  uint64_t long_faces = 0;   // faces over 255 corners
};

bool blank(char c) {
  return c == ' ' || c == '\t';
}

// Lines as tinyobjloader splits them ('\n', '\r' or "\r\n"), words as it does (' ', '\t').
Scan prescan(std::string_view s) {
  Scan r;
  size_t pos = 0;
  while (pos < s.size()) {
    size_t end = pos;
    while (end < s.size() && s[end] != '\n' && s[end] != '\r') ++end;
    const std::string_view line = s.substr(pos, end - pos);
    pos = end + 1;
    size_t i = 0;
    while (i < line.size() && blank(line[i])) ++i;
    size_t k = i;
    while (k < line.size() && !blank(line[k])) ++k;
    const std::string_view key = line.substr(i, k - i);
    if (key.empty() || key[0] == '#') continue;
    if (key == "v") {
      ++r.vertices;
    } else if (key == "vn" || key == "vt" || key == "vp") {
      ++r.attributes;
    } else if (key == "g" || key == "o") {
      ++r.groups;
    } else if (key == "f" || key == "l" || key == "p" || key == "vw" || key == "t") {
      uint64_t words = 0;
      for (size_t j = k; j < line.size();) {
        while (j < line.size() && blank(line[j])) ++j;
        if (j >= line.size()) break;
        ++words;
        while (j < line.size() && !blank(line[j])) ++j;
      }
      ++r.statements;
      r.corners += words;
      if (key == "f") {
        if (words >= 3) r.triangles += words - 2;
        if (words > 255) ++r.long_faces;
      }
    }
  }
  return r;
}

}  // namespace

Result<MeshSoup> loadObj(ByteView bytes, const LoadOptions& options, const Limits& limits) {
  SoupBuilder soup(kF, limits, options.deadline);
  const Scan scan = prescan(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  if (scan.long_faces)
    return makeError(ErrorCode::kUnsupportedModel, "obj: faces with more than 255 vertices are not read");
  if (auto st = soup.expect(scan.triangles); !st) return std::move(st).error();
  // tinyobjloader's memory (rc10): ~48 bytes per v (positions, default colours, vector growth),
  // 24 per vn/vt, a heap-allocated face record plus output arrays per statement, a shape per group.
  const uint64_t estimate =
      scan.vertices * 48 + scan.attributes * 24 + scan.statements * 128 + scan.corners * 48 + scan.groups * 512;
  if (auto st = soup.charge(estimate, "parsing"); !st) return std::move(st).error();

  MemoryBuffer buffer(bytes);
  std::istream stream(&buffer);
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, err;
  // No MaterialReader: mtllib is ignored. No triangulation (ours is bounded), no default colours.
  if (!tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &stream, nullptr, false, false))
    return malformed(kF, "not a valid OBJ file (" + err.substr(0, 120) + ")");
  if (auto st = soup.tick(); !st) return std::move(st).error();
  if (options.deadline.expired())
    return makeError(ErrorCode::kDeadlineExceeded, "the thumbnail was not finished within the deadline",
                     "deadline passed while parsing OBJ");
  const uint64_t nv = attrib.vertices.size() / 3;
  soup.report().nodes_in_file = shapes.size();
  uint64_t skipped = 0;
  for (size_t s = 0; s < shapes.size(); ++s) {
    const auto& mesh = shapes[s].mesh;
    if (mesh.num_face_vertices.empty()) continue;
    // D-format-4: each object/group is a mesh instance; vertex ids are the file's vertex numbers
    // within the range the group uses.
    int64_t lo = INT64_MAX, hi = -1;
    for (const auto& idx : mesh.indices) {
      if (idx.vertex_index < 0 || static_cast<uint64_t>(idx.vertex_index) >= nv)
        return malformed(kF, "object '" + shapes[s].name.substr(0, 64) + "' refers to a vertex that does not exist");
      lo = std::min<int64_t>(lo, idx.vertex_index);
      hi = std::max<int64_t>(hi, idx.vertex_index);
    }
    MeshInstance inst;
    inst.node = static_cast<int32_t>(s);
    inst.mesh = static_cast<int32_t>(s);
    inst.node_name = shapes[s].name;
    inst.mesh_name = shapes[s].name;
    if (auto st = soup.beginInstance(std::move(inst), hi >= lo ? static_cast<uint64_t>(hi - lo + 1) : 1); !st)
      return std::move(st).error();
    size_t at = 0;
    for (const unsigned char n : mesh.num_face_vertices) {
      if (at + n > mesh.indices.size()) return malformed(kF, "inconsistent face table");
      if (n < 3) ++skipped;
      for (size_t j = 2; j < n; ++j) {
        const uint64_t v[3] = {static_cast<uint64_t>(mesh.indices[at].vertex_index),
                               static_cast<uint64_t>(mesh.indices[at + j - 1].vertex_index),
                               static_cast<uint64_t>(mesh.indices[at + j].vertex_index)};
        Vec3 c[3];
        uint64_t ids[3];
        for (int k = 0; k < 3; ++k) {
          c[k] = Vec3(attrib.vertices[v[k] * 3], attrib.vertices[v[k] * 3 + 1], attrib.vertices[v[k] * 3 + 2]);
          ids[k] = v[k] - static_cast<uint64_t>(lo);
        }
        if (auto st = soup.addTriangle(c, ids); !st) return std::move(st).error();
        if (auto st = soup.tick(); !st) return std::move(st).error();
      }
      at += n;
    }
  }
  if (skipped) soup.warn("obj: " + std::to_string(skipped) + " faces with fewer than 3 vertices ignored");
  return soup.finish();
}

}  // namespace bwthumb::engine::formats
