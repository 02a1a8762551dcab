// SPDX-License-Identifier: GPL-3.0-or-later
// The fill-pattern style (issue #17; Kratt et al. §5-§6) on analytic scenes: ranking evidence,
// clipping bounds, axes, congruence, determinism, hostile inputs, outputs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <set>

#include "bwthumb/engine.h"
#include "bwthumb/styles/fill/fill.h"
#include "gltf_validator.h"
#include "scenes.h"
#include "test_paths.h"

namespace bwthumb::engine::fill {
namespace {

using test::SceneDesc;
using test::SceneMesh;

SceneMesh coneMesh(double radius, double height, int sides) {
  SceneMesh m;
  m.name = "cone";
  m.positions.push_back({0, height / 2, 0});   // apex
  m.positions.push_back({0, -height / 2, 0});  // base centre
  for (int s = 0; s < sides; ++s) {
    const double a = 2 * std::numbers::pi * s / sides;
    m.positions.push_back({radius * std::cos(a), -height / 2, radius * std::sin(a)});
  }
  for (int s = 0; s < sides; ++s) {
    const uint32_t a = 2 + static_cast<uint32_t>(s), b = 2 + static_cast<uint32_t>((s + 1) % sides);
    m.triangles.push_back({0, b, a});  // lateral, outward (counter-clockwise from outside)
    m.triangles.push_back({1, a, b});  // base, facing -Y
  }
  return m;
}

SceneMesh sphereMesh(double radius, int rings, int sectors) {
  SceneMesh m;
  m.name = "sphere";
  for (int r = 0; r <= rings; ++r) {
    const double phi = std::numbers::pi * r / rings;
    for (int s = 0; s < sectors; ++s) {
      const double th = 2 * std::numbers::pi * s / sectors;
      m.positions.push_back({radius * std::sin(phi) * std::cos(th), radius * std::cos(phi),
                             radius * std::sin(phi) * std::sin(th)});
    }
  }
  auto at = [&](int r, int s) { return static_cast<uint32_t>(r * sectors + (s % sectors)); };
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < sectors; ++s) {
      // Outward: (r,s) -> (r,s+1) -> (r+1,s) seen from outside is clockwise; flip.
      if (r > 0) m.triangles.push_back({at(r, s), at(r, s + 1), at(r + 1, s)});
      if (r + 1 < rings) m.triangles.push_back({at(r, s + 1), at(r + 1, s + 1), at(r + 1, s)});
    }
  return m;
}

// A tube of radius r along half a circle of radius R in the XY plane (a lamp's stem, a bent
// leg), capped at both ends.
SceneMesh arcTubeMesh(double big_r, double r, int steps, int sides) {
  SceneMesh m;
  m.name = "arc";
  for (int i = 0; i <= steps; ++i) {
    const double th = std::numbers::pi * i / steps;
    const Vec3 c{big_r * std::cos(th), big_r * std::sin(th), 0}, n{std::cos(th), std::sin(th), 0};
    for (int j = 0; j < sides; ++j) {
      const double ph = 2 * std::numbers::pi * j / sides;
      m.positions.push_back(c + n * (r * std::cos(ph)) + Vec3{0, 0, r * std::sin(ph)});
    }
  }
  const uint32_t S = static_cast<uint32_t>(sides);
  auto at = [&](int i, int j) { return static_cast<uint32_t>(i) * S + static_cast<uint32_t>(j % sides); };
  for (int i = 0; i < steps; ++i)
    for (int j = 0; j < sides; ++j) {
      m.triangles.push_back({at(i, j), at(i + 1, j), at(i, j + 1)});
      m.triangles.push_back({at(i, j + 1), at(i + 1, j), at(i + 1, j + 1)});
    }
  const uint32_t c0 = static_cast<uint32_t>(m.positions.size());
  m.positions.push_back({big_r, 0, 0});
  m.positions.push_back({-big_r, 0, 0});
  for (int j = 0; j < sides; ++j) {
    m.triangles.push_back({c0, at(0, j + 1), at(0, j)});
    m.triangles.push_back({c0 + 1, at(steps, j), at(steps, j + 1)});
  }
  return m;
}

SceneDesc single(SceneMesh mesh, Mat4 world = Mat4::identity()) {
  SceneDesc s;
  s.nodes.push_back({mesh.name, 0, world});
  s.meshes.push_back(std::move(mesh));
  return s;
}

struct Run {
  Model model;
  ShapeGraph shapes;
  Result<Stylized> result = makeError(ErrorCode::kInternal, "not run");
};

Run stylizeScene(const SceneDesc& scene, FillOptions options = {}) {
  Run r;
  auto model = buildModel(test::toSoup(scene), {});
  EXPECT_TRUE(model.ok());
  if (!model.ok()) return r;
  r.model = std::move(model).value();
  r.shapes = findCongruentComponents(r.model, {}, Deadline::never());
  r.result = stylize(r.model, r.shapes, options, Deadline::never());
  return r;
}

FillOptions fast(uint32_t resolution = 64) {
  FillOptions o;
  o.resolution = resolution;
  return o;
}

// The sphere's winding is checked by the model: the inside vote must find a volume.
TEST(FillScenes, SphereMeshIsOutwardWound) {
  auto m = sphereMesh(1, 12, 16);
  double volume = 0;
  for (const auto& t : m.triangles)
    volume += dot(m.positions[t[0]], cross(m.positions[t[1]], m.positions[t[2]])) / 6;
  EXPECT_NEAR(volume, 4.0 / 3 * std::numbers::pi, 0.5);
  auto c = coneMesh(1, 2, 24);
  volume = 0;
  for (const auto& t : c.triangles)
    volume += dot(c.positions[t[0]], cross(c.positions[t[1]], c.positions[t[2]])) / 6;
  EXPECT_NEAR(volume, std::numbers::pi * 2 / 3, 0.1);
}

// Issue #17: a box gets crossed or parallel planes whose clipped pieces stay inside it (every
// output vertex within one voxel of the box's volume).
TEST(Fill, BoxGetsPlanesInsideTheBox) {
  const Vec3 lo{10, 20, 30}, hi{14, 22, 31.2};
  auto run = stylizeScene(single(test::boxMesh("box", lo, hi)), fast(96));
  ASSERT_TRUE(run.result.ok()) << run.result.error().internal_message;
  const Stylized& s = *run.result;
  ASSERT_EQ(s.segments.size(), 1u);
  const Segment& seg = s.segments[0];
  EXPECT_EQ(seg.evidence.shape, ShapeClass::kBox);
  const Pattern top = seg.ranking.front().pattern;
  EXPECT_TRUE(top == Pattern::kCrossedPlanes || top == Pattern::kParallelPlanes)
      << patternName(top);
  EXPECT_EQ(seg.params.pattern, top);
  ASSERT_FALSE(seg.mesh.triangles.empty());
  const double voxel_world = s.voxel / run.model.world_scale;
  for (const auto& v : seg.mesh.vertices) {
    const Vec3 p = v.toDouble();
    for (int a = 0; a < 3; ++a) {
      ASSERT_GE(p[a], lo[a] - voxel_world) << a;
      ASSERT_LE(p[a], hi[a] + voxel_world) << a;
    }
  }
  // The box's PCA main axis is its long side (x).
  EXPECT_GT(std::abs(seg.evidence.axes[0].x), 0.99);
  EXPECT_GT(seg.evidence.eigenvalues[0], seg.evidence.eigenvalues[1]);
}

// §5.3: three equal eigenvalues -> crossed planes.
TEST(Fill, CubeGetsCrossedPlanes) {
  auto run = stylizeScene(single(test::boxMesh("cube", {-1, -1, -1}, {1, 1, 1})), fast());
  ASSERT_TRUE(run.result.ok());
  const Segment& seg = run.result->segments[0];
  EXPECT_NEAR(seg.evidence.ratio31, 1.0, 0.05);
  EXPECT_EQ(seg.ranking.front().pattern, Pattern::kCrossedPlanes);
}

// §5.3: one dominant eigenvalue -> parallel planes along the main component.
TEST(Fill, LongBoxGetsParallelPlanes) {
  auto run = stylizeScene(single(test::boxMesh("bar", {0, 0, 0}, {4, 1, 1})), fast());
  ASSERT_TRUE(run.result.ok());
  const Segment& seg = run.result->segments[0];
  EXPECT_EQ(seg.ranking.front().pattern, Pattern::kParallelPlanes);
  EXPECT_GT(std::abs(seg.params.axes[0].x), 0.99);
  EXPECT_GE(seg.params.count, 4u);
}

// Issue #17: a cylinder gets rings perpendicular to its axis.
TEST(Fill, CylinderGetsRingsPerpendicularToItsAxis) {
  // Axis along Y, then tilted about Z by 30 degrees so the axis is no coordinate axis.
  auto run = stylizeScene(single(test::cylinderMesh("cyl", 0.5, 3.0, 48), test::rotationZ(30)),
                          fast(96));
  ASSERT_TRUE(run.result.ok());
  const Segment& seg = run.result->segments[0];
  EXPECT_EQ(seg.evidence.shape, ShapeClass::kCylinder);
  EXPECT_EQ(seg.ranking.front().pattern, Pattern::kRings);
  const Vec3 axis{-std::sin(std::numbers::pi / 6), std::cos(std::numbers::pi / 6), 0};
  EXPECT_GT(std::abs(dot(seg.params.axes[0], axis)), 0.995);
  ASSERT_FALSE(seg.mesh.triangles.empty());
  // The rings are slabs perpendicular to the axis: every vertex lies within the slab of a ring
  // (half a thickness plus one voxel from a plane (k + 1/2) * spacing along the axis, D-fill-13).
  const double scale = run.model.world_scale;
  const double tol = 0.5 * seg.params.thickness + 1.5 * run.result->voxel;
  for (const auto& v : seg.mesh.vertices) {
    const Vec3 p = (v.toDouble() - run.model.world_center) * scale;
    const double u = dot(p - seg.params.origin, seg.params.axes[0]);
    const double sp = seg.params.spacing[0];
    const double off = std::abs(u - sp * (std::floor(u / sp) + 0.5));
    ASSERT_LE(off, tol);
  }
}

// D-fill-14: a thin curved tube (a lamp's stem) is thin and tube-like; it gets a coil about its
// centreline (one piece that stays inside the tube), where rings cut it into beads.
TEST(Fill, ThinCurvedTubeGetsACoilAlongItsCentreline) {
  const double big_r = 2.0, r = 0.09;
  auto run = stylizeScene(single(arcTubeMesh(big_r, r, 64, 16)), fast(128));
  ASSERT_TRUE(run.result.ok()) << run.result.error().internal_message;
  ASSERT_EQ(run.result->segments.size(), 1u);
  const Segment& seg = run.result->segments[0];
  EXPECT_TRUE(seg.evidence.thin);
  EXPECT_NEAR(seg.evidence.tube_radius / run.model.world_scale, r, 0.5 * r);
  // The centreline is the half circle: pi R long (normalised: times world_scale).
  EXPECT_NEAR(seg.evidence.centreline_length / run.model.world_scale, std::numbers::pi * big_r, 0.6);
  EXPECT_EQ(seg.ranking.front().pattern, Pattern::kSpirals);
  EXPECT_EQ(seg.ranking[1].pattern, Pattern::kSplines);
  EXPECT_TRUE(seg.params.along_centreline);
  EXPECT_EQ(run.result->pieces, 1u);
  EXPECT_GE(seg.params.count, 8u);  // turns of the coil
  const double tol = r + 1.5 * run.result->voxel / run.model.world_scale;
  for (const auto& v : seg.mesh.vertices) {
    const Vec3 p = v.toDouble();
    const double off = std::hypot(std::hypot(p.x, p.y) - big_r, p.z);
    ASSERT_LE(off, tol);
  }
  // The spline follows the centreline too: one piece.
  FillOptions o = fast(128);
  o.pattern = Pattern::kSplines;
  auto splines = stylizeScene(single(arcTubeMesh(big_r, r, 64, 16)), o);
  ASSERT_TRUE(splines.result.ok());
  EXPECT_EQ(splines.result->pieces, 1u);
  // What the coil replaces: rings on the thin tube fall apart into beads.
  o.pattern = Pattern::kRings;
  auto rings = stylizeScene(single(arcTubeMesh(big_r, r, 64, 16)), o);
  ASSERT_TRUE(rings.result.ok());
  EXPECT_GT(rings.result->pieces, 4u);
}

// D-fill-14: plates, bars and cubes are not thin tubes.
TEST(Fill, PlatesBarsAndCubesAreNotThin) {
  for (const auto& [lo, hi] : {std::pair<Vec3, Vec3>{{0, 0, 0}, {4, 4, 0.2}},
                               std::pair<Vec3, Vec3>{{0, 0, 0}, {4, 1, 1}},
                               std::pair<Vec3, Vec3>{{0, 0, 0}, {1, 1, 1}}}) {
    auto run = stylizeScene(single(test::boxMesh("b", lo, hi)), fast(96));
    ASSERT_TRUE(run.result.ok());
    EXPECT_FALSE(run.result->segments[0].evidence.thin) << hi.x << " " << hi.y << " " << hi.z;
    EXPECT_NE(run.result->segments[0].ranking.front().pattern, Pattern::kSpirals);
  }
}

// D-fill-15, D-fill-16: crossed planes are meshed slab by slab: every slab is one closed piece of
// a few hundred triangles (the union's crossings made the decimation fail and keep every
// triangle), and a component of the thumbnail's model, so the B&W style can colour and halo the
// slabs apart; the GLB keeps one node per segment.
TEST(Fill, SlabsAreSeparateSmallPiecesAndThumbnailComponents) {
  FillOptions o = fast(96);
  o.pattern = Pattern::kCrossedPlanes;
  auto run = stylizeScene(single(test::boxMesh("cube", {-1, -1, -1}, {1, 1, 1})), o);
  ASSERT_TRUE(run.result.ok());
  const Segment& seg = run.result->segments[0];
  ASSERT_EQ(seg.piece_of_triangle.size(), seg.mesh.triangles.size());
  std::set<uint32_t> pieces(seg.piece_of_triangle.begin(), seg.piece_of_triangle.end());
  EXPECT_GE(seg.params.count, 14u);  // 8 slabs per family on a cube (D-fill-5), some may miss
  EXPECT_EQ(pieces.size(), seg.params.count);
  EXPECT_EQ(run.result->pieces, seg.params.count);  // each slab one closed plate
  EXPECT_LT(seg.mesh.triangles.size(), 400u * seg.params.count);
  EXPECT_GT(seg.raw_triangles, 20u * seg.mesh.triangles.size());
  // Each slab is closed and manifold on its own.
  for (uint32_t piece : pieces) {
    std::vector<std::array<uint32_t, 3>> tris;
    for (size_t t = 0; t < seg.mesh.triangles.size(); ++t)
      if (seg.piece_of_triangle[t] == piece) tris.push_back(seg.mesh.triangles[t]);
    std::map<std::pair<uint32_t, uint32_t>, int> directed;
    for (const auto& t : tris)
      for (int e = 0; e < 3; ++e) ++directed[{t[e], t[(e + 1) % 3]}];
    for (const auto& [edge, n] : directed) {
      ASSERT_EQ(n, 1);
      ASSERT_EQ(directed.count({edge.second, edge.first}), 1u);
    }
  }
  auto model = buildModel(toSoup(*run.result), {});
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(model->components.size(), pieces.size());
  auto glb = writeGlb(*run.result);
  ASSERT_TRUE(glb.ok());
  EXPECT_LT(glb->size(), 1000000u);
  // Growth patterns have no separable pieces.
  o.pattern = Pattern::kBranches;
  auto branches = stylizeScene(single(test::boxMesh("cube", {-1, -1, -1}, {1, 1, 1})), o);
  ASSERT_TRUE(branches.result.ok());
  EXPECT_TRUE(branches.result->segments[0].piece_of_triangle.empty());
}

// D-fill-16: the adaptive meshing and the decimation to the error bound keep a curved segment's
// slab caps on its surface: every vertex of crossed planes on a sphere within one voxel of it.
TEST(Fill, SlabPiecesOnASphereStayWithinAVoxelOfIt) {
  FillOptions o = fast(96);
  o.pattern = Pattern::kCrossedPlanes;
  auto run = stylizeScene(single(sphereMesh(1, 24, 32)), o);
  ASSERT_TRUE(run.result.ok());
  const Segment& seg = run.result->segments[0];
  ASSERT_FALSE(seg.mesh.triangles.empty());
  const double voxel_world = run.result->voxel / run.model.world_scale;
  for (const auto& v : seg.mesh.vertices) ASSERT_LE(length(v.toDouble()), 1.0 + voxel_world);
  EXPECT_LT(seg.mesh.triangles.size(), seg.raw_triangles);
  // A sheet without volume (thickened, D-fill-2; ToyCar's ground): slabs across it are thin
  // ribbons, which must not come out as spikes.
  SceneMesh sheet;
  sheet.name = "sheet";
  sheet.positions = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  sheet.triangles = {{0, 1, 2}, {0, 2, 3}};
  auto flat = stylizeScene(single(sheet), o);
  ASSERT_TRUE(flat.result.ok());
  const Segment& plate = flat.result->segments[0];
  ASSERT_TRUE(plate.evidence.thickened);
  ASSERT_FALSE(plate.mesh.triangles.empty());
  const double h_world = flat.result->voxel / flat.model.world_scale;
  const double half_wall = std::max(1.5 * h_world, 0.75 * plate.params.thickness / flat.model.world_scale);
  for (const auto& v : plate.mesh.vertices) ASSERT_LE(std::abs(v.z), half_wall + h_world);
}

// Issue #17: a cone is classified cone-like (RANSAC, §5.1) and gets rings first (§5.3).
TEST(Fill, ConeIsConeLike) {
  auto run = stylizeScene(single(coneMesh(1.0, 2.5, 64)), fast(96));
  ASSERT_TRUE(run.result.ok());
  const Segment& seg = run.result->segments[0];
  EXPECT_EQ(seg.evidence.shape, ShapeClass::kCone)
      << "cone " << seg.evidence.coverage[3] << " cyl " << seg.evidence.coverage[2] << " plane "
      << seg.evidence.coverage[0];
  EXPECT_EQ(seg.ranking.front().pattern, Pattern::kRings);
}

TEST(Fill, SphereIsEllipsoidLikeAndGetsCrossedPlanes) {
  auto run = stylizeScene(single(sphereMesh(1, 24, 32)), fast());
  ASSERT_TRUE(run.result.ok());
  const Segment& seg = run.result->segments[0];
  EXPECT_EQ(seg.evidence.shape, ShapeClass::kEllipsoid);
  EXPECT_EQ(seg.ranking.front().pattern, Pattern::kCrossedPlanes);  // §7.1: the elk's wheels
}

// §3: symmetric parts are stylized the same way. Two congruent bars (one rotated), and a cube.
TEST(Fill, CongruentSegmentsGetTheSamePattern) {
  SceneDesc s;
  s.meshes.push_back(test::boxMesh("bar", {-1, -0.3, -0.2}, {1, 0.3, 0.2}));
  s.meshes.push_back(test::boxMesh("cube", {-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5}));
  s.nodes.push_back({"a", 0, test::translation({-3, 0, 0})});
  s.nodes.push_back({"b", 0, test::translation({3, 0, 0}) * test::rotationY(90)});
  s.nodes.push_back({"c", 1, test::translation({0, 3, 0})});
  auto run = stylizeScene(s, fast(96));
  ASSERT_TRUE(run.result.ok());
  const auto& segs = run.result->segments;
  ASSERT_EQ(segs.size(), 3u);
  std::map<uint32_t, std::set<Pattern>> by_class;
  for (const auto& seg : segs) by_class[seg.congruence_class].insert(seg.params.pattern);
  EXPECT_EQ(by_class.size(), 2u);
  for (const auto& [cls, patterns] : by_class) EXPECT_EQ(patterns.size(), 1u) << cls;
  // The two bars share the ranking of the first.
  const Segment* bars[2] = {nullptr, nullptr};
  int nb = 0;
  for (const auto& seg : segs)
    if (seg.evidence.ratio21 < 0.5 && nb < 2) bars[nb++] = &seg;
  ASSERT_EQ(nb, 2);
  EXPECT_EQ(bars[0]->ranking_from, bars[1]->ranking_from);
  EXPECT_EQ(bars[0]->params.pattern, bars[1]->params.pattern);
}

TEST(Fill, SameSeedSameBytesOtherSeedOtherGrowth) {
  FillOptions o = fast();
  o.pattern = Pattern::kVoronoi;
  auto scene = single(sphereMesh(1, 16, 24));
  auto a = stylizeScene(scene, o), b = stylizeScene(scene, o);
  ASSERT_TRUE(a.result.ok() && b.result.ok());
  auto ga = writeGlb(*a.result), gb = writeGlb(*b.result);
  ASSERT_TRUE(ga.ok() && gb.ok());
  EXPECT_EQ(*ga, *gb);
  o.seed = 2;
  auto c = stylizeScene(scene, o);
  ASSERT_TRUE(c.result.ok());
  auto gc = writeGlb(*c.result);
  ASSERT_TRUE(gc.ok());
  EXPECT_NE(*ga, *gc);
}

// Every pattern on a sphere: a non-empty mesh, closed (every edge used twice) for the volume
// patterns, and a GLB that loads back through our own loader with the same triangle count.
TEST(Fill, EveryPatternOnASphereGivesAMeshAndALoadableGlb) {
  auto scene = single(sphereMesh(1, 16, 24));
  for (int dec = 0; dec < 2; ++dec)
  for (Pattern p : kAllPatterns) {
    FillOptions o = fast();
    o.pattern = p;
    o.decimate = dec != 0;
    auto run = stylizeScene(scene, o);
    ASSERT_TRUE(run.result.ok()) << patternName(p);
    const Segment& seg = run.result->segments[0];
    EXPECT_EQ(seg.params.pattern, p);
    EXPECT_GT(seg.mesh.triangles.size(), 20u) << patternName(p);
    EXPECT_GT(seg.params.count, 0u) << patternName(p);
    std::map<std::pair<uint32_t, uint32_t>, int> edges;
    for (const auto& t : seg.mesh.triangles)
      for (int e = 0; e < 3; ++e) {
        const uint32_t a = t[static_cast<size_t>(e)], b = t[static_cast<size_t>((e + 1) % 3)];
        ++edges[{std::min(a, b), std::max(a, b)}];
      }
    size_t open = 0;
    for (const auto& [edge, n] : edges) open += n != 2;
    EXPECT_EQ(open, 0u) << patternName(p) << " decimate " << dec;
    auto glb = writeGlb(*run.result);
    ASSERT_TRUE(glb.ok());
    auto soup = loadGltf(ModelInput{ByteView(glb->data(), glb->size()), {}}, {}, Limits{});
    ASSERT_TRUE(soup.ok()) << patternName(p);
    EXPECT_EQ(soup->triangleCount(), seg.mesh.triangles.size());
  }
}

// Hostile inputs: an open box (one face missing), a single triangle, a flat plate without volume.
TEST(Fill, HostileInputsGiveAResultOrAClearError) {
  SceneMesh open = test::boxMesh("open", {-1, -1, -1}, {1, 1, 1});
  open.triangles.resize(10);  // drop the last face
  SceneMesh tri;
  tri.name = "tri";
  tri.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  tri.triangles = {{0, 1, 2}};
  SceneMesh plate;
  plate.name = "plate";
  plate.positions = {{-1, 0, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, 1}};
  plate.triangles = {{0, 2, 1}, {0, 3, 2}};
  for (const SceneMesh& m : {open, tri, plate}) {
    auto run = stylizeScene(single(m), fast());
    if (!run.result.ok()) {
      EXPECT_FALSE(run.result.error().public_message.empty()) << m.name;
      continue;
    }
    const Segment& seg = run.result->segments[0];
    EXPECT_FALSE(seg.mesh.triangles.empty()) << m.name;
    EXPECT_EQ(seg.evidence.thickened, m.name != "open") << m.name;
    auto glb = writeGlb(*run.result);
    EXPECT_TRUE(glb.ok()) << m.name;
  }
  // The open box is still read as a solid (D-fill-1): most of its interior votes inside.
  auto run = stylizeScene(single(open), fast());
  ASSERT_TRUE(run.result.ok());
  const double expected = std::pow(64.0 / 2, 3) * 8;  // (2 / h)^3 voxels for a [-1,1]^3 box
  EXPECT_GT(static_cast<double>(run.result->segments[0].evidence.interior_voxels), 0.9 * expected);
}

TEST(Fill, ExplicitPatternPerSegmentAndBadOptions) {
  SceneDesc s;
  s.meshes.push_back(test::boxMesh("a", {-1, -1, -1}, {0, 0, 0}));
  s.meshes.push_back(test::boxMesh("b", {1, 1, 1}, {2, 3, 2}));
  s.nodes.push_back({"a", 0, Mat4::identity()});
  s.nodes.push_back({"b", 1, Mat4::identity()});
  FillOptions o = fast();
  o.segment_pattern[1] = Pattern::kTubes;
  auto run = stylizeScene(s, o);
  ASSERT_TRUE(run.result.ok());
  EXPECT_EQ(run.result->segments[1].params.pattern, Pattern::kTubes);
  o.segment_pattern[7] = Pattern::kTubes;
  auto bad = stylizeScene(s, o);
  ASSERT_FALSE(bad.result.ok());
  EXPECT_EQ(bad.result.error().code, ErrorCode::kInvalidParameter);
  FillOptions r;
  r.resolution = 4;
  EXPECT_FALSE(validate(r).empty());
  auto model = buildModel(test::toSoup(s), {});
  ASSERT_TRUE(model.ok());
  auto expired = stylize(*model, ShapeGraph{}, fast(), Deadline::after(std::chrono::milliseconds(-1)));
  ASSERT_FALSE(expired.ok());
  EXPECT_EQ(expired.error().code, ErrorCode::kDeadlineExceeded);
}

// Printable (issue #17 item 6): one closed, manifold piece. Every edge has exactly two triangles,
// the mesh is one connected piece, and it contains the connectors' count of joins.
TEST(Fill, PrintableIsOneClosedManifoldPiece) {
  SceneDesc s;
  s.meshes.push_back(test::boxMesh("bar", {-1, -0.3, -0.2}, {1, 0.3, 0.2}));
  s.nodes.push_back({"a", 0, test::translation({-1.5, 0, 0})});
  s.nodes.push_back({"b", 0, test::translation({1.5, 0, 0})});
  for (Pattern p : {Pattern::kCrossedPlanes, Pattern::kRings, Pattern::kVoronoi}) {
    FillOptions o = fast(96);
    o.printable = true;
    o.pattern = p;
    auto run = stylizeScene(s, o);
    ASSERT_TRUE(run.result.ok());
    const Stylized& st = *run.result;
    EXPECT_EQ(st.pieces, 1u) << patternName(p);
    EXPECT_GE(st.connectors, 1u) << patternName(p);  // two separate bars at least
    std::map<std::pair<uint32_t, uint32_t>, int> edges;
    for (const auto& t : st.combined.triangles)
      for (int e = 0; e < 3; ++e) {
        const uint32_t a = t[static_cast<size_t>(e)], b = t[static_cast<size_t>((e + 1) % 3)];
        ++edges[{std::min(a, b), std::max(a, b)}];
      }
    size_t bad = 0;
    for (const auto& [edge, n] : edges) bad += n != 2;
    EXPECT_EQ(bad, 0u) << patternName(p);
    auto glb = writeGlb(st);
    ASSERT_TRUE(glb.ok());
  }
}

// The thumbnail: the stylized model through the B&W pipeline, both as a soup and as GLB bytes.
TEST(Fill, ThumbnailThroughTheBwPipeline) {
  auto run = stylizeScene(single(test::boxMesh("box", {0, 0, 0}, {3, 2, 1})), fast());
  ASSERT_TRUE(run.result.ok());
  MeshSoup soup = toSoup(*run.result);
  EXPECT_EQ(soup.triangleCount(), run.result->segments[0].mesh.triangles.size());
  auto model = buildModel(soup, {});
  ASSERT_TRUE(model.ok());
  EXPECT_GE(model->components.size(), 1u);
  auto glb = writeGlb(*run.result);
  ASSERT_TRUE(glb.ok());
  AnalysisOptions ao;
  ao.internal_long_side = 400;
  auto a = Engine::analyse(ModelInput{ByteView(glb->data(), glb->size()), {}}, ao, Limits{},
                           Deadline::never());
  ASSERT_TRUE(a.ok()) << a.error().internal_message;
  OutputRequest r;
  r.format = Format::kPng;
  r.width = r.height = 128;
  r.width_px = widthForSize(128, 400, 5);
  auto outs = Engine::renderAll(*a, {r}, Limits{}, Deadline::never());
  ASSERT_TRUE(outs.ok());
  ASSERT_EQ(outs->size(), 1u);
  EXPECT_GT((*outs)[0].bytes.size(), 100u);
  EXPECT_EQ((*outs)[0].bytes[1], 'P');  // \x89PNG
}

// The Khronos glTF-Validator on every pattern's GLB (and a printable one): 0 errors. Skips when
// node or the npm package gltf-validator is missing (scripts/install-deps.sh --tests).
TEST(FillGlb, KhronosValidatorReportsNoErrors) {
  if (std::system("node --version > /dev/null 2>&1") != 0) GTEST_SKIP() << "node is not installed";
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("bwthumb-fill-glb-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::vector<std::filesystem::path> files;
  auto scene = single(sphereMesh(1, 16, 24));
  for (int printable = 0; printable < 2; ++printable)
    for (Pattern p : kAllPatterns) {
      if (printable && p != Pattern::kSplines) continue;
      FillOptions o = fast();
      o.pattern = p;
      o.printable = printable != 0;
      auto run = stylizeScene(scene, o);
      ASSERT_TRUE(run.result.ok());
      auto glb = writeGlb(*run.result);
      ASSERT_TRUE(glb.ok());
      const auto path = dir / (std::string(patternName(p)) + (printable ? "-printable" : "") + ".glb");
      std::ofstream(path, std::ios::binary)
          .write(reinterpret_cast<const char*>(glb->data()), static_cast<std::streamsize>(glb->size()));
      files.push_back(path);
    }
  const auto [code, output] = bwthumb::test::runGltfValidator(files);
  std::filesystem::remove_all(dir);
  if (code == 77) GTEST_SKIP() << output;
  EXPECT_EQ(code, 0) << output;
}

}  // namespace
}  // namespace bwthumb::engine::fill
