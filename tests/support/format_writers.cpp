// SPDX-License-Identifier: GPL-3.0-or-later
#include "format_writers.h"

#include <zlib.h>

#include <cstdio>
#include <cstring>
#include <map>
#include <tuple>

namespace bwthumb::test {
namespace {

using engine::MeshSoup;
using engine::Vec3f;

void put32(std::vector<uint8_t>* out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void put16(std::vector<uint8_t>* out, uint16_t v) {
  out->push_back(static_cast<uint8_t>(v));
  out->push_back(static_cast<uint8_t>(v >> 8));
}
void putFloat(std::vector<uint8_t>* out, float f, bool big = false) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  if (big) u = __builtin_bswap32(u);
  put32(out, u);
}
std::string num(float f) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(f));
  return buf;
}
std::vector<uint8_t> bytes(const std::string& s) {
  return {s.begin(), s.end()};
}

// Shared vertices: corners with the same (instance, corner id), or every corner its own.
struct Indexed {
  std::vector<Vec3f> vertices;
  std::vector<uint32_t> corners;  // 3 per triangle
  std::vector<uint32_t> vertex_instance;
};
Indexed index(const MeshSoup& soup) {
  Indexed r;
  std::map<std::pair<uint32_t, uint32_t>, uint32_t> seen;
  for (size_t c = 0; c < soup.positions.size(); ++c) {
    const uint32_t inst = soup.triangles[c / 3].instance;
    if (!soup.corner_ids.empty()) {
      auto [it, fresh] = seen.emplace(std::make_pair(inst, soup.corner_ids[c]), static_cast<uint32_t>(r.vertices.size()));
      if (fresh) {
        r.vertices.push_back(soup.positions[c]);
        r.vertex_instance.push_back(inst);
      }
      r.corners.push_back(it->second);
    } else {
      r.corners.push_back(static_cast<uint32_t>(r.vertices.size()));
      r.vertices.push_back(soup.positions[c]);
      r.vertex_instance.push_back(inst);
    }
  }
  return r;
}

}  // namespace

std::vector<uint8_t> writeStlBinary(const MeshSoup& soup) {
  std::vector<uint8_t> out(80, 0);
  const char* header = "binary STL written by bwthumb tests";
  std::memcpy(out.data(), header, std::strlen(header));
  put32(&out, static_cast<uint32_t>(soup.triangles.size()));
  for (size_t t = 0; t < soup.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) putFloat(&out, 0);
    for (int k = 0; k < 3; ++k) {
      const Vec3f& p = soup.positions[t * 3 + k];
      putFloat(&out, p.x);
      putFloat(&out, p.y);
      putFloat(&out, p.z);
    }
    put16(&out, 0);
  }
  return out;
}

std::vector<uint8_t> writeStlAscii(const MeshSoup& soup) {
  std::string s = "solid test\n";
  for (size_t t = 0; t < soup.triangles.size(); ++t) {
    s += "  facet normal 0 0 0\n    outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const Vec3f& p = soup.positions[t * 3 + k];
      s += "      vertex " + num(p.x) + " " + num(p.y) + " " + num(p.z) + "\n";
    }
    s += "    endloop\n  endfacet\n";
  }
  s += "endsolid test\n";
  return bytes(s);
}

std::vector<uint8_t> writeObj(const MeshSoup& soup) {
  const Indexed ix = index(soup);
  std::string s = "# written by bwthumb tests\n";
  for (const auto& v : ix.vertices) s += "v " + num(v.x) + " " + num(v.y) + " " + num(v.z) + "\n";
  uint32_t current = UINT32_MAX;
  for (size_t t = 0; t < soup.triangles.size(); ++t) {
    if (soup.triangles[t].instance != current) {
      current = soup.triangles[t].instance;
      s += "o instance" + std::to_string(current) + "\n";
    }
    s += "f " + std::to_string(ix.corners[t * 3] + 1) + " " + std::to_string(ix.corners[t * 3 + 1] + 1) + " " +
         std::to_string(ix.corners[t * 3 + 2] + 1) + "\n";
  }
  return bytes(s);
}

std::vector<uint8_t> writePly(const MeshSoup& soup, bool binary, bool big_endian) {
  const Indexed ix = index(soup);
  std::string h = "ply\nformat ";
  h += binary ? (big_endian ? "binary_big_endian" : "binary_little_endian") : "ascii";
  h += " 1.0\ncomment written by bwthumb tests\nelement vertex " + std::to_string(ix.vertices.size()) +
       "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
       std::to_string(soup.triangles.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  std::vector<uint8_t> out = bytes(h);
  if (!binary) {
    std::string s;
    for (const auto& v : ix.vertices) s += num(v.x) + " " + num(v.y) + " " + num(v.z) + "\n";
    for (size_t t = 0; t < soup.triangles.size(); ++t)
      s += "3 " + std::to_string(ix.corners[t * 3]) + " " + std::to_string(ix.corners[t * 3 + 1]) + " " +
           std::to_string(ix.corners[t * 3 + 2]) + "\n";
    out.insert(out.end(), s.begin(), s.end());
    return out;
  }
  for (const auto& v : ix.vertices) {
    putFloat(&out, v.x, big_endian);
    putFloat(&out, v.y, big_endian);
    putFloat(&out, v.z, big_endian);
  }
  for (size_t t = 0; t < soup.triangles.size(); ++t) {
    out.push_back(3);
    for (int k = 0; k < 3; ++k) put32(&out, big_endian ? __builtin_bswap32(ix.corners[t * 3 + k]) : ix.corners[t * 3 + k]);
  }
  return out;
}

std::vector<uint8_t> writeOff(const MeshSoup& soup) {
  const Indexed ix = index(soup);
  std::string s = "OFF\n# written by bwthumb tests\n" + std::to_string(ix.vertices.size()) + " " +
                  std::to_string(soup.triangles.size()) + " 0\n";
  for (const auto& v : ix.vertices) s += num(v.x) + " " + num(v.y) + " " + num(v.z) + "\n";
  for (size_t t = 0; t < soup.triangles.size(); ++t)
    s += "3 " + std::to_string(ix.corners[t * 3]) + " " + std::to_string(ix.corners[t * 3 + 1]) + " " +
         std::to_string(ix.corners[t * 3 + 2]) + "\n";
  return bytes(s);
}

std::vector<uint8_t> zipStored(const std::vector<std::pair<std::string, std::string>>& entries) {
  std::vector<uint8_t> out, central;
  for (const auto& [name, data] : entries) {
    const uint32_t crc = static_cast<uint32_t>(
        crc32(0, reinterpret_cast<const Bytef*>(data.data()), static_cast<uInt>(data.size())));
    const auto offset = static_cast<uint32_t>(out.size());
    put32(&out, 0x04034b50);
    put16(&out, 20); put16(&out, 0); put16(&out, 0); put16(&out, 0); put16(&out, 0);
    put32(&out, crc); put32(&out, static_cast<uint32_t>(data.size())); put32(&out, static_cast<uint32_t>(data.size()));
    put16(&out, static_cast<uint16_t>(name.size())); put16(&out, 0);
    out.insert(out.end(), name.begin(), name.end());
    out.insert(out.end(), data.begin(), data.end());
    put32(&central, 0x02014b50);
    put16(&central, 20); put16(&central, 20); put16(&central, 0); put16(&central, 0); put16(&central, 0); put16(&central, 0);
    put32(&central, crc); put32(&central, static_cast<uint32_t>(data.size())); put32(&central, static_cast<uint32_t>(data.size()));
    put16(&central, static_cast<uint16_t>(name.size())); put16(&central, 0); put16(&central, 0);
    put16(&central, 0); put16(&central, 0); put32(&central, 0); put32(&central, offset);
    central.insert(central.end(), name.begin(), name.end());
  }
  const auto cd_offset = static_cast<uint32_t>(out.size());
  out.insert(out.end(), central.begin(), central.end());
  put32(&out, 0x06054b50);
  put16(&out, 0); put16(&out, 0);
  put16(&out, static_cast<uint16_t>(entries.size())); put16(&out, static_cast<uint16_t>(entries.size()));
  put32(&out, static_cast<uint32_t>(central.size())); put32(&out, cd_offset); put16(&out, 0);
  return out;
}

std::vector<uint8_t> package3mf(const std::string& model_xml) {
  const std::string types =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Types xmlns=\"http://schemas.openxmlformats.org/package/2006/"
      "content-types\"><Default Extension=\"rels\" ContentType=\"application/"
      "vnd.openxmlformats-package.relationships+xml\"/><Default Extension=\"model\" "
      "ContentType=\"application/vnd.ms-package.3dmanufacturing-3dmodel+xml\"/></Types>";
  const std::string rels =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Relationships xmlns=\"http://schemas.openxmlformats.org/package/"
      "2006/relationships\"><Relationship Target=\"/3D/3dmodel.model\" Id=\"rel0\" "
      "Type=\"http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel\"/></Relationships>";
  return zipStored({{"[Content_Types].xml", types}, {"_rels/.rels", rels}, {"3D/3dmodel.model", model_xml}});
}

std::vector<uint8_t> write3mf(const MeshSoup& soup, bool instance_transforms) {
  const Indexed ix = index(soup);
  std::string x =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<model unit=\"millimeter\" xml:lang=\"en-US\" "
      "xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\">\n<resources>\n";
  // One object per instance, its vertices renumbered from 0.
  std::map<uint32_t, std::vector<size_t>> tris_by_instance;
  for (size_t t = 0; t < soup.triangles.size(); ++t) tris_by_instance[soup.triangles[t].instance].push_back(t);
  std::string build = "<build>\n";
  int object = 1;
  for (const auto& [inst, tris] : tris_by_instance) {
    const float shift = instance_transforms ? static_cast<float>(inst) : 0.f;
    std::map<uint32_t, uint32_t> local;
    std::string verts, faces;
    for (size_t t : tris) {
      // 3MF requires three distinct vertex indices (lib3mf refuses the package otherwise); such
      // degenerate triangles are dropped by buildModel from every other format too.
      const uint32_t* g3 = &ix.corners[t * 3];
      if (g3[0] == g3[1] || g3[1] == g3[2] || g3[0] == g3[2]) continue;
      faces += "<triangle";
      for (int k = 0; k < 3; ++k) {
        const uint32_t g = ix.corners[t * 3 + k];
        auto [it, fresh] = local.emplace(g, static_cast<uint32_t>(local.size()));
        if (fresh) {
          const Vec3f& v = ix.vertices[g];
          verts += "<vertex x=\"" + num(v.x - shift) + "\" y=\"" + num(v.y) + "\" z=\"" + num(v.z) + "\"/>\n";
        }
        faces += std::string(" v") + static_cast<char>('1' + k) + "=\"" + std::to_string(it->second) + "\"";
      }
      faces += "/>\n";
    }
    x += "<object id=\"" + std::to_string(object) + "\" type=\"model\"><mesh><vertices>\n" + verts +
         "</vertices><triangles>\n" + faces + "</triangles></mesh></object>\n";
    build += "<item objectid=\"" + std::to_string(object) + "\"";
    if (instance_transforms) build += " transform=\"1 0 0 0 1 0 0 0 1 " + num(shift) + " 0 0\"";
    build += "/>\n";
    ++object;
  }
  x += "</resources>\n" + build + "</build>\n</model>\n";
  return package3mf(x);
}

MeshSoup boxRowSoup(int boxes) {
  MeshSoup s;
  static const int kFaces[12][3] = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                                    {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  for (int b = 0; b < boxes; ++b) {
    engine::MeshInstance inst;
    inst.node = b;
    inst.mesh = 0;
    s.instances.push_back(inst);
    const float x0 = 2.0f * static_cast<float>(b);
    const Vec3f c[8] = {{x0, 0, 0}, {x0 + 1, 0, 0}, {x0 + 1, 1, 0}, {x0, 1, 0},
                        {x0, 0, 1}, {x0 + 1, 0, 1}, {x0 + 1, 1, 1}, {x0, 1, 1}};
    for (const auto& f : kFaces) {
      for (int k = 0; k < 3; ++k) {
        s.positions.push_back(c[f[k]]);
        s.corner_ids.push_back(static_cast<uint32_t>(b * 8 + f[k]));
      }
      s.triangles.push_back({static_cast<uint32_t>(b), 0});
    }
  }
  return s;
}

}  // namespace bwthumb::test
