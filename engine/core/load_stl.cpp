// SPDX-License-Identifier: GPL-3.0-or-later
// STL (binary and ASCII) -> MeshSoup (D-format-2, D-format-3). Own bounded code: the format is two
// pages long and no Debian library reads it from memory under limits.
#include <cstring>
#include <string>

#include "format_loaders.h"
#include "soup_builder.h"

namespace bwthumb::engine::formats {
namespace {

float readLeFloat(const uint8_t* p) {
  uint32_t u = static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 | static_cast<uint32_t>(p[2]) << 16 |
               static_cast<uint32_t>(p[3]) << 24;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

std::string headerName(std::string_view s) {
  std::string out;
  for (char c : s.substr(0, 80)) {
    if (c == '\0') break;
    out.push_back(static_cast<unsigned char>(c) < 0x20 ? '?' : c);
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

Result<MeshSoup> loadBinary(ByteView b, const LoadOptions& options, const Limits& limits) {
  SoupBuilder soup(ModelFormat::kStlBinary, limits, options.deadline);
  if (b.size() < 84) return malformed(ModelFormat::kStlBinary, "file is shorter than the 84-byte header");
  const uint64_t declared = static_cast<uint64_t>(b[80]) | static_cast<uint64_t>(b[81]) << 8 |
                            static_cast<uint64_t>(b[82]) << 16 | static_cast<uint64_t>(b[83]) << 24;
  const uint64_t present = (b.size() - 84) / 50;
  // D-format-2: the count must fit the bytes; trailing bytes are tolerated with a warning.
  if (declared > present)
    return malformed(ModelFormat::kStlBinary, "header declares " + std::to_string(declared) +
                                                  " triangles but the file holds " + std::to_string(present) +
                                                  " (truncated, or not an STL file)");
  if (84 + declared * 50 != b.size())
    soup.warn("stl: " + std::to_string(b.size() - 84 - declared * 50) + " bytes after the last triangle ignored");
  if (auto st = soup.expect(declared); !st) return std::move(st).error();
  MeshInstance inst;
  inst.node = 0;
  inst.mesh = 0;
  inst.mesh_name = headerName(std::string_view(reinterpret_cast<const char*>(b.data()), 80));
  if (auto st = soup.beginInstance(std::move(inst), 0); !st) return std::move(st).error();
  for (uint64_t t = 0; t < declared; ++t) {
    const uint8_t* p = b.data() + 84 + t * 50 + 12;  // after the facet normal
    Vec3 c[3];
    for (int k = 0; k < 3; ++k)
      c[k] = Vec3(readLeFloat(p + 12 * k), readLeFloat(p + 12 * k + 4), readLeFloat(p + 12 * k + 8));
    if (auto st = soup.addTriangle(c); !st) return std::move(st).error();
    if (auto st = soup.tick(); !st) return std::move(st).error();
  }
  soup.report().nodes_in_file = 1;
  return soup.finish();
}

Result<MeshSoup> loadAscii(ByteView b, const LoadOptions& options, const Limits& limits) {
  constexpr ModelFormat kF = ModelFormat::kStlAscii;
  SoupBuilder soup(kF, limits, options.deadline);
  TextCursor in(std::string_view(reinterpret_cast<const char*>(b.data()), b.size()));
  // A facet takes at least ~60 bytes ("facet normal 0 0 0 outer loop vertex 0 0 0 ... endfacet"):
  // promise what the bytes can hold at most, so the soup is reserved once.
  if (auto st = soup.expect(std::min<uint64_t>(b.size() / 60 + 1, limits.max_triangles)); !st)
    return std::move(st).error();
  auto expectWord = [&](std::string_view word) -> Status {
    const std::string_view t = in.token();
    if (t != word)
      return malformed(kF, "line " + std::to_string(in.line()) + ": expected '" + std::string(word) + "', found '" +
                               std::string(t.substr(0, 32)) + "'");
    return Ok{};
  };
  uint64_t solids = 0;
  while (true) {
    std::string_view t = in.token();
    if (t.empty()) break;
    if (t != "solid") {
      if (solids > 0) {
        soup.warn("stl: text after the last 'endsolid' ignored");
        break;
      }
      return malformed(kF, "expected 'solid'");
    }
    in.skipBlanks();
    MeshInstance inst;
    inst.node = static_cast<int32_t>(std::min<uint64_t>(solids, INT32_MAX));
    inst.mesh = inst.node;
    inst.mesh_name = headerName(in.restOfLine());
    inst.node_name = inst.mesh_name;
    if (auto st = soup.beginInstance(std::move(inst), 0); !st) return std::move(st).error();
    ++solids;
    while (true) {
      t = in.token();
      if (t == "endsolid") {
        in.restOfLine();
        break;
      }
      if (t.empty()) {
        soup.warn("stl: missing 'endsolid'");
        break;
      }
      if (t != "facet")
        return malformed(kF, "line " + std::to_string(in.line()) + ": expected 'facet' or 'endsolid'");
      if (auto st = expectWord("normal"); !st) return std::move(st).error();
      double n;
      for (int k = 0; k < 3; ++k)
        if (!in.number(&n)) return malformed(kF, "line " + std::to_string(in.line()) + ": bad facet normal");
      if (auto st = expectWord("outer"); !st) return std::move(st).error();
      if (auto st = expectWord("loop"); !st) return std::move(st).error();
      Vec3 c[3];
      int count = 0;
      while (true) {
        t = in.token();
        if (t == "endloop") break;
        if (t != "vertex") return malformed(kF, "line " + std::to_string(in.line()) + ": expected 'vertex' or 'endloop'");
        Vec3 v;
        if (!in.number(&v.x) || !in.number(&v.y) || !in.number(&v.z))
          return malformed(kF, "line " + std::to_string(in.line()) + ": bad vertex");
        // D-format-3: a loop of n > 3 vertices is a fan (some writers emit quads).
        if (count < 3) {
          c[count] = v;
        } else {
          c[1] = c[2];
          c[2] = v;
        }
        ++count;
        if (count >= 3)
          if (auto st = soup.addTriangle(c); !st) return std::move(st).error();
        if (auto st = soup.tick(); !st) return std::move(st).error();
      }
      if (count < 3) soup.warn("stl: facet with fewer than 3 vertices ignored");
      if (auto st = expectWord("endfacet"); !st) return std::move(st).error();
    }
  }
  soup.report().nodes_in_file = solids;
  return soup.finish();
}

}  // namespace

Result<MeshSoup> loadStl(ByteView bytes, ModelFormat format, const LoadOptions& options, const Limits& limits) {
  return format == ModelFormat::kStlAscii ? loadAscii(bytes, options, limits) : loadBinary(bytes, options, limits);
}

}  // namespace bwthumb::engine::formats
