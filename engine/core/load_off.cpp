// SPDX-License-Identifier: GPL-3.0-or-later
// OFF (ASCII) -> MeshSoup (D-format-6). The paper's own corpus format: "OFF", vertex, face and edge
// counts, then vertices (x y z, extra columns such as colours ignored), then faces
// (n i0 .. i(n-1), trailing colour columns ignored), each polygon fanned. '#' starts a comment.
#include <string>
#include <vector>

#include "format_loaders.h"
#include "soup_builder.h"

namespace bwthumb::engine::formats {

Result<MeshSoup> loadOff(ByteView bytes, const LoadOptions& options, const Limits& limits) {
  constexpr ModelFormat kF = ModelFormat::kOff;
  SoupBuilder soup(kF, limits, options.deadline);
  TextCursor in(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  in.skipSpace(true);
  if (in.rest().starts_with("\xEF\xBB\xBF")) in.seek(in.pos() + 3);
  const std::string_view keyword = in.token(true);
  if (keyword.find('4') != std::string_view::npos || keyword.find('n') != std::string_view::npos)
    return makeError(ErrorCode::kUnsupportedModel, "off: only 3-dimensional OFF is read, not " + std::string(keyword));
  // The counts line; "OFF BINARY" is not read.
  {
    const size_t save = in.pos();
    if (in.token(true) == "BINARY") return makeError(ErrorCode::kUnsupportedModel, "off: binary OFF is not read");
    in.seek(save);
  }
  uint64_t nv = 0, nf = 0;
  if (!in.unsignedInt(&nv, true) || !in.unsignedInt(&nf, true))
    return malformed(kF, "expected the vertex and face counts after '" + std::string(keyword) + "'");
  in.restOfLine();  // the edge count (optional in practice, and ignored) and any comment
  // Every vertex takes at least 6 bytes ("0 0 0\n"), every face at least 8 ("3 0 1 2\n"): counts
  // the bytes cannot hold are refused before anything is allocated.
  const uint64_t left = bytes.size() - in.pos();
  if (nv > left / 6 || nf > left / 8 || nv * 6 + nf * 8 > left)
    return malformed(kF, "the header declares " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
                             " faces, more than the file can hold");
  if (auto st = soup.charge(nv * sizeof(Vec3), "the vertex table"); !st) return std::move(st).error();
  if (auto st = soup.expect(std::min(nf, limits.max_triangles)); !st) return std::move(st).error();
  std::vector<Vec3> vertices(static_cast<size_t>(nv));
  for (uint64_t i = 0; i < nv; ++i) {
    in.skipSpace(true);
    Vec3& v = vertices[static_cast<size_t>(i)];
    if (!in.number(&v.x) || !in.number(&v.y) || !in.number(&v.z))
      return malformed(kF, "line " + std::to_string(in.line()) + ": vertex " + std::to_string(i) + " is not 3 numbers");
    in.restOfLine();  // colours, normals, texture coordinates
    if (auto st = soup.tick(); !st) return std::move(st).error();
  }
  MeshInstance inst;
  inst.node = 0;
  inst.mesh = 0;
  if (auto st = soup.beginInstance(std::move(inst), std::max<uint64_t>(nv, 1)); !st) return std::move(st).error();
  uint64_t skipped = 0;
  for (uint64_t f = 0; f < nf; ++f) {
    uint64_t n = 0;
    if (!in.unsignedInt(&n, true))
      return malformed(kF, "line " + std::to_string(in.line()) + ": face " + std::to_string(f) + " has no vertex count");
    if (n > bytes.size()) return malformed(kF, "line " + std::to_string(in.line()) + ": face vertex count too large");
    uint64_t first = 0, prev = 0;
    for (uint64_t k = 0; k < n; ++k) {
      uint64_t idx = 0;
      if (!in.unsignedInt(&idx, true))
        return malformed(kF, "line " + std::to_string(in.line()) + ": face " + std::to_string(f) + " is truncated");
      if (idx >= nv)
        return malformed(kF, "line " + std::to_string(in.line()) + ": face " + std::to_string(f) +
                                 " refers to vertex " + std::to_string(idx) + " of " + std::to_string(nv));
      if (k == 0) first = idx;
      if (k >= 2) {
        const Vec3 c[3] = {vertices[first], vertices[prev], vertices[idx]};
        const uint64_t ids[3] = {first, prev, idx};
        if (auto st = soup.addTriangle(c, ids); !st) return std::move(st).error();
      }
      prev = idx;
      if (auto st = soup.tick(); !st) return std::move(st).error();
    }
    if (n < 3) ++skipped;
    in.skipBlanks();
    in.restOfLine();  // face colour
  }
  if (skipped) soup.warn("off: " + std::to_string(skipped) + " faces with fewer than 3 vertices ignored");
  soup.report().nodes_in_file = 1;
  return soup.finish();
}

}  // namespace bwthumb::engine::formats
