// SPDX-License-Identifier: GPL-3.0-or-later
// Every synthetic scene in every glTF encoding loads to the soup toSoup() produces.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <tuple>

#include "bwthumb/core/gltf_loader.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace bwthumb::engine {
namespace {

using test::GltfEncoding;
using test::GltfIndices;
using test::GltfTopology;
using test::GltfWriteOptions;

struct NamedScene {
  const char* name;
  test::SceneDesc scene;
};

std::vector<NamedScene> allScenes() {
  return {{"unitCube", test::unitCube()},
          {"boxOnBox", test::boxOnBox()},
          {"table", test::table()},
          {"wheels4", test::wheels(4)}};
}

double dist(const Vec3f& a, const Vec3f& b) {
  return length(a.toDouble() - b.toDouble());
}

// Same triangles in the same order per instance; corners may be cyclically rotated (strips, fans,
// meshopt index coding) but never mirrored.
void expectSameSoup(const MeshSoup& got, const MeshSoup& want, double tol) {
  ASSERT_EQ(got.triangleCount(), want.triangleCount());
  ASSERT_EQ(got.instances.size(), want.instances.size());
  ASSERT_EQ(got.positions.size(), got.triangleCount() * 3);
  for (size_t i = 0; i < want.instances.size(); ++i) {
    EXPECT_EQ(got.instances[i].mesh, want.instances[i].mesh) << "instance " << i;
    EXPECT_EQ(got.instances[i].mesh_name, want.instances[i].mesh_name) << "instance " << i;
  }
  int bad = 0;
  for (size_t t = 0; t < want.triangleCount() && bad < 5; ++t) {
    EXPECT_EQ(got.triangles[t].instance, want.triangles[t].instance) << "triangle " << t;
    bool match = false;
    for (int rot = 0; rot < 3 && !match; ++rot) {
      match = true;
      for (int k = 0; k < 3; ++k)
        match =
            match && dist(got.positions[t * 3 + (k + rot) % 3], want.positions[t * 3 + k]) <= tol;
    }
    if (!match) {
      ++bad;
      ADD_FAILURE() << "triangle " << t << " differs: got (" << got.positions[t * 3].x << ","
                    << got.positions[t * 3].y << "," << got.positions[t * 3].z << ") want ("
                    << want.positions[t * 3].x << "," << want.positions[t * 3].y << ","
                    << want.positions[t * 3].z << ")";
    }
  }
  EXPECT_EQ(got.report.triangles_in_scene, want.report.triangles_in_scene);
  EXPECT_EQ(got.report.triangles_in_meshes, want.report.triangles_in_meshes);
}

struct Variant {
  const char* name;
  GltfWriteOptions options;
  double tol;
};

std::vector<Variant> allVariants() {
  std::vector<Variant> v;
  auto add = [&](const char* name, GltfWriteOptions o, double tol = 1e-5) {
    v.push_back({name, o, tol});
  };
  add("separate", {GltfEncoding::kSeparate});
  add("embedded", {GltfEncoding::kEmbedded});
  add("glb", {GltfEncoding::kGlb});
  add("quantized", {GltfEncoding::kQuantized}, 1e-4);
  add("quantizedInstanced",
      {GltfEncoding::kQuantized, GltfIndices::kU16, GltfTopology::kTriangles, false, false, true},
      1e-4);
  add("draco", {GltfEncoding::kDraco}, 1e-4);
  add("meshopt", {GltfEncoding::kMeshopt});
  add("sparse", {GltfEncoding::kSparse});
  add("sparseNoView", {GltfEncoding::kSparseNoView});
  add("u8", {GltfEncoding::kGlb, GltfIndices::kU8});
  add("u16", {GltfEncoding::kGlb, GltfIndices::kU16});
  add("nonIndexed", {GltfEncoding::kGlb, GltfIndices::kNone});
  add("strips", {GltfEncoding::kGlb, GltfIndices::kU16, GltfTopology::kStrips});
  add("stripsNonIndexed", {GltfEncoding::kSeparate, GltfIndices::kNone, GltfTopology::kStrips});
  add("fans", {GltfEncoding::kGlb, GltfIndices::kU32, GltfTopology::kFans});
  add("interleaved", {GltfEncoding::kGlb, GltfIndices::kU32, GltfTopology::kTriangles, true});
  add("interleavedNonIndexed",
      {GltfEncoding::kEmbedded, GltfIndices::kNone, GltfTopology::kTriangles, true});
  add("matrices", {GltfEncoding::kGlb, GltfIndices::kU32, GltfTopology::kTriangles, false, true});
  add("gpuInstancing",
      {GltfEncoding::kGlb, GltfIndices::kU32, GltfTopology::kTriangles, false, false, true});
  return v;
}

TEST(GltfSynthetic, EveryEncodingMatchesToSoup) {
  for (const auto& s : allScenes()) {
    const MeshSoup want = test::toSoup(s.scene);
    for (const auto& v : allVariants()) {
      SCOPED_TRACE(std::string(s.name) + " / " + v.name);
      const test::GltfFile file = test::writeGltf(s.scene, v.options);
      auto soup = loadGltf(file.input(), {}, {});
      ASSERT_TRUE(soup.ok()) << soup.error().public_message << " | "
                             << soup.error().internal_message;
      expectSameSoup(*soup, want, v.tol);
      EXPECT_EQ(soup->report.scenes_in_file, 1u);
      EXPECT_EQ(soup->report.scene, 0);
      if (!v.options.gpu_instancing) {
        EXPECT_EQ(soup->report.node_instances, want.report.node_instances);
        for (size_t i = 0; i < want.instances.size(); ++i) {
          EXPECT_EQ(soup->instances[i].node, want.instances[i].node);
          EXPECT_EQ(soup->instances[i].node_name, want.instances[i].node_name);
          EXPECT_EQ(soup->instances[i].gpu_instance, -1);
          if (v.options.encoding !=
              GltfEncoding::kQuantized) {  // else world includes dequantisation
            for (int k = 0; k < 16; ++k)
              EXPECT_NEAR(soup->instances[i].world.m[k], want.instances[i].world.m[k], 1e-9);
          }
        }
      }
    }
  }
}

TEST(GltfSynthetic, GpuInstancesAreNumbered) {
  const test::GltfFile file = test::writeGltf(
      test::table(),
      {GltfEncoding::kGlb, GltfIndices::kU32, GltfTopology::kTriangles, false, false, true});
  auto soup = loadGltf(file.input(), {}, {});
  ASSERT_TRUE(soup.ok()) << soup.error().public_message;
  ASSERT_EQ(soup->instances.size(), 5u);
  EXPECT_EQ(soup->instances[0].gpu_instance, -1);
  for (int i = 1; i < 5; ++i) {
    EXPECT_EQ(soup->instances[i].gpu_instance, i - 1);
    EXPECT_EQ(soup->instances[i].node, 1);
  }
  EXPECT_EQ(soup->report.nodes_in_file, 2u);
  EXPECT_EQ(soup->report.node_instances, 5u);
  EXPECT_EQ(soup->report.triangles_in_meshes, 24u);
  EXPECT_EQ(soup->report.triangles_in_scene, 60u);
}

TEST(GltfSynthetic, ReportsExtensions) {
  const test::GltfFile file = test::writeGltf(test::unitCube(), {GltfEncoding::kDraco});
  auto soup = loadGltf(file.input(), {}, {});
  ASSERT_TRUE(soup.ok()) << soup.error().public_message;
  EXPECT_EQ(soup->report.extensions_required,
            std::vector<std::string>{"KHR_draco_mesh_compression"});
  EXPECT_EQ(soup->report.extensions_used, std::vector<std::string>{"KHR_draco_mesh_compression"});
  EXPECT_TRUE(soup->report.warnings.empty());
}

TEST(GltfSynthetic, NegativeScaleFlipsWinding) {
  test::SceneDesc s;
  s.meshes.push_back(test::boxMesh("b", {0, 0, 0}, {1, 1, 1}));
  s.nodes.push_back({"mirrored", 0, test::translation({3, 0, 0}) * test::scaling({-1, 1, 1})});
  s.nodes.push_back({"plain", 0, Mat4::identity()});
  const MeshSoup want = test::toSoup(s);
  for (bool matrices : {false, true}) {
    const test::GltfFile file = test::writeGltf(
        s, {GltfEncoding::kGlb, GltfIndices::kU32, GltfTopology::kTriangles, false, matrices});
    auto soup = loadGltf(file.input(), {}, {});
    ASSERT_TRUE(soup.ok()) << soup.error().public_message;
    expectSameSoup(*soup, want, 1e-6);
    // Outward normals stay outward: the signed volume of the closed box is positive.
    double volume = 0;
    for (size_t t = 0; t < 12; ++t) {
      const Vec3 a = soup->positions[t * 3].toDouble(), b = soup->positions[t * 3 + 1].toDouble(),
                 c = soup->positions[t * 3 + 2].toDouble();
      volume += dot(a, cross(b, c)) / 6;
    }
    EXPECT_NEAR(volume, 1.0, 1e-6);
  }
}

}  // namespace
}  // namespace bwthumb::engine
