// SPDX-License-Identifier: GPL-3.0-or-later
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <random>

#include "bwthumb/core/model.h"
#include "scenes.h"

namespace bwthumb::engine {
namespace {

TEST(Model, SplitCubeWeldsToEightVerticesOneComponent) {
  test::SceneDesc s;
  s.meshes.push_back(test::splitBoxMesh("b", {-1, -1, -1}, {1, 1, 1}));
  s.nodes.push_back({"b", 0, Mat4::identity()});
  auto model = buildModel(test::toSoup(s), {});
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(model->vertices.size(), 8u);
  EXPECT_EQ(model->triangles.size(), 12u);
  ASSERT_EQ(model->components.size(), 1u);
  EXPECT_NEAR(model->components[0].area, 24.0, 1e-9);
}

TEST(Model, NormalisesLongestSideToMinusOneOne) {
  test::SceneDesc s;
  s.meshes.push_back(test::boxMesh("b", {10, 20, 30}, {14, 21, 31}));
  s.nodes.push_back({"b", 0, Mat4::identity()});
  auto model = buildModel(test::toSoup(s), {});
  ASSERT_TRUE(model.ok());
  Aabb box;
  for (const auto& v : model->vertices) box.extend(v.toDouble());
  EXPECT_NEAR(box.lo.x, -1, 1e-6);
  EXPECT_NEAR(box.hi.x, 1, 1e-6);
  EXPECT_NEAR(box.hi.y - box.lo.y, 0.5, 1e-6);
  EXPECT_NEAR(box.center().z, 0, 1e-6);
}

TEST(Model, TableHasFiveComponentsAndLegsShareMesh) {
  auto model = buildModel(test::toSoup(test::table()), {});
  ASSERT_TRUE(model.ok());
  ASSERT_EQ(model->components.size(), 5u);
  int legs = 0;
  for (const auto& c : model->components) legs += c.mesh == 1;
  EXPECT_EQ(legs, 4);
}

TEST(Model, InstancesAreNotWeldedTogether) {
  // Two boxes touching along a face stay two components: welding is per mesh instance.
  test::SceneDesc s;
  s.meshes.push_back(test::boxMesh("b", {0, 0, 0}, {1, 1, 1}));
  s.nodes.push_back({"a", 0, Mat4::identity()});
  s.nodes.push_back({"b", 0, test::translation({1, 0, 0})});
  auto model = buildModel(test::toSoup(s), {});
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(model->components.size(), 2u);
  EXPECT_EQ(model->vertices.size(), 16u);
}

TEST(Model, ThreadCountDoesNotChangeTheModel) {
  // 150 instances of a split cylinder (seams and caps weld) and of a split box, 2 big boxes: over
  // the 32k triangles from which instances are welded side by side, in groups of unequal size.
  test::SceneDesc s;
  s.meshes.push_back(test::cylinderMesh("c", 0.2, 0.5, 96));
  s.meshes.push_back(test::splitBoxMesh("b", {0, 0, 0}, {0.3, 0.2, 0.1}));
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> pos(-5, 5);
  for (int i = 0; i < 150; ++i)
    s.nodes.push_back({"n" + std::to_string(i), i % 3 == 0 ? 1 : 0,
                       test::translation({pos(rng), pos(rng), pos(rng)})});
  MeshSoup soup = test::toSoup(s);
  ASSERT_GE(soup.triangles.size(), 32768u);
  for (bool with_ids : {true, false}) {
    if (!with_ids) soup.corner_ids.clear();  // the hashing path
    ModelOptions one;
    auto reference = buildModel(soup, one, Deadline::never());
    ASSERT_TRUE(reference.ok());
    for (unsigned threads : {2u, 3u, 7u}) {
      ModelOptions o;
      o.threads = threads;
      auto m = buildModel(soup, o, Deadline::never());
      ASSERT_TRUE(m.ok());
      EXPECT_EQ(m->vertices, reference->vertices) << threads;
      EXPECT_EQ(m->triangles, reference->triangles) << threads;
      EXPECT_EQ(m->triangle_source, reference->triangle_source);
      EXPECT_EQ(m->triangle_component, reference->triangle_component);
      ASSERT_EQ(m->components.size(), reference->components.size());
    }
  }
}

TEST(Model, JitteredCornersOfALargeGridWeldAcrossCellFaces) {
  // One mesh of 64 x 64 grid vertices, each triangle corner its own loader vertex moved by up to
  // a quarter of the weld tolerance: 23814 distinct positions for the grid search, a few hundred
  // of them near a cell face. Every grid vertex welds to one vertex, the
  // first corner's position, and no two grid vertices weld.
  constexpr int kSide = 64;
  std::mt19937 rng(17);
  const double tol = 1e-5 * std::sqrt(2.0);  // weld_tolerance * the grid's diagonal, about
  std::uniform_real_distribution<double> jitter(-0.25 * tol / std::sqrt(3.0),
                                                0.25 * tol / std::sqrt(3.0));
  test::SceneMesh mesh;
  mesh.name = "grid";
  auto corner = [&](int i, int j) {
    mesh.positions.push_back(
        {i / (kSide - 1.0) + jitter(rng), j / (kSide - 1.0) + jitter(rng), jitter(rng)});
    return static_cast<uint32_t>(mesh.positions.size() - 1);
  };
  for (int i = 0; i + 1 < kSide; ++i)
    for (int j = 0; j + 1 < kSide; ++j) {
      mesh.triangles.push_back({corner(i, j), corner(i + 1, j), corner(i + 1, j + 1)});
      mesh.triangles.push_back({corner(i, j), corner(i + 1, j + 1), corner(i, j + 1)});
    }
  test::SceneDesc s;
  s.meshes.push_back(mesh);
  s.nodes.push_back({"grid", 0, Mat4::identity()});
  auto model = buildModel(test::toSoup(s), {});
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(model->vertices.size(), static_cast<size_t>(kSide * kSide));
  EXPECT_EQ(model->triangles.size(), static_cast<size_t>(2 * (kSide - 1) * (kSide - 1)));
  EXPECT_EQ(model->components.size(), 1u);
}

TEST(Model, ComponentsJoinBySharedEdgesNotSharedVertices) {
  // Two triangles sharing only a vertex are two components.
  MeshSoup soup;
  soup.instances.push_back({});
  soup.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 0}, {-1, 0, 0}, {0, -1, 0}};
  soup.triangles = {{0, 0}, {0, 0}};
  auto model = buildModel(soup, {});
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(model->components.size(), 2u);
}

TEST(Model, ComponentsAroundAHubAndANonManifoldEdge) {
  // Two open fans of 24 triangles meeting only at their hub (valence 48, more than the 32 entries
  // the edge pass sorts by insertion) are two components; three triangles on one edge are one.
  MeshSoup soup;
  soup.instances.push_back({});
  auto add = [&](Vec3f a, Vec3f b, Vec3f c) {
    soup.positions.insert(soup.positions.end(), {a, b, c});
    soup.triangles.push_back({0, 0});
  };
  const Vec3f hub{0, 0, 0};
  for (int fan = 0; fan < 2; ++fan)
    for (int i = 0; i < 24; ++i) {
      auto rim = [&](int k) {
        const float a = 0.1f * static_cast<float>(k) + (fan == 0 ? 0.0f : 3.2f);
        return Vec3f{std::cos(a), std::sin(a), fan == 0 ? 0.0f : 0.5f};
      };
      add(hub, rim(i), rim(i + 1));
    }
  const Vec3f p{5, 0, 0}, q{6, 0, 0};
  add(p, q, {5.5f, 1, 0});
  add(q, p, {5.5f, -1, 0});
  add(p, q, {5.5f, 0, 1});
  auto model = buildModel(soup, {});
  ASSERT_TRUE(model.ok());
  ASSERT_EQ(model->components.size(), 3u);
  EXPECT_EQ(model->components[0].triangles.size(), 24u);
  EXPECT_EQ(model->components[1].triangles.size(), 24u);
  EXPECT_EQ(model->components[2].triangles.size(), 3u);
}

TEST(Model, DegenerateTrianglesAreDroppedAndCounted) {
  MeshSoup soup;
  soup.instances.push_back({});
  soup.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  soup.triangles = {{0, 0}, {0, 0}};
  auto model = buildModel(soup, {});
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(model->triangles.size(), 1u);
  EXPECT_EQ(model->degenerate_dropped, 1u);
}

TEST(Model, DegeneratesAreDroppedTheSameWayByEveryWeldGroup) {
  // 40 instances of a mesh with one kept triangle, one whose corners weld into one vertex (a
  // corner 1e-7 away) and one of zero area (collinear corners): over the 32k triangles from which
  // instances are welded side by side, with and without loader vertex ids.
  test::SceneMesh mesh;
  mesh.name = "slivers";
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1e-7, 0, 0}, {0.5, 0, 0}, {2, 0, 0}};
  mesh.triangles = {{0, 1, 2}, {0, 3, 2}, {0, 4, 5}};
  test::SceneDesc s;
  s.meshes.push_back(mesh);
  s.meshes.push_back(test::cylinderMesh("c", 0.2, 0.5, 96));
  for (int i = 0; i < 160; ++i)
    s.nodes.push_back({"n" + std::to_string(i), i % 4 == 0 ? 0 : 1,
                       test::translation({3.0 * (i % 13), 2.0 * (i / 13), 0.5 * (i % 3)})});
  MeshSoup soup = test::toSoup(s);
  ASSERT_GE(soup.triangles.size(), 32768u);
  for (bool with_ids : {true, false}) {
    if (!with_ids) soup.corner_ids.clear();
    ModelOptions one;
    auto reference = buildModel(soup, one, Deadline::never());
    ASSERT_TRUE(reference.ok());
    EXPECT_EQ(reference->degenerate_dropped, 80u);
    for (uint32_t t = 0; t < reference->triangles.size(); ++t) {
      const auto& tri = reference->triangles[t];
      EXPECT_TRUE(tri[0] != tri[1] && tri[1] != tri[2] && tri[0] != tri[2]);
    }
    for (unsigned threads : {2u, 3u}) {
      ModelOptions o;
      o.threads = threads;
      auto m = buildModel(soup, o, Deadline::never());
      ASSERT_TRUE(m.ok());
      EXPECT_EQ(m->degenerate_dropped, reference->degenerate_dropped);
      EXPECT_EQ(m->vertices, reference->vertices) << threads;
      EXPECT_EQ(m->triangles, reference->triangles) << threads;
      EXPECT_EQ(m->triangle_source, reference->triangle_source);
    }
  }
}

TEST(Model, WorldBoundsComeFromEveryCorner) {
  // The weld takes the bounds from the distinct positions: a far corner used once, by the last
  // triangle of the second instance, still sets the normalisation.
  MeshSoup soup;
  soup.instances.resize(2);
  soup.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 0}, {1, 0, 0}, {0, 0, 4}};
  soup.triangles = {{0, 0}, {1, 0}};
  auto model = buildModel(soup, {});
  ASSERT_TRUE(model.ok());
  EXPECT_DOUBLE_EQ(model->world_scale, 0.5);
  EXPECT_DOUBLE_EQ(model->world_center.z, 2.0);
  EXPECT_FLOAT_EQ(model->vertices.back().z, 1.0f);
}

TEST(Model, RejectsNonFiniteAndZeroExtent) {
  MeshSoup soup;
  soup.instances.push_back({});
  soup.positions = {{0, 0, 0}, {NAN, 0, 0}, {0, 1, 0}};
  soup.triangles = {{0, 0}};
  auto bad = buildModel(soup, {});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidGeometry);
  soup.positions = {{1, 1, 1}, {1, 1, 1}, {1, 1, 1}};
  auto point = buildModel(soup, {});
  ASSERT_FALSE(point.ok());
  EXPECT_EQ(point.error().code, ErrorCode::kInvalidGeometry);
  EXPECT_EQ(buildModel(MeshSoup{}, {}).error().code, ErrorCode::kEmptyScene);
}

TEST(Obb, RotatedBoxIsRecovered) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  Mat4 rot = test::rotationY(30) * test::rotationZ(20);
  std::vector<Vec3> pts;
  for (int i = 0; i < 2000; ++i) pts.push_back(rot.transformPoint({3 * u(rng), 1 * u(rng), 0.5 * u(rng)}));
  for (int c = 0; c < 8; ++c)
    pts.push_back(rot.transformPoint({(c & 1) ? 3.0 : -3.0, (c & 2) ? 1.0 : -1.0, (c & 4) ? 0.5 : -0.5}));
  Obb box = computeObb(pts);
  EXPECT_NEAR(box.half_extents.x, 3, 0.05);
  EXPECT_NEAR(box.half_extents.y, 1, 0.05);
  EXPECT_NEAR(box.half_extents.z, 0.5, 0.05);
  EXPECT_NEAR(std::abs(dot(box.axes[0], normalize(rot.transformPoint({1, 0, 0})))), 1, 1e-3);
  EXPECT_GT(dot(cross(box.axes[0], box.axes[1]), box.axes[2]), 0.999);
}

TEST(Model, ExpiredDeadlineStopsTheWeld) {
  const MeshSoup soup = test::toSoup(test::wheels(8));
  auto model = buildModel(soup, {}, Deadline(Deadline::Clock::now()));
  ASSERT_FALSE(model.ok());
  EXPECT_EQ(model.error().code, ErrorCode::kDeadlineExceeded);
  EXPECT_TRUE(buildModel(soup, {}, Deadline::after(std::chrono::hours(1))).ok());
}

}  // namespace
}  // namespace bwthumb::engine
