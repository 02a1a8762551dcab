// SPDX-License-Identifier: GPL-3.0-or-later
// D-quality-5: a flat, wider part that others stand on is a base; a pedestal, a tall stand or a
// part beside another is not.
#include <gtest/gtest.h>

#include "bwthumb/engine.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace bwthumb::engine {
namespace {

std::vector<uint32_t> basesOf(const test::SceneDesc& scene) {
  const test::GltfFile f = test::writeGltf(scene, {});
  AnalysisOptions o;
  o.internal_long_side = 160;
  auto a = Engine::analyse(f.input(), o, {}, Deadline::never());
  EXPECT_TRUE(a.ok());
  if (!a.ok()) return {};
  // Components are numbered in instance order here: 0 = first node.
  return findBases(a->model(), a->graph, {0, 1, 0});
}

test::SceneDesc plateWithBox(double plate_half, double plate_height, double box_half) {
  test::SceneDesc s;
  s.meshes.push_back(test::boxMesh("plate", {-plate_half, 0, -plate_half}, {plate_half, plate_height, plate_half}));
  s.meshes.push_back(test::boxMesh("box", {-box_half, plate_height, -box_half}, {box_half, plate_height + 2 * box_half, box_half}));
  s.nodes.push_back({"plate", 0, Mat4::identity()});
  s.nodes.push_back({"box", 1, Mat4::identity()});
  return s;
}

TEST(Bases, FlatWidePlateUnderABoxIsABase) {
  EXPECT_EQ(basesOf(plateWithBox(2.0, 0.2, 0.5)), std::vector<uint32_t>{0});
}

TEST(Bases, TallStandPedestalAndSideBySidePartsAreNot) {
  EXPECT_TRUE(basesOf(plateWithBox(0.5, 2.0, 0.4)).empty());   // taller than wide
  EXPECT_TRUE(basesOf(plateWithBox(0.55, 0.2, 0.5)).empty());  // not wider than what stands on it
  test::SceneDesc side = plateWithBox(1.0, 0.2, 0.5);
  side.nodes[1].world = test::translation({3, -0.2, 0});  // beside the plate, on the ground
  EXPECT_TRUE(basesOf(side).empty());
}

TEST(Bases, ThinPartsReachingTheRimStillLeaveTheCityItsPlate) {
  // VC: a city on a ground plate with bridges out to the plate's rim. The parts' joint footprint
  // box covers ~90% of the plate, but no single part is as wide as the plate: a base (D-quality-5
  // as revised: the widest single part is compared).
  test::SceneDesc s = plateWithBox(2.0, 0.1, 0.3);
  s.meshes.push_back(test::boxMesh("bridge_x", {-1.9, 0.1, -0.05}, {1.9, 0.2, 0.05}));
  s.meshes.push_back(test::boxMesh("bridge_z", {0.95, 0.1, -1.9}, {1.05, 0.2, 1.9}));
  s.nodes.push_back({"bridge_x", 2, Mat4::identity()});
  s.nodes.push_back({"bridge_z", 3, Mat4::identity()});
  EXPECT_EQ(basesOf(s), std::vector<uint32_t>{0});
}

}  // namespace
}  // namespace bwthumb::engine
