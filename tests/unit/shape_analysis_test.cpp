// SPDX-License-Identifier: GPL-3.0-or-later
// Congruent components (§5.1) and sharp edges (§6.1) on analytic scenes.
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <numbers>
#include <random>
#include <set>

#include "bwthumb/core/model.h"
#include "scenes.h"

namespace bwthumb::engine {
namespace {

using test::SceneDesc;
using test::SceneMesh;

Model build(const SceneDesc& scene) {
  auto model = buildModel(test::toSoup(scene), {});
  EXPECT_TRUE(model.ok());
  return std::move(model).value();
}

ShapeGraph congruence(const Model& model, const CongruenceOptions& options = {}) {
  ShapeGraph graph = findCongruentComponents(model, options, Deadline::never());
  EXPECT_TRUE(graph.complete);
  return graph;
}

// Component indices of each node (one component per node in these scenes).
std::vector<uint32_t> componentsOfInstance(const Model& model, uint32_t instance) {
  std::vector<uint32_t> out;
  for (uint32_t c = 0; c < model.components.size(); ++c)
    if (model.components[c].instance == instance) out.push_back(c);
  return out;
}

bool sameClass(const ShapeGraph& g, uint32_t a, uint32_t b) {
  return g.component_class[a] == g.component_class[b];
}

// Checks the structural invariants every graph must satisfy.
void expectConsistent(const ShapeGraph& g, size_t n) {
  ASSERT_EQ(g.component_class.size(), n);
  size_t total = 0;
  for (size_t k = 0; k < g.classes.size(); ++k) {
    EXPECT_TRUE(std::is_sorted(g.classes[k].begin(), g.classes[k].end()));
    for (uint32_t c : g.classes[k]) EXPECT_EQ(g.component_class[c], k);
    total += g.classes[k].size();
  }
  EXPECT_EQ(total, n);
  EXPECT_TRUE(std::is_sorted(g.edges.begin(), g.edges.end()));
  for (const auto& e : g.edges) {
    EXPECT_LT(e[0], e[1]);
    EXPECT_TRUE(sameClass(g, e[0], e[1]));
  }
}

// A mesh with its vertices and triangles permuted (same geometry, different order) and every
// triangle's corners rotated.
SceneMesh shuffled(SceneMesh mesh, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<uint32_t> perm(mesh.positions.size());
  for (uint32_t i = 0; i < perm.size(); ++i) perm[i] = i;
  std::shuffle(perm.begin(), perm.end(), rng);
  std::vector<Vec3> positions(mesh.positions.size());
  for (uint32_t i = 0; i < perm.size(); ++i) positions[perm[i]] = mesh.positions[i];
  for (auto& t : mesh.triangles) {
    t = {perm[t[1]], perm[t[2]], perm[t[0]]};
  }
  std::shuffle(mesh.triangles.begin(), mesh.triangles.end(), rng);
  mesh.positions = positions;
  return mesh;
}

// Straight prism over a 2D polygon (CCW) with a given cap triangulation, z in [-h, h].
SceneMesh prismMesh(const std::string& name, const std::vector<std::array<double, 2>>& polygon,
                    const std::vector<std::array<uint32_t, 3>>& cap, double h) {
  SceneMesh m;
  m.name = name;
  const auto n = static_cast<uint32_t>(polygon.size());
  for (const auto& p : polygon) m.positions.push_back({p[0], p[1], -h});
  for (const auto& p : polygon) m.positions.push_back({p[0], p[1], h});
  for (const auto& t : cap) {
    m.triangles.push_back({t[0] + n, t[1] + n, t[2] + n});
    m.triangles.push_back({t[0], t[2], t[1]});
  }
  for (uint32_t i = 0; i < n; ++i) {
    const uint32_t j = (i + 1) % n;
    m.triangles.push_back({i, j, j + n});
    m.triangles.push_back({i, j + n, i + n});
  }
  return m;
}

// An L-shaped section with arms of different lengths; the prism is mirror-symmetric about z = 0.
SceneMesh lPrism() {
  return prismMesh("L", {{0, 0}, {1, 0}, {1, 0.3}, {0.3, 0.3}, {0.3, 0.6}, {0, 0.6}},
                   {{3, 4, 5}, {3, 5, 0}, {3, 0, 1}, {3, 1, 2}}, 0.1);
}

// A box of three different extents with one corner pulled inwards along x: no mirror symmetry
// (chiral), and the same OBB as the plain box.
SceneMesh chiralBlock() {
  SceneMesh m = test::boxMesh("chiral", {-0.3, -0.15, -0.1}, {0.3, 0.15, 0.1});
  m.positions[7].x -= 0.25;  // corner (hi, hi, hi)
  return m;
}

Mat4 rotationAxisAngle(Vec3 axis, double degrees) {
  axis = normalize(axis);
  const double a = degrees * std::numbers::pi / 180, c = std::cos(a), s = std::sin(a);
  Mat4 m;
  const double x = axis.x, y = axis.y, z = axis.z;
  m(0, 0) = c + x * x * (1 - c);
  m(0, 1) = x * y * (1 - c) - z * s;
  m(0, 2) = x * z * (1 - c) + y * s;
  m(1, 0) = y * x * (1 - c) + z * s;
  m(1, 1) = c + y * y * (1 - c);
  m(1, 2) = y * z * (1 - c) - x * s;
  m(2, 0) = z * x * (1 - c) - y * s;
  m(2, 1) = z * y * (1 - c) + x * s;
  m(2, 2) = c + z * z * (1 - c);
  return m;
}

// Two parts as separate meshes: `a` at the origin side, `b` placed by `world_b`.
SceneDesc pair(const SceneMesh& a, const SceneMesh& b, const Mat4& world_b) {
  SceneDesc s;
  s.meshes = {a, b};
  s.nodes.push_back({"a", 0, test::translation({-2, 0, 0})});
  s.nodes.push_back({"b", 1, test::translation({2, 0, 0}) * world_b});
  return s;
}

void expectSortedUnique(const std::vector<SharpEdge>& edges);
void expectSameGraph(const Model& model, const char* what);

// ------------------------------------------------------------------------------------------------

TEST(Congruence, TableLegsOneClassTopAlone) {
  const Model model = build(test::table());
  ASSERT_EQ(model.components.size(), 5u);
  const ShapeGraph g = congruence(model);
  expectConsistent(g, 5);
  ASSERT_EQ(g.classes.size(), 2u);
  const uint32_t top = componentsOfInstance(model, 0)[0];
  std::vector<uint32_t> legs;
  for (uint32_t i = 1; i <= 4; ++i) legs.push_back(componentsOfInstance(model, i)[0]);
  for (uint32_t leg : legs) EXPECT_TRUE(sameClass(g, legs[0], leg));
  EXPECT_FALSE(sameClass(g, top, legs[0]));
  EXPECT_EQ(g.classes[g.component_class[top]].size(), 1u);
  // Reused mesh: joined without any geometric test, as a chain of 3 edges.
  EXPECT_EQ(g.instanced, 3u);
  EXPECT_EQ(g.edges.size(), 3u);
  EXPECT_EQ(g.shape_tests, 0u);
}

SceneDesc separateLegs() {
  const SceneMesh leg = test::splitBoxMesh("leg", {-0.05, 0, -0.05}, {0.05, 0.8, 0.05});
  SceneDesc s;
  s.meshes.push_back(test::splitBoxMesh("top", {-1, 0.8, -0.6}, {1, 0.9, 0.6}));
  for (int k = 0; k < 4; ++k) s.meshes.push_back(leg);
  s.meshes[4] = shuffled(leg, 7);
  s.meshes[4].name = "leg-shuffled";
  s.nodes.push_back({"top", 0, Mat4::identity()});
  s.nodes.push_back({"leg0", 1, test::translation({-0.85, 0, -0.45})});
  s.nodes.push_back({"leg1", 2, test::translation({0.85, 0, -0.45}) * test::rotationY(90)});
  s.nodes.push_back({"leg2", 3, test::translation({-0.85, 0, 0.45}) * test::rotationY(180)});
  s.nodes.push_back({"leg3", 4, test::translation({0.85, 0, 0.45}) * test::rotationY(270)});
  return s;
}

TEST(Congruence, SeparateRotatedShuffledLegsJoinByGeometry) {
  const Model model = build(separateLegs());
  ASSERT_EQ(model.components.size(), 5u);
  const ShapeGraph g = congruence(model);
  expectConsistent(g, 5);
  EXPECT_EQ(g.classes.size(), 2u);
  EXPECT_EQ(g.instanced, 0u);
  EXPECT_GE(g.shape_tests, 3u);
  EXPECT_EQ(g.without_partner, 1u) << "the top fits no leg by area: no frame, no test";
  const uint32_t leg0 = componentsOfInstance(model, 1)[0];
  for (uint32_t i = 2; i <= 4; ++i)
    EXPECT_TRUE(sameClass(g, leg0, componentsOfInstance(model, i)[0])) << "leg " << i - 1;
  EXPECT_FALSE(sameClass(g, leg0, componentsOfInstance(model, 0)[0]));
}

TEST(Congruence, LegScaledAlongItsLengthIsNotCongruent) {
  SceneDesc s = separateLegs();
  // Separate mesh, 1.3x along Y.
  for (auto& p : s.meshes[3].positions) p.y *= 1.3;
  const Model model = build(s);
  const ShapeGraph g = congruence(model);
  expectConsistent(g, 5);
  EXPECT_EQ(g.classes.size(), 3u);
  EXPECT_FALSE(sameClass(g, componentsOfInstance(model, 1)[0], componentsOfInstance(model, 3)[0]));
  EXPECT_TRUE(sameClass(g, componentsOfInstance(model, 1)[0], componentsOfInstance(model, 4)[0]));
}

TEST(Congruence, ReusedMeshUnderScalingIsNotJoinedByTheMeshRule) {
  SceneDesc s = test::table();
  s.nodes[2].world = s.nodes[2].world * test::scaling({1, 1.3, 1});  // same mesh, scaled node
  const Model model = build(s);
  const ShapeGraph g = congruence(model);
  expectConsistent(g, 5);
  EXPECT_EQ(g.classes.size(), 3u);
  EXPECT_FALSE(sameClass(g, componentsOfInstance(model, 1)[0], componentsOfInstance(model, 2)[0]));
  EXPECT_EQ(g.instanced, 2u);
}

TEST(Congruence, MirroredChiralPartIsNotCongruent) {
  // D-congruence-1: reflective symmetry does not count (§5.1, Fig. 12).
  const SceneMesh block = chiralBlock();
  const Model mirrored = build(pair(block, block, test::scaling({-1, 1, 1})));
  const ShapeGraph gm = congruence(mirrored);
  expectConsistent(gm, 2);
  EXPECT_EQ(gm.classes.size(), 2u);
  EXPECT_EQ(gm.instanced, 0u);  // the mirrored placement of the same mesh is not rigid
  EXPECT_GE(gm.shape_tests, 1u);
  EXPECT_EQ(gm.mirror_images, 1u);  // recognised as such, without ICP (D-congruence-7)

  // Control: the same chiral part rotated (proper motion) is congruent.
  const Model rotated = build(pair(block, shuffled(block, 3), test::rotationY(180)));
  const ShapeGraph gr = congruence(rotated);
  EXPECT_EQ(gr.classes.size(), 1u);
  EXPECT_EQ(gr.mirror_images, 0u);
}

TEST(Congruence, MirroredPartWithAMirrorPlaneIsCongruent) {
  // The L prism is symmetric about z = 0, so its mirror image in X is the original turned 180°
  // about Y: congruent by a proper motion.
  const SceneMesh l = lPrism();
  SceneMesh other = l;
  other.name = "L2";
  const Model model = build(pair(l, other, test::scaling({-1, 1, 1})));
  const ShapeGraph g = congruence(model);
  EXPECT_EQ(g.classes.size(), 1u);
  EXPECT_GE(g.shape_tests, 1u);
  EXPECT_EQ(g.mirror_images, 0u);
}

TEST(Congruence, SameObbDifferentShapeIsNotCongruent) {
  const SceneMesh box = test::boxMesh("box", {-0.3, -0.15, -0.1}, {0.3, 0.15, 0.1});
  const Model model = build(pair(box, chiralBlock(), Mat4::identity()));
  ASSERT_EQ(model.components.size(), 2u);
  // The pre-filter lets the pair through only when areas are close enough; loosen it so that the
  // geometric test itself has to reject.
  CongruenceOptions options;
  options.area_tolerance = 1.0;
  const ShapeGraph g = congruence(model, options);
  EXPECT_EQ(g.classes.size(), 2u);
  EXPECT_EQ(g.shape_tests, 1u);
}

TEST(Congruence, WheelsReusedMeshAreCongruent) {
  const Model model = build(test::wheels(4));
  const ShapeGraph g = congruence(model);
  expectConsistent(g, model.components.size());
  EXPECT_EQ(g.classes.size(), 2u);
  const uint32_t w0 = componentsOfInstance(model, 1)[0];
  for (uint32_t i = 2; i <= 4; ++i)
    EXPECT_TRUE(sameClass(g, w0, componentsOfInstance(model, i)[0]));
  EXPECT_FALSE(sameClass(g, w0, componentsOfInstance(model, 0)[0]));
}

TEST(Congruence, WheelsAsSeparateMeshesTurnedAboutTheirAxis) {
  // Cylinders: the two radial OBB extents are equal, so PCA axes are arbitrary in that plane.
  SceneDesc s = test::wheels(4);
  const SceneMesh wheel = s.meshes[1];
  const double turns[4] = {0, 7, 22, 45};
  for (int i = 0; i < 4; ++i) {
    s.meshes.push_back(i == 3 ? shuffled(wheel, 11) : wheel);
    s.nodes[1 + i].mesh = 2 + i;
    s.nodes[1 + i].world = s.nodes[1 + i].world * test::rotationY(turns[i]);
  }
  const Model model = build(s);
  const ShapeGraph g = congruence(model);
  expectConsistent(g, model.components.size());
  EXPECT_EQ(g.instanced, 0u);
  EXPECT_EQ(g.classes.size(), 2u);
  const uint32_t w0 = componentsOfInstance(model, 1)[0];
  for (uint32_t i = 2; i <= 4; ++i)
    EXPECT_TRUE(sameClass(g, w0, componentsOfInstance(model, i)[0])) << "wheel " << i - 1;
}

TEST(Congruence, TriangularPrismsTurnedAboutTheirAxis) {
  // A 3-fold section: the two radial PCA eigenvalues are equal, so the PCA frame in that plane is
  // arbitrary and an arbitrary frame changes the box extents by up to 13%. The congruence frame
  // (D-congruence-2) must still line the copies up.
  const double r = 0.12;
  std::vector<std::array<double, 2>> tri;
  for (int k = 0; k < 3; ++k) {
    const double a = std::numbers::pi / 2 + 2 * std::numbers::pi * k / 3;
    tri.push_back({r * std::cos(a), r * std::sin(a)});
  }
  const SceneMesh prism = prismMesh("prism", tri, {{0, 1, 2}}, 0.4);
  SceneDesc s;
  const double turns[4] = {0, 20, 50, 97};
  for (int i = 0; i < 4; ++i) {
    s.meshes.push_back(i == 3 ? shuffled(prism, 5) : prism);
    s.meshes.back().name = "prism" + std::to_string(i);
    // Prism axis along Z in the mesh; turned about it, then laid along X.
    s.nodes.push_back({"p", i,
                       test::translation({0, i * 0.5, 0}) * test::rotationY(90) *
                           rotationAxisAngle({0, 0, 1}, turns[i])});
  }
  const Model model = build(s);
  const ShapeGraph g = congruence(model);
  expectConsistent(g, 4);
  EXPECT_EQ(g.classes.size(), 1u);
}

TEST(Congruence, SquareLegTurnedAboutItsAxisBy30Degrees) {
  SceneDesc s = separateLegs();
  s.nodes[3].world = test::translation({-0.85, 0, 0.45}) * test::rotationY(30);
  const Model model = build(s);
  const ShapeGraph g = congruence(model);
  EXPECT_EQ(g.classes.size(), 2u);
  EXPECT_TRUE(sameClass(g, componentsOfInstance(model, 1)[0], componentsOfInstance(model, 3)[0]));
}

// A 64-sided cylinder with an off-centre conical dent in its top cap: its outline (hence its
// congruence frame) is round, so the frame's angle about the axis is arbitrary, while the dent is
// not; turned copies line up only through the rotation sweep about the axis.
SceneMesh dentedDrum(uint32_t seed) {
  SceneMesh m = test::cylinderMesh("drum", 0.3, 0.2, 64);
  m.positions[129] = {0.15, 0.0, 0.0};  // top centre, pulled down and sideways
  // Radial noise of 0.2% on the rim (re-exported or scanned copies are never bit-identical), which
  // makes the minimum-area rectangle pick an arbitrary one of the 64 nearly tied sides.
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> noise(0.998, 1.002);
  for (uint32_t v = 0; v < 128; v += 2) {
    const double f = noise(rng);
    m.positions[v].x *= f;
    m.positions[v].z *= f;
    m.positions[v + 1].x *= f;
    m.positions[v + 1].z *= f;
  }
  if (seed == 101) {  // a burr: one rim edge 2% out (copies within tolerance, not identical)
    m.positions[0].x *= 1.02;
    m.positions[1].x *= 1.02;
  }
  return m;
}

SceneDesc turnedDrums(const std::vector<double>& turns) {
  SceneDesc s;
  for (size_t i = 0; i < turns.size(); ++i) {
    s.meshes.push_back(dentedDrum(static_cast<uint32_t>(100 + i)));
    s.meshes.back().name = "drum" + std::to_string(i);
    s.nodes.push_back(
        {"d", static_cast<int>(i), test::translation({i * 1.0, 0, 0}) * test::rotationY(turns[i])});
  }
  return s;
}

TEST(Congruence, TurnedDentedDrumsNeedTheSweep) {
  const Model model = build(turnedDrums({0, 37, 101.3, 200}));
  ASSERT_EQ(model.components.size(), 4u);
  EXPECT_EQ(congruence(model).classes.size(), 1u);
  CongruenceOptions options;
  options.shape_tolerance = 0.004;  // tight: a few degrees of misalignment move the dent too far
  EXPECT_EQ(congruence(model, options).classes.size(), 1u);
  // Without the sweep, flips and quarter-turn swaps leave up to 45° of misalignment, which the
  // dent does not tolerate and ICP (a local refinement) cannot undo on a round outline.
  options.sweep_step_deg = 0;
  EXPECT_GT(congruence(model, options).classes.size(), 1u);
}

TEST(Congruence, CubesTurnedByQuarterTurnsAboutEveryAxis) {
  // All three extents equal: every axis permutation must be tried.
  const SceneMesh cube = test::boxMesh("cube", {-0.2, -0.2, -0.2}, {0.2, 0.2, 0.2});
  SceneDesc s;
  const Mat4 turns[4] = {Mat4::identity(), test::rotationZ(90),
                         test::rotationY(90) * test::rotationZ(90), test::rotationY(270)};
  for (int i = 0; i < 4; ++i) {
    s.meshes.push_back(shuffled(cube, 20 + i));
    s.nodes.push_back({"c", i, test::translation({i * 1.0, 0, 0}) * turns[i]});
  }
  const ShapeGraph g = congruence(build(s));
  EXPECT_EQ(g.classes.size(), 1u);
}

TEST(Congruence, TwoThousandBoxesOfFiveSizesGiveFiveClasses) {
  const Vec3 sizes[5] = {{0.30, 0.20, 0.10},
                         {0.40, 0.20, 0.10},
                         {0.30, 0.25, 0.10},
                         {0.30, 0.20, 0.15},
                         {0.50, 0.35, 0.12}};
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> pos(-10, 10), unit(-1, 1), angle(0, 360);
  SceneDesc s;
  const int n = 2000;
  std::vector<int> size_of(n);
  for (int i = 0; i < n; ++i) {
    size_of[i] = static_cast<int>(rng() % 5);
    const Vec3 h = sizes[size_of[i]] * 0.5;
    s.meshes.push_back(test::boxMesh("b", -h, h));
    const Mat4 world = test::translation({pos(rng), pos(rng), pos(rng)}) *
                       rotationAxisAngle({unit(rng), unit(rng), unit(rng) + 1e-3}, angle(rng));
    s.nodes.push_back({"b" + std::to_string(i), i, world});
  }
  const Model model = build(s);
  ASSERT_EQ(model.components.size(), static_cast<size_t>(n));
  const auto start = std::chrono::steady_clock::now();
  const ShapeGraph g = congruence(model);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  expectConsistent(g, n);
  EXPECT_EQ(g.classes.size(), 5u);
  for (int i = 0; i < n; ++i)
    for (int j : {0, i / 2}) EXPECT_EQ(sameClass(g, i, j), size_of[i] == size_of[j]);
  const uint64_t all_pairs = static_cast<uint64_t>(n) * (n - 1) / 2;
  std::cout << "[ shape    ] " << n << " components: " << g.shape_tests << " shape tests ("
            << g.candidate_pairs << " candidate pairs) vs " << all_pairs << " pairs, " << ms
            << " ms (informative, not asserted)\n";
  RecordProperty("shape_tests", static_cast<int>(g.shape_tests));
  EXPECT_LT(g.shape_tests, all_pairs / 100);
}

// `count` separate boxes of three sizes at seeded random places and rotations, one mesh each.
SceneDesc boxesOfThreeSizes(int count, unsigned seed) {
  const Vec3 sizes[3] = {{0.30, 0.20, 0.10}, {0.40, 0.20, 0.10}, {0.30, 0.25, 0.10}};
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> pos(-10, 10), unit(-1, 1), angle(0, 360);
  SceneDesc s;
  for (int i = 0; i < count; ++i) {
    const Vec3 h = sizes[rng() % 3] * 0.5;
    s.meshes.push_back(test::boxMesh("b", -h, h));
    s.nodes.push_back(
        {"b" + std::to_string(i), i,
         test::translation({pos(rng), pos(rng), pos(rng)}) *
             rotationAxisAngle({unit(rng), unit(rng), unit(rng) + 1e-3}, angle(rng))});
  }
  return s;
}

TEST(Congruence, ThreadCountDoesNotChangeTheGraph) {
  // 600 separate boxes of three sizes: enough heads for the frames to be cut among 4 threads.
  const Model model = build(boxesOfThreeSizes(600, 777));
  const ShapeGraph one = congruence(model);
  EXPECT_EQ(one.classes.size(), 3u);
  for (unsigned threads : {2u, 4u}) {
    CongruenceOptions options;
    options.threads = threads;
    const ShapeGraph g = congruence(model, options);
    EXPECT_EQ(g.component_class, one.component_class) << threads;
    EXPECT_EQ(g.classes, one.classes) << threads;
    EXPECT_EQ(g.edges, one.edges) << threads;
    EXPECT_EQ(g.shape_tests, one.shape_tests) << threads;
    EXPECT_EQ(g.candidate_pairs, one.candidate_pairs) << threads;
  }
}

TEST(Congruence, ThousandsOfReusedMeshInstancesNeedNoShapeTest) {
  SceneDesc s;
  s.meshes.push_back(test::cylinderMesh("bolt", 0.1, 0.3, 12));
  for (int i = 0; i < 3000; ++i)
    s.nodes.push_back(
        {"bolt", 0,
         test::translation({(i % 60) * 0.5, (i / 60) * 0.5, 0}) * test::rotationY(7.0 * i)});
  const Model model = build(s);
  const ShapeGraph g = congruence(model);
  expectConsistent(g, 3000);
  EXPECT_EQ(g.classes.size(), 1u);
  EXPECT_EQ(g.shape_tests, 0u);
  EXPECT_EQ(g.edges.size(), 2999u);  // a chain, not all pairs (D-congruence-4)
}

// Invariants on arbitrary input: random triangles in random meshes, some reused and mirrored.
TEST(Congruence, RandomSoupKeepsInvariants) {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> coord(-1, 1);
  SceneDesc s;
  for (int m = 0; m < 12; ++m) {
    SceneMesh mesh;
    mesh.name = "r" + std::to_string(m);
    const int verts = 3 + static_cast<int>(rng() % 20);
    for (int v = 0; v < verts; ++v) mesh.positions.push_back({coord(rng), coord(rng), coord(rng)});
    const int tris = 1 + static_cast<int>(rng() % 30);
    for (int t = 0; t < tris; ++t)
      mesh.triangles.push_back({static_cast<uint32_t>(rng() % verts),
                                static_cast<uint32_t>(rng() % verts),
                                static_cast<uint32_t>(rng() % verts)});
    s.meshes.push_back(mesh);
  }
  for (int n = 0; n < 40; ++n) {
    Mat4 w = test::translation({coord(rng) * 5, coord(rng) * 5, coord(rng) * 5}) *
             test::rotationY(coord(rng) * 180);
    if (n % 7 == 0) w = w * test::scaling({-1, 1, 1});
    s.nodes.push_back({"n", static_cast<int>(rng() % 12), w});
  }
  auto model = buildModel(test::toSoup(s), {});
  ASSERT_TRUE(model.ok());
  const ShapeGraph g = congruence(*model);
  expectConsistent(g, model->components.size());
  expectSameGraph(*model, "random soup");
  const auto edges = findSharpEdges(*model, {});
  expectSortedUnique(edges);
  for (const auto& e : edges) {
    ASSERT_LT(e.component, model->components.size());
    const auto& verts = model->components[e.component].vertices;
    EXPECT_TRUE(std::binary_search(verts.begin(), verts.end(), e.v0));
    EXPECT_TRUE(std::binary_search(verts.begin(), verts.end(), e.v1));
  }
}

TEST(Congruence, ExpiredDeadlineGivesNoPartialClasses) {
  const Model model = build(separateLegs());
  const ShapeGraph g = findCongruentComponents(
      model, {}, Deadline(Deadline::Clock::now() - std::chrono::seconds(1)));
  EXPECT_FALSE(g.complete);
  EXPECT_TRUE(g.component_class.empty());
  EXPECT_TRUE(g.classes.empty());
  EXPECT_TRUE(g.edges.empty());
}

TEST(Congruence, DeterministicAcrossRuns) {
  const Model model = build(separateLegs());
  const ShapeGraph a = congruence(model), b = congruence(model);
  EXPECT_EQ(a.component_class, b.component_class);
  EXPECT_EQ(a.edges, b.edges);
  EXPECT_EQ(a.shape_tests, b.shape_tests);
}

// D-congruence-8, -9: the shortcuts must give the graph the full computation gives.
void expectSameGraph(const Model& model, const char* what) {
  CongruenceOptions full;
  full.shortcuts = false;
  const ShapeGraph a = congruence(model), b = congruence(model, full);
  EXPECT_EQ(a.component_class, b.component_class) << what;
  EXPECT_EQ(a.classes, b.classes) << what;
  EXPECT_EQ(a.edges, b.edges) << what;
  EXPECT_EQ(a.shape_tests, b.shape_tests) << what;
  EXPECT_EQ(a.candidate_pairs, b.candidate_pairs) << what;
  EXPECT_EQ(a.instanced, b.instanced) << what;
  EXPECT_EQ(a.mirror_images, b.mirror_images) << what;
  EXPECT_EQ(a.without_partner, b.without_partner) << what;
  EXPECT_EQ(b.certified_copies, 0u) << what;
}

// An ellipsoid (semi-axes 0.5, 0.9, 0.3) of `rings` x `segments` quads, turned by `phase` of a
// segment about its long axis; each ring vertex is scaled by `scale()`, called in ring order.
template <typename Scale>
SceneMesh ellipsoidGrid(const char* name, int rings, int segments, double phase, Scale scale) {
  SceneMesh m;
  m.name = name;
  m.positions.push_back({0, 0.9, 0});
  for (int r = 1; r < rings; ++r)
    for (int k = 0; k < segments; ++k) {
      const double th = std::numbers::pi * r / rings;
      const double ph = 2 * std::numbers::pi * (k + phase) / segments;
      const double f = scale();
      m.positions.push_back({f * 0.5 * std::sin(th) * std::cos(ph), f * 0.9 * std::cos(th),
                             f * 0.3 * std::sin(th) * std::sin(ph)});
    }
  m.positions.push_back({0, -0.9, 0});
  const auto last = static_cast<uint32_t>(m.positions.size() - 1);
  auto at = [segments](int r, int k) {
    return static_cast<uint32_t>(1 + (r - 1) * segments + k % segments);
  };
  for (int k = 0; k < segments; ++k) m.triangles.push_back({0, at(1, k + 1), at(1, k)});
  for (int r = 1; r + 1 < rings; ++r)
    for (int k = 0; k < segments; ++k) {
      m.triangles.push_back({at(r, k), at(r, k + 1), at(r + 1, k + 1)});
      m.triangles.push_back({at(r, k), at(r + 1, k + 1), at(r + 1, k)});
    }
  for (int k = 0; k < segments; ++k)
    m.triangles.push_back({last, at(rings - 1, k), at(rings - 1, k + 1)});
  return m;
}

// A bumpy sphere of about 1000 vertices (radii 0.7..1 from a seeded generator): many vertices lie
// inside its hull, so the frame fit's hull candidates (D-congruence-9) drop some.
SceneMesh bumpySphere(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> radius(0.7, 1.0);
  return ellipsoidGrid("bumpy", 30, 34, 0, [&] { return radius(rng); });
}

// Copies of one mesh stored as separate meshes (so not the reused-mesh rule, D-congruence-4),
// placed by `worlds`; mesh i is `meshes[i]`.
SceneDesc placed(const std::vector<SceneMesh>& meshes, const std::vector<Mat4>& worlds) {
  SceneDesc s;
  for (size_t i = 0; i < meshes.size(); ++i) {
    s.meshes.push_back(meshes[i]);
    s.meshes.back().name = meshes[i].name + std::to_string(i);
    s.nodes.push_back({"n" + std::to_string(i), static_cast<int>(i),
                       test::translation({3.0 * static_cast<double>(i), 0, 0}) * worlds[i]});
  }
  return s;
}

TEST(Congruence, RigidCopiesAsSeparateMeshesAreCertifiedWithoutAShapeTest) {
  // D-congruence-8: the same chiral block (distinct extents, so the frames correspond) copied into
  // four meshes and turned arbitrarily: one class, every test decided by the certificate.
  const SceneMesh block = chiralBlock();
  const Model model = build(placed({block, block, block, block},
                                   {Mat4::identity(), rotationAxisAngle({1, 2, 3}, 70),
                                    rotationAxisAngle({-2, 1, 0.5}, 155), test::rotationY(90)}));
  ASSERT_EQ(model.components.size(), 4u);
  const ShapeGraph g = congruence(model);
  expectConsistent(g, 4);
  EXPECT_EQ(g.classes.size(), 1u);
  EXPECT_EQ(g.instanced, 0u);
  EXPECT_EQ(g.shape_tests, 3u);
  EXPECT_EQ(g.certified_copies, 3u);
  expectSameGraph(model, "rigid copies");
}

TEST(Congruence, MirroredCopyIsNotCertified) {
  // D-congruence-7, -8: a mirror image of a chiral part has the same index structure, but no
  // proper motion maps its corners onto the original's: the full test runs and rejects it.
  const SceneMesh block = chiralBlock();
  const Model model =
      build(placed({block, block, block},
                   {Mat4::identity(), test::scaling({-1, 1, 1}), rotationAxisAngle({0, 1, 1}, 40)}));
  const ShapeGraph g = congruence(model);
  expectConsistent(g, 3);
  EXPECT_EQ(g.classes.size(), 2u);
  EXPECT_GE(g.mirror_images, 1u);
  EXPECT_FALSE(sameClass(g, 0, 1));
  EXPECT_TRUE(sameClass(g, 0, 2));
  EXPECT_EQ(g.certified_copies, 1u) << "only the turned copy";
  expectSameGraph(model, "mirrored copy");
}

TEST(Congruence, ScaledAndNearCopiesFallBackToTheShapeTest) {
  // D-congruence-8: a copy stretched 1.3x along one axis is neither certified nor congruent; one
  // scaled uniformly by 1.004 (0.4%: corners up to 0.2% of the diagonal off, above the
  // certificate's 0.1%) and one with a corner nudged by 1% of the extent are congruent within the
  // 2% tolerance, but only by the full test.
  const SceneMesh block = chiralBlock();
  SceneMesh nudged = block;
  nudged.positions[0].x += 0.006;
  SceneMesh uniform = block;
  for (auto& p : uniform.positions) p = p * 1.004;
  const Model model = build(placed({block, block, uniform, nudged},
                                   {Mat4::identity(), test::scaling({1.3, 1, 1}),
                                    rotationAxisAngle({1, 0, 1}, 30), test::rotationY(180)}));
  const ShapeGraph g = congruence(model);
  expectConsistent(g, 4);
  EXPECT_EQ(g.classes.size(), 2u);
  EXPECT_FALSE(sameClass(g, 0, 1));
  EXPECT_TRUE(sameClass(g, 0, 2));
  EXPECT_TRUE(sameClass(g, 0, 3));
  EXPECT_EQ(g.certified_copies, 0u);
  EXPECT_GE(g.shape_tests, 2u);
  expectSameGraph(model, "scaled and near copies");
}

TEST(Congruence, ShortcutsGiveTheSameGraphAsTheFullComputation) {
  // D-congruence-8, -9 on scenes that exercise each shortcut: boxes as separate meshes (rigid
  // copies), turned dented drums and separate wheels (bounded queries, the sweep), bumpy spheres
  // of ~1000 vertices (hull candidates; their noisy outlines give frames that need not correspond,
  // so the certificate may decline), a random soup (failing tests, mirrors).
  expectSameGraph(build(separateLegs()), "separate legs");
  expectSameGraph(build(turnedDrums({0, 11, 23, 37, 52})), "turned drums");
  {
    SceneDesc s = test::wheels(4);
    const SceneMesh wheel = s.meshes[1];
    for (int i = 0; i < 4; ++i) {
      s.meshes.push_back(i == 3 ? shuffled(wheel, 11) : wheel);
      s.nodes[1 + i].mesh = 2 + i;
      s.nodes[1 + i].world = s.nodes[1 + i].world * test::rotationY(13.0 * i);
    }
    expectSameGraph(build(s), "wheels");
  }
  {
    const SceneMesh a = bumpySphere(1);
    SceneMesh stretched = a;
    for (auto& p : stretched.positions) p.x *= 1.3;
    const Model model =
        build(placed({a, a, shuffled(a, 5), stretched},
                     {Mat4::identity(), rotationAxisAngle({1, 1, 0}, 50), test::rotationY(120),
                      Mat4::identity()}));
    const ShapeGraph g = congruence(model);
    EXPECT_TRUE(sameClass(g, 0, 1));
    EXPECT_TRUE(sameClass(g, 0, 2));
    EXPECT_FALSE(sameClass(g, 0, 3));
    expectSameGraph(model, "bumpy spheres");
  }
  {
    const Model model = build(boxesOfThreeSizes(120, 4242));
    const ShapeGraph g = congruence(model);
    EXPECT_EQ(g.classes.size(), 3u);
    EXPECT_GT(g.certified_copies, 0u);
    expectSameGraph(model, "boxes");
  }
}

// A smooth ellipsoid: the same surface tessellated differently by `rings`, `segments`, `phase`.
SceneMesh ellipsoid(int rings, int segments, double phase) {
  return ellipsoidGrid("ellipsoid", rings, segments, phase, [] { return 1.0; });
}

TEST(Congruence, ReTessellatedCopiesAreCongruentWithAndWithoutShortcuts) {
  // §5.1 compares shapes, not meshes: the same cylinder with 48, 56 and 64 sides, and the same
  // ellipsoid in three tessellations of 750-1400 vertices, are one class each (no rigid copy, so
  // every pair takes the full shape test), while a cylinder 30% longer and an ellipsoid stretched
  // 30% are not. The frames of the dense parts go through the hull candidates and the pocket
  // filter (D-congruence-9, -10): the graph must be the one of the full computation.
  const Model cylinders =
      build(placed({test::cylinderMesh("c", 0.3, 1.0, 48), test::cylinderMesh("c", 0.3, 1.0, 56),
                    test::cylinderMesh("c", 0.3, 1.0, 64), test::cylinderMesh("c", 0.3, 1.3, 56)},
                   {Mat4::identity(), rotationAxisAngle({1, 0, 0}, 90),
                    rotationAxisAngle({1, 2, 3}, 40), Mat4::identity()}));
  const ShapeGraph gc = congruence(cylinders);
  expectConsistent(gc, 4);
  EXPECT_EQ(gc.certified_copies, 0u);
  EXPECT_TRUE(sameClass(gc, 0, 1));
  EXPECT_TRUE(sameClass(gc, 0, 2));
  EXPECT_FALSE(sameClass(gc, 0, 3));
  expectSameGraph(cylinders, "re-tessellated cylinders");

  SceneMesh stretched = ellipsoid(30, 36, 0);
  for (auto& p : stretched.positions) p.x *= 1.3;
  const Model ellipsoids = build(
      placed({ellipsoid(30, 36, 0), ellipsoid(26, 30, 0.5), ellipsoid(36, 40, 0.25), stretched},
             {Mat4::identity(), rotationAxisAngle({0, 1, 0}, 70),
              rotationAxisAngle({-1, 2, 0.5}, 125), Mat4::identity()}));
  const ShapeGraph ge = congruence(ellipsoids);
  expectConsistent(ge, 4);
  EXPECT_EQ(ge.certified_copies, 0u);
  EXPECT_TRUE(sameClass(ge, 0, 1));
  EXPECT_TRUE(sameClass(ge, 0, 2));
  EXPECT_FALSE(sameClass(ge, 0, 3));
  expectSameGraph(ellipsoids, "re-tessellated ellipsoids");
}

// ------------------------------------------------------------------------------------------------

void expectSortedUnique(const std::vector<SharpEdge>& edges) {
  for (size_t i = 0; i < edges.size(); ++i) {
    EXPECT_LT(edges[i].v0, edges[i].v1);
    if (i > 0) {
      const auto& p = edges[i - 1];
      const auto& e = edges[i];
      EXPECT_TRUE(std::tie(p.component, p.v0, p.v1) < std::tie(e.component, e.v0, e.v1));
    }
  }
}

SceneDesc single(const SceneMesh& mesh) {
  SceneDesc s;
  s.meshes.push_back(mesh);
  s.nodes.push_back({mesh.name, 0, Mat4::identity()});
  return s;
}

TEST(SharpEdges, CubeHasTwelve) {
  const Model model = build(test::unitCube());
  const auto edges = findSharpEdges(model, {});
  EXPECT_EQ(edges.size(), 12u);
  expectSortedUnique(edges);
}

TEST(SharpEdges, SplitVertexBoxGivesTheSameTwelveAfterWelding) {
  const Model split = build(single(test::splitBoxMesh("b", {-1, -0.5, -0.3}, {1, 0.5, 0.3})));
  const Model shared = build(single(test::boxMesh("b", {-1, -0.5, -0.3}, {1, 0.5, 0.3})));
  const auto a = findSharpEdges(split, {});
  const auto b = findSharpEdges(shared, {});
  ASSERT_EQ(a.size(), 12u);
  ASSERT_EQ(b.size(), 12u);
  // Same geometric edges (compare endpoint positions, vertex numbering differs).
  auto keys = [](const Model& m, const std::vector<SharpEdge>& es) {
    std::set<std::array<float, 6>> out;
    for (const auto& e : es) {
      Vec3f p = m.vertices[e.v0], q = m.vertices[e.v1];
      if (std::tie(q.x, q.y, q.z) < std::tie(p.x, p.y, p.z)) std::swap(p, q);
      out.insert({p.x, p.y, p.z, q.x, q.y, q.z});
    }
    return out;
  };
  EXPECT_EQ(keys(split, a), keys(shared, b));
}

TEST(SharpEdges, FineCylinderHasOnlyTheRimEdges) {
  const int segments = 64;
  const Model model = build(single(test::cylinderMesh("cyl", 0.5, 1.0, segments)));
  const auto edges = findSharpEdges(model, {});
  EXPECT_EQ(edges.size(), static_cast<size_t>(2 * segments));
  expectSortedUnique(edges);
  for (const auto& e : edges)  // rim edges join two vertices at the same height, |y| = 0.5 scale
    EXPECT_FLOAT_EQ(model.vertices[e.v0].y, model.vertices[e.v1].y);
}

TEST(SharpEdges, FlatSubdividedPlaneHasNone) {
  SceneMesh plane;
  plane.name = "plane";
  const int k = 10;
  for (int j = 0; j <= k; ++j)
    for (int i = 0; i <= k; ++i) plane.positions.push_back({i / 10.0, 0, j / 10.0});
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < k; ++i) {
      const uint32_t a = j * (k + 1) + i, b = a + 1, c = a + k + 1, d = c + 1;
      plane.triangles.push_back({a, c, d});
      plane.triangles.push_back({a, d, b});
    }
  EXPECT_TRUE(findSharpEdges(build(single(plane)), {}).empty());
}

TEST(SharpEdges, InconsistentWindingDoesNotCreateSharpEdges) {
  SceneMesh box = test::boxMesh("b", {-1, -1, -1}, {1, 1, 1});
  std::swap(box.triangles[0][1], box.triangles[0][2]);  // one face triangle flipped
  EXPECT_EQ(findSharpEdges(build(single(box)), {}).size(), 12u);
}

TEST(SharpEdges, BoundaryAndNonManifoldEdgesAreNotSharp) {
  // Open box (no top): the 4 rim edges are boundary edges.
  SceneMesh box = test::boxMesh("b", {-1, -1, -1}, {1, 1, 1});
  box.triangles.erase(box.triangles.begin() + 6, box.triangles.begin() + 8);  // +y face
  EXPECT_EQ(findSharpEdges(build(single(box)), {}).size(), 8u);

  // Three perpendicular fins on one edge: non-manifold with three distinct half-planes, not sharp
  // (D-sharp-2); their other edges are boundary.
  SceneMesh fins;
  fins.name = "fins";
  fins.positions = {{0, 0, 0}, {0, 0, 1}, {1, 0, 0.5}, {0, 1, 0.5}, {-1, 0, 0.5}};
  fins.triangles = {{0, 1, 2}, {0, 1, 3}, {0, 1, 4}};
  EXPECT_TRUE(findSharpEdges(build(single(fins)), {}).empty());
}

TEST(SharpEdges, FacesStoredTwiceKeepTheBoxEdgesFlaggedNonManifold) {
  // D-sharp-2 (BoxAnimated's outer_box): every face stored twice, in the same or the opposite
  // winding, gives every edge four faces on two half-planes: the 12 box edges are sharp and
  // flagged, the face diagonals (two half-planes 180° apart) are not.
  for (bool reversed : {false, true}) {
    SceneMesh box = test::boxMesh("b", {-1, -1, -1}, {1, 1, 1});
    const size_t n = box.triangles.size();
    for (size_t t = 0; t < n; ++t) {
      auto tri = box.triangles[t];
      if (reversed) std::swap(tri[1], tri[2]);
      box.triangles.push_back(tri);
    }
    const Model model = build(single(box));
    const auto edges = findSharpEdges(model, {});
    ASSERT_EQ(edges.size(), 12u) << reversed;
    for (const SharpEdge& e : edges) EXPECT_TRUE(e.non_manifold);
    SharpEdgeOptions manifold_only;
    manifold_only.non_manifold = false;
    EXPECT_TRUE(findSharpEdges(model, manifold_only).empty()) << reversed;
    SharpEdgeOptions right_angles_not_sharp;
    right_angles_not_sharp.min_normal_angle_deg = 95;
    EXPECT_TRUE(findSharpEdges(model, right_angles_not_sharp).empty()) << reversed;
  }
  // One face (2 triangles) stored twice: its 4 edges have 3 faces (flagged), the other 8 are
  // manifold.
  SceneMesh box = test::boxMesh("b", {-1, -1, -1}, {1, 1, 1});
  box.triangles.push_back(box.triangles[0]);
  box.triangles.push_back(box.triangles[1]);
  const auto edges = findSharpEdges(build(single(box)), {});
  ASSERT_EQ(edges.size(), 12u);
  EXPECT_EQ(std::count_if(edges.begin(), edges.end(), [](const SharpEdge& e) { return e.non_manifold; }), 4);
  // A flat quad stored twice (opposite windings): its diagonal has four faces on two half-planes
  // 180° apart, not sharp. (Its rim edges have two faces folded onto each other, which D-sharp-1
  // calls sharp; they are manifold and not flagged.)
  SceneMesh plane;
  plane.name = "plane";
  plane.positions = {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}};
  plane.triangles = {{0, 1, 2}, {0, 2, 3}, {0, 2, 1}, {0, 3, 2}};
  const auto flat = findSharpEdges(build(single(plane)), {});
  EXPECT_EQ(flat.size(), 4u);
  for (const SharpEdge& e : flat) EXPECT_FALSE(e.non_manifold);
}

TEST(SharpEdges, ThresholdIsTheAngleBetweenNormals) {
  // D-sharp-1: a 90° box corner is sharp with the default 80°, and not sharp when the threshold is
  // 95°.
  const Model model = build(test::unitCube());
  SharpEdgeOptions options;
  options.min_normal_angle_deg = 95;
  EXPECT_TRUE(findSharpEdges(model, options).empty());
  options.min_normal_angle_deg = 85;
  EXPECT_EQ(findSharpEdges(model, options).size(), 12u);
}

TEST(SharpEdges, EdgesNeverPairAcrossComponents) {
  const Model model = build(test::table());
  const auto edges = findSharpEdges(model, {});
  EXPECT_EQ(edges.size(), 5u * 12u);
  expectSortedUnique(edges);
  for (const auto& e : edges) {
    EXPECT_TRUE(std::binary_search(model.components[e.component].vertices.begin(),
                                   model.components[e.component].vertices.end(), e.v0));
  }
}

}  // namespace
}  // namespace bwthumb::engine
