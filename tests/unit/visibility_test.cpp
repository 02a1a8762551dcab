// SPDX-License-Identifier: GPL-3.0-or-later
// D-quality-3: what is hidden stays hidden: KHR_node_visibility `visible: false` (with its subtree)
// and inward-facing shells around the scene (sky boxes) are neither drawn nor framed.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "bwthumb/engine.h"
#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/model.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace bwthumb::engine {
namespace {

using nlohmann::json;

// The table (top + four legs, nodes 0..4) as embedded .gltf JSON with node 1 hidden and node 2
// made its child (so the subtree rule is exercised).
std::string tableWithHiddenLeg(bool hidden) {
  const test::GltfFile f = test::writeGltf(test::table(), {.encoding = test::GltfEncoding::kEmbedded});
  json doc = json::parse(f.model.begin(), f.model.end());
  EXPECT_EQ(doc["nodes"].size(), 5u);
  doc["nodes"][1]["children"] = json::array({2});
  auto& roots = doc["scenes"][0]["nodes"];
  roots.erase(std::remove(roots.begin(), roots.end(), json(2)), roots.end());
  doc["nodes"][1]["extensions"]["KHR_node_visibility"]["visible"] = !hidden;
  doc["extensionsUsed"] = json::array({"KHR_node_visibility"});
  return doc.dump();
}

Result<MeshSoup> loadText(const std::string& text) {
  return loadGltf(ModelInput{ByteView(reinterpret_cast<const uint8_t*>(text.data()), text.size()), {}}, {}, {});
}

TEST(Visibility, HiddenNodeAndItsSubtreeAreNotLoaded) {
  const auto visible = loadText(tableWithHiddenLeg(false));
  const auto hidden = loadText(tableWithHiddenLeg(true));
  ASSERT_TRUE(visible.ok()) << visible.error().internal_message;
  ASSERT_TRUE(hidden.ok()) << hidden.error().internal_message;
  EXPECT_EQ(visible->instances.size(), 5u);
  ASSERT_EQ(hidden->instances.size(), 3u);
  EXPECT_EQ(hidden->triangleCount(), visible->triangleCount() - 2 * 12);
  for (const MeshInstance& i : hidden->instances) EXPECT_NE(i.node, 1) << "hidden node drawn";
  for (const MeshInstance& i : hidden->instances) EXPECT_NE(i.node, 2) << "child of a hidden node drawn";
}

// A file that requires the extension is loaded too (it only hides nodes).
TEST(Visibility, RequiredNodeVisibilityIsSupported) {
  json doc = json::parse(tableWithHiddenLeg(true));
  doc["extensionsRequired"] = json::array({"KHR_node_visibility"});
  const auto hidden = loadText(doc.dump());
  ASSERT_TRUE(hidden.ok()) << hidden.error().internal_message;
  EXPECT_EQ(hidden->instances.size(), 3u);
}

// A unit cube inside a box of side 10 whose triangles face inwards (a sky box).
test::SceneDesc cubeInSkyBox(bool inward) {
  test::SceneDesc s = test::unitCube();
  test::SceneMesh sky = test::boxMesh("sky", {-5, -5, -5}, {5, 5, 5});
  if (inward)
    for (auto& t : sky.triangles) std::swap(t[1], t[2]);
  s.meshes.push_back(sky);
  s.nodes.push_back({"sky", 1, Mat4::identity()});
  return s;
}

TEST(Visibility, InwardShellAroundTheSceneIsFoundOutwardBoxIsNot) {
  EXPECT_EQ(enclosingShells(test::toSoup(cubeInSkyBox(true))), std::vector<uint32_t>{1});
  EXPECT_TRUE(enclosingShells(test::toSoup(cubeInSkyBox(false))).empty());
  // Alone, an inward box is the model itself.
  test::SceneDesc alone;
  alone.meshes.push_back(cubeInSkyBox(true).meshes[1]);
  alone.nodes.push_back({"sky", 0, Mat4::identity()});
  EXPECT_TRUE(enclosingShells(test::toSoup(alone)).empty());
}

TEST(Visibility, InwardShellIsNeitherDrawnNorFramed) {
  const test::GltfFile sky = test::writeGltf(cubeInSkyBox(true), {});
  const test::GltfFile cube = test::writeGltf(test::unitCube(), {});
  AnalysisOptions o;
  o.internal_long_side = 128;
  auto a = Engine::analyse(sky.input(), o, {}, Deadline::never());
  auto b = Engine::analyse(cube.input(), o, {}, Deadline::never());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->model().components.size(), 1u);
  EXPECT_EQ(a->buffers.hit_pixels, b->buffers.hit_pixels);
  EXPECT_EQ(a->graph.labels, b->graph.labels);
}

}  // namespace
}  // namespace bwthumb::engine
