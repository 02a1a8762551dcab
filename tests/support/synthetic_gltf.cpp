// SPDX-License-Identifier: GPL-3.0-or-later
#include "synthetic_gltf.h"

#include <draco/compression/encode.h>
#include <draco/mesh/mesh.h>
#include <meshoptimizer.h>

#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace bwthumb::test {

using engine::Mat4;
using engine::Vec3;
using nlohmann::json;

namespace {

constexpr int kUByte = 5121, kShort = 5122, kUShort = 5123, kUInt = 5125, kFloat = 5126;

struct Blob {
  std::vector<uint8_t> bytes;
  size_t append(const void* data, size_t n) {
    while (bytes.size() % 4) bytes.push_back(0);
    const size_t at = bytes.size();
    bytes.resize(at + n);
    if (n) std::memcpy(bytes.data() + at, data, n);
    return at;
  }
};

class Writer {
 public:
  json doc = json::object();
  Blob bin;

  int view(const void* data, size_t n, int stride = 0, int target = 0) {
    const size_t at = bin.append(data, n);
    json v = {{"buffer", 0}, {"byteOffset", at}, {"byteLength", n}};
    if (stride) v["byteStride"] = stride;
    if (target) v["target"] = target;
    doc["bufferViews"].push_back(v);
    return static_cast<int>(doc["bufferViews"].size()) - 1;
  }
  int accessor(json a) {
    doc["accessors"].push_back(std::move(a));
    return static_cast<int>(doc["accessors"].size()) - 1;
  }
};

json minMax(const std::vector<float>& p, bool want_max) {
  float r[3] = {p[0], p[1], p[2]};
  for (size_t i = 0; i < p.size(); ++i)
    r[i % 3] = want_max ? std::max(r[i % 3], p[i]) : std::min(r[i % 3], p[i]);
  return json::array({r[0], r[1], r[2]});
}

// Corner lists per primitive (in file order) for the chosen topology.
std::vector<std::vector<uint32_t>> primitiveLists(const SceneMesh& m, GltfTopology topo) {
  std::vector<std::vector<uint32_t>> out;
  if (topo == GltfTopology::kTriangles) {
    out.emplace_back();
    for (const auto& t : m.triangles) out.back().insert(out.back().end(), t.begin(), t.end());
    return out;
  }
  for (size_t i = 0; i < m.triangles.size();) {
    const auto& a = m.triangles[i];
    if (i + 1 < m.triangles.size()) {
      const auto& b = m.triangles[i + 1];
      if (b[0] == a[0] && b[1] == a[2]) {  // (a0,a1,a2),(a0,a2,d): share edge a0-a2
        if (topo == GltfTopology::kStrips)
          out.push_back({a[1], a[2], a[0], b[2]});
        else
          out.push_back({a[0], a[1], a[2], b[2]});
        i += 2;
        continue;
      }
    }
    out.push_back({a[0], a[1], a[2]});
    ++i;
  }
  return out;
}

int modeOf(GltfTopology t) {
  return t == GltfTopology::kTriangles ? 4 : t == GltfTopology::kStrips ? 5 : 6;
}

// Uniform dequantisation transform T(center) * S(half) of a mesh's bounding box.
Mat4 quantFrame(const SceneMesh& m, Vec3* center, double* half) {
  engine::Aabb box;
  for (const auto& p : m.positions) box.extend(p);
  *center = box.center();
  const Vec3 e = box.extent() * 0.5;
  *half = std::max({e.x, e.y, e.z, 1e-12});
  return translation(*center) * scaling({*half, *half, *half});
}

int writeIndices(Writer& w, const std::vector<uint32_t>& list, GltfIndices type) {
  int comp = kUInt;
  std::vector<uint8_t> raw;
  for (uint32_t v : list) {
    if (type == GltfIndices::kU8) {
      if (v > 255) throw std::runtime_error("kU8 indices need <= 255 vertices");
      raw.push_back(static_cast<uint8_t>(v));
      comp = kUByte;
    } else if (type == GltfIndices::kU16) {
      const auto s = static_cast<uint16_t>(v);
      raw.insert(raw.end(), reinterpret_cast<const uint8_t*>(&s),
                 reinterpret_cast<const uint8_t*>(&s) + 2);
      comp = kUShort;
    } else {
      raw.insert(raw.end(), reinterpret_cast<const uint8_t*>(&v),
                 reinterpret_cast<const uint8_t*>(&v) + 4);
    }
  }
  const int view = w.view(raw.data(), raw.size(), 0, 34963);
  return w.accessor(
      {{"bufferView", view}, {"componentType", comp}, {"count", list.size()}, {"type", "SCALAR"}});
}

// POSITION accessor for the given vertex positions (already quantised if requested).
int writePositions(Writer& w, const std::vector<Vec3>& pts, const GltfWriteOptions& o) {
  std::vector<float> f;
  for (const auto& p : pts) f.insert(f.end(), {float(p.x), float(p.y), float(p.z)});
  const size_t n = pts.size();
  if (o.encoding == GltfEncoding::kQuantized) {
    std::vector<int16_t> q;  // stride 8: x y z pad
    for (const auto& p : pts)
      q.insert(q.end(), {int16_t(std::lround(p.x * 32767)), int16_t(std::lround(p.y * 32767)),
                         int16_t(std::lround(p.z * 32767)), 0});
    const int view = w.view(q.data(), q.size() * 2, 8, 34962);
    return w.accessor({{"bufferView", view},
                       {"componentType", kShort},
                       {"normalized", true},
                       {"count", n},
                       {"type", "VEC3"},
                       {"min", json::array({-32767, -32767, -32767})},
                       {"max", json::array({32767, 32767, 32767})}});
  }
  json acc = {{"componentType", kFloat},
              {"count", n},
              {"type", "VEC3"},
              {"min", minMax(f, false)},
              {"max", minMax(f, true)}};
  if (o.encoding == GltfEncoding::kSparse || o.encoding == GltfEncoding::kSparseNoView) {
    std::vector<float> base = f;
    std::vector<uint32_t> idx;
    std::vector<float> vals;
    for (size_t i = 0; i < n; ++i) {
      const bool replace = o.encoding == GltfEncoding::kSparseNoView
                               ? (f[i * 3] != 0 || f[i * 3 + 1] != 0 || f[i * 3 + 2] != 0)
                               : (i % 2 == 1);
      if (!replace) continue;
      idx.push_back(static_cast<uint32_t>(i));
      vals.insert(vals.end(), {f[i * 3], f[i * 3 + 1], f[i * 3 + 2]});
      for (int c = 0; c < 3; ++c) base[i * 3 + c] = 1000.0f;  // wrong unless substituted
    }
    if (o.encoding == GltfEncoding::kSparse)
      acc["bufferView"] = w.view(base.data(), base.size() * 4, 0, 34962);
    const int iv = w.view(idx.data(), idx.size() * 4);
    const int vv = w.view(vals.data(), vals.size() * 4);
    acc["sparse"] = {{"count", idx.size()},
                     {"indices", {{"bufferView", iv}, {"componentType", kUInt}}},
                     {"values", {{"bufferView", vv}}}};
    return w.accessor(acc);
  }
  if (o.interleaved) {
    std::vector<float> inter;
    for (size_t i = 0; i < n; ++i)
      inter.insert(inter.end(), {f[i * 3], f[i * 3 + 1], f[i * 3 + 2], 0.f, 1.f, 0.f});
    const int view = w.view(inter.data(), inter.size() * 4, 24, 34962);
    acc["bufferView"] = view;
    const int pos = w.accessor(acc);
    w.accessor({{"bufferView", view},
                {"byteOffset", 12},
                {"componentType", kFloat},
                {"count", n},
                {"type", "VEC3"}});
    return pos;  // the NORMAL accessor is pos + 1
  }
  acc["bufferView"] = w.view(f.data(), f.size() * 4, 0, 34962);
  return w.accessor(acc);
}

json plainMesh(Writer& w, const SceneMesh& m, const std::vector<Vec3>& pts,
               const GltfWriteOptions& o) {
  json prims = json::array();
  const auto lists = primitiveLists(m, o.topology);
  auto attributes = [&](int pos) {
    json a = {{"POSITION", pos}};
    if (o.interleaved && o.encoding != GltfEncoding::kQuantized &&
        o.encoding != GltfEncoding::kSparse && o.encoding != GltfEncoding::kSparseNoView)
      a["NORMAL"] = pos + 1;
    return a;
  };
  if (o.indices == GltfIndices::kNone) {
    for (const auto& list : lists) {
      std::vector<Vec3> expanded;
      for (uint32_t v : list) expanded.push_back(pts[v]);
      prims.push_back({{"attributes", attributes(writePositions(w, expanded, o))},
                       {"mode", modeOf(o.topology)}});
    }
  } else {
    const int pos = writePositions(w, pts, o);
    for (const auto& list : lists)
      prims.push_back({{"attributes", attributes(pos)},
                       {"indices", writeIndices(w, list, o.indices)},
                       {"mode", modeOf(o.topology)}});
  }
  return {{"name", m.name}, {"primitives", prims}};
}

json dracoMesh(Writer& w, const SceneMesh& m) {
  draco::Mesh mesh;
  const auto n = static_cast<uint32_t>(m.positions.size());
  mesh.set_num_points(n);
  draco::GeometryAttribute ga;
  ga.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, 12, 0);
  const int att = mesh.AddAttribute(ga, true, n);
  for (uint32_t i = 0; i < n; ++i) {
    const float v[3] = {float(m.positions[i].x), float(m.positions[i].y), float(m.positions[i].z)};
    mesh.attribute(att)->SetAttributeValue(draco::AttributeValueIndex(i), v);
  }
  for (const auto& t : m.triangles)
    mesh.AddFace({draco::PointIndex(t[0]), draco::PointIndex(t[1]), draco::PointIndex(t[2])});
  draco::Encoder enc;
  enc.SetAttributeQuantization(draco::GeometryAttribute::POSITION, 16);
  enc.SetEncodingMethod(draco::MESH_SEQUENTIAL_ENCODING);
  draco::EncoderBuffer buf;
  if (!enc.EncodeMeshToBuffer(mesh, &buf).ok()) throw std::runtime_error("draco encoding failed");
  const int view = w.view(buf.data(), buf.size());
  std::vector<float> f;
  for (const auto& p : m.positions) f.insert(f.end(), {float(p.x), float(p.y), float(p.z)});
  const int pos = w.accessor({{"componentType", kFloat},
                              {"count", n},
                              {"type", "VEC3"},
                              {"min", minMax(f, false)},
                              {"max", minMax(f, true)}});
  const int idx =
      w.accessor({{"componentType", kUInt}, {"count", m.triangles.size() * 3}, {"type", "SCALAR"}});
  json ext = {{"bufferView", view},
              {"attributes", {{"POSITION", mesh.attribute(att)->unique_id()}}}};
  return {{"name", m.name},
          {"primitives", json::array({{{"attributes", {{"POSITION", pos}}},
                                       {"indices", idx},
                                       {"mode", 4},
                                       {"extensions", {{"KHR_draco_mesh_compression", ext}}}}})}};
}

json meshoptMesh(Writer& w, const SceneMesh& m, uint64_t* fallback_size) {
  std::vector<float> f;
  for (const auto& p : m.positions) f.insert(f.end(), {float(p.x), float(p.y), float(p.z)});
  std::vector<uint32_t> idx;
  for (const auto& t : m.triangles) idx.insert(idx.end(), t.begin(), t.end());
  const size_t n = m.positions.size();
  std::vector<uint8_t> vb(meshopt_encodeVertexBufferBound(n, 12));
  vb.resize(meshopt_encodeVertexBuffer(vb.data(), vb.size(), f.data(), n, 12));
  std::vector<uint8_t> ib(meshopt_encodeIndexBufferBound(idx.size(), n));
  ib.resize(meshopt_encodeIndexBuffer(ib.data(), ib.size(), idx.data(), idx.size()));
  auto add = [&](const std::vector<uint8_t>& data, uint64_t count, int stride, const char* mode,
                 int target) {
    const size_t at = w.bin.append(data.data(), data.size());
    *fallback_size = (*fallback_size + 3) / 4 * 4;
    json v = {{"buffer", 1},
              {"byteOffset", *fallback_size},
              {"byteLength", count * stride},
              {"target", target},
              {"extensions",
               {{"EXT_meshopt_compression",
                 {{"buffer", 0},
                  {"byteOffset", at},
                  {"byteLength", data.size()},
                  {"byteStride", stride},
                  {"count", count},
                  {"mode", mode}}}}}};
    if (target == 34962) v["byteStride"] = stride;
    *fallback_size += count * stride;
    w.doc["bufferViews"].push_back(v);
    return static_cast<int>(w.doc["bufferViews"].size()) - 1;
  };
  const int pv = add(vb, n, 12, "ATTRIBUTES", 34962);
  const int iv = add(ib, idx.size(), 4, "TRIANGLES", 34963);
  const int pos = w.accessor({{"bufferView", pv},
                              {"componentType", kFloat},
                              {"count", n},
                              {"type", "VEC3"},
                              {"min", minMax(f, false)},
                              {"max", minMax(f, true)}});
  const int ia = w.accessor(
      {{"bufferView", iv}, {"componentType", kUInt}, {"count", idx.size()}, {"type", "SCALAR"}});
  return {{"name", m.name},
          {"primitives",
           json::array({{{"attributes", {{"POSITION", pos}}}, {"indices", ia}, {"mode", 4}}})}};
}

void writeTransform(json& node, const Mat4& m, bool matrices) {
  if (matrices) {
    node["matrix"] = json::array();
    for (double v : m.m) node["matrix"].push_back(v);
    return;
  }
  double t[3], q[4], s[3];
  decomposeTrs(m, t, q, s);
  node["translation"] = {t[0], t[1], t[2]};
  node["rotation"] = {q[0], q[1], q[2], q[3]};
  node["scale"] = {s[0], s[1], s[2]};
}

}  // namespace

void decomposeTrs(const Mat4& m, double t[3], double q[4], double s[3]) {
  for (int r = 0; r < 3; ++r) t[r] = m(r, 3);
  double c[3][3];
  for (int col = 0; col < 3; ++col) {
    s[col] = std::sqrt(m(0, col) * m(0, col) + m(1, col) * m(1, col) + m(2, col) * m(2, col));
  }
  if (m.det3() < 0) s[0] = -s[0];
  for (int col = 0; col < 3; ++col)
    for (int r = 0; r < 3; ++r) c[r][col] = s[col] != 0 ? m(r, col) / s[col] : (r == col);
  const double tr = c[0][0] + c[1][1] + c[2][2];
  if (tr > 0) {
    const double k = std::sqrt(tr + 1.0) * 2;
    q[3] = 0.25 * k;
    q[0] = (c[2][1] - c[1][2]) / k;
    q[1] = (c[0][2] - c[2][0]) / k;
    q[2] = (c[1][0] - c[0][1]) / k;
  } else if (c[0][0] > c[1][1] && c[0][0] > c[2][2]) {
    const double k = std::sqrt(1.0 + c[0][0] - c[1][1] - c[2][2]) * 2;
    q[3] = (c[2][1] - c[1][2]) / k;
    q[0] = 0.25 * k;
    q[1] = (c[0][1] + c[1][0]) / k;
    q[2] = (c[0][2] + c[2][0]) / k;
  } else if (c[1][1] > c[2][2]) {
    const double k = std::sqrt(1.0 + c[1][1] - c[0][0] - c[2][2]) * 2;
    q[3] = (c[0][2] - c[2][0]) / k;
    q[0] = (c[0][1] + c[1][0]) / k;
    q[1] = 0.25 * k;
    q[2] = (c[1][2] + c[2][1]) / k;
  } else {
    const double k = std::sqrt(1.0 + c[2][2] - c[0][0] - c[1][1]) * 2;
    q[3] = (c[1][0] - c[0][1]) / k;
    q[0] = (c[0][2] + c[2][0]) / k;
    q[1] = (c[1][2] + c[2][1]) / k;
    q[2] = 0.25 * k;
  }
}

std::string base64Encode(const std::vector<uint8_t>& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (size_t i = 0; i < bytes.size(); i += 3) {
    uint32_t v = uint32_t(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= uint32_t(bytes[i + 1]) << 8;
    if (i + 2 < bytes.size()) v |= bytes[i + 2];
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? kAlphabet[v & 63] : '=';
  }
  return out;
}

std::vector<uint8_t> packGlb(const std::string& json_text, const std::vector<uint8_t>& bin) {
  std::vector<uint8_t> out;
  auto u32 = [&](uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
  };
  std::string j = json_text;
  while (j.size() % 4) j += ' ';
  std::vector<uint8_t> b = bin;
  while (b.size() % 4) b.push_back(0);
  const uint32_t total = 12 + 8 + uint32_t(j.size()) + (bin.empty() ? 0 : 8 + uint32_t(b.size()));
  u32(0x46546C67);
  u32(2);
  u32(total);
  u32(uint32_t(j.size()));
  u32(0x4E4F534A);
  out.insert(out.end(), j.begin(), j.end());
  if (!bin.empty()) {
    u32(uint32_t(b.size()));
    u32(0x004E4942);
    out.insert(out.end(), b.begin(), b.end());
  }
  return out;
}

engine::ModelInput GltfFile::input() const {
  engine::ModelInput in;
  in.model = engine::ByteView(model.data(), model.size());
  for (const auto& [uri, bytes] : resources)
    in.resources[uri] = engine::ByteView(bytes.data(), bytes.size());
  return in;
}

GltfFile writeGltf(const SceneDesc& scene, const GltfWriteOptions& o) {
  Writer w;
  w.doc["asset"] = {{"version", "2.0"}, {"generator", "bwthumb synthetic_gltf"}};
  w.doc["bufferViews"] = json::array();
  w.doc["accessors"] = json::array();
  std::vector<std::string> used;
  uint64_t fallback_size = 0;
  std::vector<Mat4> dequant(scene.meshes.size());
  json meshes = json::array();
  for (size_t i = 0; i < scene.meshes.size(); ++i) {
    const SceneMesh& m = scene.meshes[i];
    if (o.encoding == GltfEncoding::kDraco) {
      meshes.push_back(dracoMesh(w, m));
    } else if (o.encoding == GltfEncoding::kMeshopt) {
      meshes.push_back(meshoptMesh(w, m, &fallback_size));
    } else if (o.encoding == GltfEncoding::kQuantized) {
      Vec3 center;
      double half = 1;
      dequant[i] = quantFrame(m, &center, &half);
      std::vector<Vec3> q;
      for (const auto& p : m.positions) q.push_back((p - center) / half);
      meshes.push_back(plainMesh(w, m, q, o));
    } else {
      meshes.push_back(plainMesh(w, m, m.positions, o));
    }
  }
  w.doc["meshes"] = meshes;

  std::vector<int> uses(scene.meshes.size(), 0);
  for (const auto& n : scene.nodes) ++uses[static_cast<size_t>(n.mesh)];
  json nodes = json::array();
  std::vector<bool> instanced_done(scene.meshes.size(), false);
  for (const auto& n : scene.nodes) {
    const auto mi = static_cast<size_t>(n.mesh);
    if (o.gpu_instancing && uses[mi] > 1) {
      if (instanced_done[mi]) continue;
      instanced_done[mi] = true;
      std::vector<float> t, r, s;
      for (const auto& other : scene.nodes) {
        if (other.mesh != n.mesh) continue;
        double tt[3], qq[4], ss[3];
        decomposeTrs(other.world * dequant[mi], tt, qq, ss);
        t.insert(t.end(), {float(tt[0]), float(tt[1]), float(tt[2])});
        r.insert(r.end(), {float(qq[0]), float(qq[1]), float(qq[2]), float(qq[3])});
        s.insert(s.end(), {float(ss[0]), float(ss[1]), float(ss[2])});
      }
      const size_t count = t.size() / 3;
      auto acc = [&](const std::vector<float>& v, const char* type) {
        return w.accessor({{"bufferView", w.view(v.data(), v.size() * 4)},
                           {"componentType", kFloat},
                           {"count", count},
                           {"type", type}});
      };
      json attrs = {
          {"TRANSLATION", acc(t, "VEC3")}, {"ROTATION", acc(r, "VEC4")}, {"SCALE", acc(s, "VEC3")}};
      nodes.push_back({{"name", n.name},
                       {"mesh", n.mesh},
                       {"extensions", {{"EXT_mesh_gpu_instancing", {{"attributes", attrs}}}}}});
      continue;
    }
    json node = {{"name", n.name}, {"mesh", n.mesh}};
    writeTransform(node, n.world * dequant[mi], o.matrices);
    nodes.push_back(node);
  }
  w.doc["nodes"] = nodes;
  json roots = json::array();
  for (size_t i = 0; i < nodes.size(); ++i) roots.push_back(i);
  w.doc["scenes"] = json::array({{{"nodes", roots}}});
  w.doc["scene"] = 0;

  json required = json::array();
  json ext_used = json::array();
  if (o.encoding == GltfEncoding::kQuantized) required.push_back("KHR_mesh_quantization");
  if (o.encoding == GltfEncoding::kDraco) required.push_back("KHR_draco_mesh_compression");
  if (o.encoding == GltfEncoding::kMeshopt) required.push_back("EXT_meshopt_compression");
  ext_used = required;
  if (o.gpu_instancing) ext_used.push_back("EXT_mesh_gpu_instancing");
  if (!ext_used.empty()) w.doc["extensionsUsed"] = ext_used;
  if (!required.empty()) w.doc["extensionsRequired"] = required;
  if (w.doc["bufferViews"].empty()) w.doc.erase("bufferViews");

  GltfFile file;
  const bool glb = o.encoding == GltfEncoding::kGlb || o.encoding == GltfEncoding::kQuantized ||
                   o.encoding == GltfEncoding::kSparse || o.encoding == GltfEncoding::kSparseNoView;
  json buffers = json::array();
  json main = {{"byteLength", w.bin.bytes.size()}};
  if (o.encoding == GltfEncoding::kEmbedded) {
    main["uri"] = "data:application/octet-stream;base64," + base64Encode(w.bin.bytes);
  } else if (!glb) {
    main["uri"] = "scene.bin";
    file.resources["scene.bin"] = w.bin.bytes;
  }
  buffers.push_back(main);
  if (o.encoding == GltfEncoding::kMeshopt)
    buffers.push_back({{"byteLength", fallback_size},
                       {"extensions", {{"EXT_meshopt_compression", {{"fallback", true}}}}}});
  w.doc["buffers"] = buffers;
  const std::string text = w.doc.dump();
  if (glb) {
    file.model = packGlb(text, w.bin.bytes);
  } else {
    file.model.assign(text.begin(), text.end());
  }
  return file;
}

}  // namespace bwthumb::test
