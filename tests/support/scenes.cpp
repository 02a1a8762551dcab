// SPDX-License-Identifier: GPL-3.0-or-later
#include "scenes.h"

#include <cmath>
#include <numbers>

namespace bwthumb::test {

using engine::Mat4;
using engine::Vec3;

namespace {
// Face quads of a box, outward CCW, as corner indices into the 8 corners (bit0=x, bit1=y, bit2=z).
constexpr std::array<std::array<uint32_t, 4>, 6> kFaces{{
    {0, 4, 6, 2},  // -x
    {1, 3, 7, 5},  // +x
    {0, 1, 5, 4},  // -y
    {2, 6, 7, 3},  // +y
    {0, 2, 3, 1},  // -z
    {4, 5, 7, 6},  // +z
}};
Vec3 corner(Vec3 lo, Vec3 hi, uint32_t i) {
  return {(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z};
}
}  // namespace

SceneMesh boxMesh(const std::string& name, Vec3 lo, Vec3 hi) {
  SceneMesh m;
  m.name = name;
  for (uint32_t i = 0; i < 8; ++i) m.positions.push_back(corner(lo, hi, i));
  for (const auto& f : kFaces) {
    m.triangles.push_back({f[0], f[1], f[2]});
    m.triangles.push_back({f[0], f[2], f[3]});
  }
  return m;
}

SceneMesh splitBoxMesh(const std::string& name, Vec3 lo, Vec3 hi) {
  SceneMesh m;
  m.name = name;
  for (const auto& f : kFaces) {
    auto base = static_cast<uint32_t>(m.positions.size());
    for (uint32_t c : f) m.positions.push_back(corner(lo, hi, c));
    m.triangles.push_back({base, base + 1, base + 2});
    m.triangles.push_back({base, base + 2, base + 3});
  }
  return m;
}

SceneMesh cylinderMesh(const std::string& name, double radius, double height, int segments) {
  SceneMesh m;
  m.name = name;
  const double h = height / 2;
  for (int i = 0; i < segments; ++i) {
    double a = 2 * std::numbers::pi * i / segments;
    m.positions.push_back({radius * std::cos(a), -h, radius * std::sin(a)});
    m.positions.push_back({radius * std::cos(a), h, radius * std::sin(a)});
  }
  auto bottom = static_cast<uint32_t>(m.positions.size());
  m.positions.push_back({0, -h, 0});
  m.positions.push_back({0, h, 0});
  const uint32_t top = bottom + 1;
  for (int i = 0; i < segments; ++i) {
    uint32_t b0 = 2 * i, t0 = 2 * i + 1;
    uint32_t b1 = 2 * ((i + 1) % segments), t1 = b1 + 1;
    m.triangles.push_back({b0, t0, t1});
    m.triangles.push_back({b0, t1, b1});
    m.triangles.push_back({bottom, b0, b1});
    m.triangles.push_back({top, t1, t0});
  }
  return m;
}

Mat4 translation(Vec3 t) {
  Mat4 m;
  m(0, 3) = t.x;
  m(1, 3) = t.y;
  m(2, 3) = t.z;
  return m;
}

Mat4 scaling(Vec3 s) {
  Mat4 m;
  m(0, 0) = s.x;
  m(1, 1) = s.y;
  m(2, 2) = s.z;
  return m;
}

Mat4 rotationY(double degrees) {
  double a = degrees * std::numbers::pi / 180, c = std::cos(a), s = std::sin(a);
  Mat4 m;
  m(0, 0) = c;
  m(0, 2) = s;
  m(2, 0) = -s;
  m(2, 2) = c;
  return m;
}

Mat4 rotationZ(double degrees) {
  double a = degrees * std::numbers::pi / 180, c = std::cos(a), s = std::sin(a);
  Mat4 m;
  m(0, 0) = c;
  m(0, 1) = -s;
  m(1, 0) = s;
  m(1, 1) = c;
  return m;
}

SceneDesc unitCube() {
  SceneDesc s;
  s.meshes.push_back(boxMesh("cube", {-1, -1, -1}, {1, 1, 1}));
  s.nodes.push_back({"cube", 0, Mat4::identity()});
  return s;
}

SceneDesc boxOnBox() {
  SceneDesc s;
  s.meshes.push_back(splitBoxMesh("base", {-1, -0.5, -1}, {1, 0, 1}));
  s.meshes.push_back(splitBoxMesh("top", {-0.4, 0, -0.4}, {0.4, 0.8, 0.4}));
  s.nodes.push_back({"base", 0, Mat4::identity()});
  s.nodes.push_back({"top", 1, Mat4::identity()});
  return s;
}

SceneDesc table() {
  SceneDesc s;
  s.meshes.push_back(splitBoxMesh("top", {-1, 0.8, -0.6}, {1, 0.9, 0.6}));
  s.meshes.push_back(splitBoxMesh("leg", {-0.05, 0, -0.05}, {0.05, 0.8, 0.05}));
  s.nodes.push_back({"top", 0, Mat4::identity()});
  const double xs[2] = {-0.85, 0.85}, zs[2] = {-0.45, 0.45};
  int k = 0;
  for (double x : xs)
    for (double z : zs) s.nodes.push_back({"leg" + std::to_string(k++), 1, translation({x, 0, z})});
  return s;
}

SceneDesc wheels(int count) {
  SceneDesc s;
  s.meshes.push_back(splitBoxMesh("axle", {-1, -0.05, -0.05}, {1, 0.05, 0.05}));
  s.meshes.push_back(cylinderMesh("wheel", 0.3, 0.1, 24));
  s.nodes.push_back({"axle", 0, Mat4::identity()});
  for (int i = 0; i < count; ++i) {
    double x = count == 1 ? 0.0 : -0.9 + 1.8 * i / (count - 1);
    s.nodes.push_back({"wheel" + std::to_string(i), 1, translation({x, 0, 0}) * rotationZ(90)});
  }
  return s;
}

engine::MeshSoup toSoup(const SceneDesc& scene) {
  engine::MeshSoup soup;
  for (size_t n = 0; n < scene.nodes.size(); ++n) {
    const auto& node = scene.nodes[n];
    const auto& mesh = scene.meshes[node.mesh];
    engine::MeshInstance inst;
    inst.node = static_cast<int32_t>(n);
    inst.mesh = node.mesh;
    inst.node_name = node.name;
    inst.mesh_name = mesh.name;
    inst.world = node.world;
    auto id = static_cast<uint32_t>(soup.instances.size());
    soup.instances.push_back(inst);
    const bool flip = node.world.det3() < 0;
    for (const auto& t : mesh.triangles) {
      std::array<uint32_t, 3> idx = flip ? std::array<uint32_t, 3>{t[0], t[2], t[1]} : t;
      for (uint32_t i : idx)
        soup.positions.push_back(engine::Vec3f::from(node.world.transformPoint(mesh.positions[i])));
      soup.triangles.push_back({id, 0});
    }
  }
  soup.report.triangles_in_scene = soup.triangles.size();
  for (const auto& m : scene.meshes) soup.report.triangles_in_meshes += m.triangles.size();
  soup.report.nodes_in_file = scene.nodes.size();
  soup.report.node_instances = scene.nodes.size();
  soup.report.scenes_in_file = 1;
  return soup;
}

}  // namespace bwthumb::test
