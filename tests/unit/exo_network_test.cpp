// SPDX-License-Identifier: GPL-3.0-or-later
// The exoskeleton network (issue #16): analytic shapes with known answers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <queue>
#include <set>
#include <tuple>

#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/styles/exo/network.h"
#include "bwthumb/styles/exo/simplify.h"
#include "scenes.h"
#include "../../engine/styles/exo/curves_internal.h"

namespace bwthumb::engine::exo {
namespace {

using test::SceneDesc;
using test::SceneMesh;

Model modelOf(const std::vector<SceneMesh>& meshes) {
  SceneDesc scene;
  for (size_t i = 0; i < meshes.size(); ++i) {
    scene.meshes.push_back(meshes[i]);
    scene.nodes.push_back({"n" + std::to_string(i), static_cast<int>(i), Mat4::identity()});
  }
  auto model = buildModel(test::toSoup(scene), {});
  EXPECT_TRUE(model.ok());
  return std::move(model).value();
}

// Box [lo, hi] with each face an n x n grid (vertices repeated per face; the model welds them).
SceneMesh gridBox(Vec3 lo, Vec3 hi, int n) {
  SceneMesh m;
  m.name = "gridbox";
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      const auto base = static_cast<uint32_t>(m.positions.size());
      for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j) {
          Vec3 p;
          p[axis] = side ? hi[axis] : lo[axis];
          p[u] = lo[u] + (hi[u] - lo[u]) * i / n;
          p[v] = lo[v] + (hi[v] - lo[v]) * j / n;
          m.positions.push_back(p);
        }
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          const uint32_t a = base + static_cast<uint32_t>(i * (n + 1) + j), b = a + static_cast<uint32_t>(n + 1);
          // (u, v, axis) is right-handed: u x v = +axis, so (a, b, b+1) faces +axis.
          if (side) {
            m.triangles.push_back({a, b, b + 1});
            m.triangles.push_back({a, b + 1, a + 1});
          } else {
            m.triangles.push_back({a, b + 1, b});
            m.triangles.push_back({a, a + 1, b + 1});
          }
        }
    }
  return m;
}

// Cylinder along Y: `segments` around, `rings` bands on the barrel, caps as fans of `cap_rings`
// rings. caps == false leaves an open tube.
SceneMesh gridCylinder(double r, double h, int segments, int rings, bool caps, int cap_rings = 3) {
  SceneMesh m;
  m.name = "cylinder";
  auto ring = [&](double y, double radius) {
    const auto base = static_cast<uint32_t>(m.positions.size());
    for (int i = 0; i < segments; ++i) {
      const double a = 2 * std::numbers::pi * i / segments;
      m.positions.push_back({radius * std::cos(a), y, radius * std::sin(a)});
    }
    return base;
  };
  auto idx = [&](uint32_t base, int i) { return base + static_cast<uint32_t>(i % segments); };
  std::vector<uint32_t> bases;
  for (int k = 0; k <= rings; ++k) bases.push_back(ring(-h / 2 + h * k / rings, r));
  for (int k = 0; k < rings; ++k)
    for (int i = 0; i < segments; ++i) {
      const uint32_t a = idx(bases[k], i), b = idx(bases[k], i + 1), c = idx(bases[k + 1], i),
                     d = idx(bases[k + 1], i + 1);
      m.triangles.push_back({a, c, d});
      m.triangles.push_back({a, d, b});
    }
  if (caps)
    for (int side = 0; side < 2; ++side) {
      const double y = side ? h / 2 : -h / 2;
      uint32_t outer = side ? bases.back() : bases.front();
      for (int k = cap_rings - 1; k >= 0; --k) {
        if (k == 0) {
          const auto c = static_cast<uint32_t>(m.positions.size());
          m.positions.push_back({0, y, 0});
          for (int i = 0; i < segments; ++i) {
            if (side) m.triangles.push_back({c, idx(outer, i + 1), idx(outer, i)});
            else m.triangles.push_back({c, idx(outer, i), idx(outer, i + 1)});
          }
          break;
        }
        const uint32_t inner = ring(y, r * k / cap_rings);
        for (int i = 0; i < segments; ++i) {
          const uint32_t a = idx(outer, i), b = idx(outer, i + 1), c = idx(inner, i), d = idx(inner, i + 1);
          if (side) {
            m.triangles.push_back({a, d, b});
            m.triangles.push_back({a, c, d});
          } else {
            m.triangles.push_back({a, b, d});
            m.triangles.push_back({a, d, c});
          }
        }
        outer = inner;
      }
    }
  return m;
}

// A flat n x n grid sheet in z = 0 (one piece, open boundary).
SceneMesh gridSheet(int n) {
  SceneMesh m;
  m.name = "sheet";
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) m.positions.push_back({static_cast<double>(i), static_cast<double>(j), 0.0});
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const auto a = static_cast<uint32_t>(i * (n + 1) + j), b = a + static_cast<uint32_t>(n + 1);
      m.triangles.push_back({a, b, b + 1});
      m.triangles.push_back({a, b + 1, a + 1});
    }
  return m;
}

RayScene sceneOf(const Model& model) {
  auto s = RayScene::build(model, {}, Deadline::never());
  EXPECT_TRUE(s.ok());
  return s.ok() ? *s : RayScene{};
}

Result<Network> networkOf(const Model& model, const NetworkOptions& options = {}) {
  const RayScene scene = sceneOf(model);
  return buildNetwork(model, ShapeGraph{}, findSharpEdges(model, {}), scene, options, Deadline::never());
}

Vec3 pos(const Model& m, uint32_t v) { return m.vertices[v].toDouble(); }

TEST(ExoNetwork, CubeCurvesAreItsTwelveEdges) {
  for (Order order : {Order::kExtremities, Order::kCore}) {
    const Model model = modelOf({gridBox({-1, -1, -1}, {1, 1, 1}, 6)});
    NetworkOptions options;
    options.order = order;
    auto net = networkOf(model, options);
    ASSERT_TRUE(net.ok());
    ASSERT_EQ(net->curves.size(), 12u);
    std::set<std::pair<uint32_t, uint32_t>> corners;
    for (const Curve& c : net->curves) {
      EXPECT_FALSE(c.closed);
      const Vec3 a = pos(model, c.vertices.front()), b = pos(model, c.vertices.back());
      // Both ends are cube corners, two edges long, and every vertex lies on the segment.
      for (const Vec3& p : {a, b})
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(std::abs(p[k]), 1.0, 1e-6);
      EXPECT_NEAR(length(b - a), 2.0, 1e-6);
      EXPECT_NEAR(c.length, 2.0, 1e-6);
      ASSERT_FALSE(c.beziers.empty());
      for (const auto& piece : c.beziers) EXPECT_LT(piece.max_error, 1e-9);
      corners.insert(std::minmax(c.vertices.front(), c.vertices.back()));
    }
    EXPECT_EQ(corners.size(), 12u);  // 12 distinct corner pairs
  }
}

TEST(ExoNetwork, CylinderPartBoundariesAreTheRims) {
  const double r = 0.5, h = 2.0;
  const Model model = modelOf({gridCylinder(r, h, 32, 8, true)});
  auto net = networkOf(model);
  ASSERT_TRUE(net.ok());
  // Caps and barrel are parts of their own; every part boundary edge is a rim edge and every rim
  // edge is on a perceptual curve.
  EXPECT_EQ(net->parts.size(), 3u);
  std::set<std::pair<uint32_t, uint32_t>> perceptual;
  for (const Curve& c : net->curves) {
    if (c.type != CurveType::kPerceptual) continue;
    for (size_t i = 1; i < c.vertices.size(); ++i) perceptual.insert(std::minmax(c.vertices[i - 1], c.vertices[i]));
    for (uint32_t v : c.vertices) {
      const Vec3 p = pos(model, v);
      EXPECT_NEAR(std::abs(p.y), 1.0, 1e-6);  // normalised: height 2 spans [-1, 1]
      EXPECT_NEAR(std::hypot(p.x, p.z), 0.5, 1e-6);
    }
  }
  EXPECT_EQ(perceptual.size(), 64u);  // 2 rims x 32 edges
}

TEST(ExoHarmonic, TubeFieldIsLinearInHeightAndHarmonic) {
  // An open tube is intrinsically flat: the cotangent Laplacian reproduces the linear solution of
  // Eq. 1 with h = 1 on the top rim and 0 on the bottom rim exactly.
  const Model model = modelOf({gridCylinder(0.5, 2.0, 24, 10, false)});
  std::vector<uint32_t> tris(model.triangles.size());
  for (uint32_t t = 0; t < tris.size(); ++t) tris[t] = t;
  const auto verts = regionVertices(model, tris);
  std::vector<uint32_t> top, bottom, dirichlet;
  for (uint32_t v : verts) {
    const double y = model.vertices[v].y;
    if (y > 1 - 1e-6) top.push_back(v);
    if (y < -1 + 1e-6) bottom.push_back(v);
  }
  ASSERT_EQ(top.size(), 24u);
  ASSERT_EQ(bottom.size(), 24u);
  dirichlet = top;
  dirichlet.insert(dirichlet.end(), bottom.begin(), bottom.end());
  const auto fields = harmonicFields(model, tris, verts, dirichlet, {top, bottom});
  ASSERT_EQ(fields.size(), 2u);
  for (size_t i = 0; i < verts.size(); ++i) {
    const double y = model.vertices[verts[i]].y;
    EXPECT_NEAR(fields[0][i], (y + 1) / 2, 1e-9);
    EXPECT_NEAR(fields[1][i], (1 - y) / 2, 1e-9);
  }
  EXPECT_LT(harmonicResidual(model, tris, verts, fields[0], dirichlet), 1e-10);
}

TEST(ExoHarmonic, BoundaryValuesAndMaximumPrinciple) {
  // A box with one face removed (open, irregular Dirichlet data): one arc of the rim is 1.
  SceneMesh box = gridBox({-1, -1, -1}, {1, 1, 1}, 5);
  box.triangles.erase(box.triangles.begin(), box.triangles.begin() + 50);  // the -X face
  const Model model = modelOf({box});
  std::vector<uint32_t> tris(model.triangles.size());
  for (uint32_t t = 0; t < tris.size(); ++t) tris[t] = t;
  const auto verts = regionVertices(model, tris);
  std::vector<uint32_t> rim, ones;
  for (uint32_t v : verts)
    if (model.vertices[v].x < -1 + 1e-6) {
      rim.push_back(v);
      if (model.vertices[v].y > 0.1) ones.push_back(v);
    }
  ASSERT_FALSE(ones.empty());
  const auto h = harmonicFields(model, tris, verts, rim, {ones})[0];
  for (size_t i = 0; i < verts.size(); ++i) {
    const bool on_rim = std::binary_search(rim.begin(), rim.end(), verts[i]);
    const bool one = std::binary_search(ones.begin(), ones.end(), verts[i]);
    if (on_rim) {
      EXPECT_EQ(h[i], one ? 1.0 : 0.0);
    } else {
      EXPECT_GT(h[i], 0.0);   // strict maximum principle inside
      EXPECT_LT(h[i], 1.0);
    }
  }
  EXPECT_LT(harmonicResidual(model, tris, verts, h, rim), 1e-10);
}

// A sphere-like test surface (a box grid projected onto the unit sphere).
Model sphereModel(int n) {
  SceneMesh box = gridBox({-1, -1, -1}, {1, 1, 1}, n);
  for (auto& p : box.positions) p = normalize(p);
  return modelOf({box});
}

SvsaRegion wholeRegion(const Model& model) {
  SvsaRegion region;
  region.triangles.resize(model.triangles.size());
  for (uint32_t t = 0; t < region.triangles.size(); ++t) region.triangles[t] = t;
  region.vertices = regionVertices(model, region.triangles);
  return region;
}

// Reference plain VSA (Cohen-Steiner et al. 2004) written independently of svsa.cpp: seeds,
// flooding by a priority queue ordered by (error, triangle, proxy), area-weighted normal fit.
std::vector<uint32_t> referenceVsa(const Model& model, const MeshTopology& topo,
                                   std::vector<uint32_t> label, int iterations) {
  const size_t n = model.triangles.size();
  size_t k = 0;
  for (uint32_t l : label)
    if (l != kNone) k = std::max<size_t>(k, l + 1);
  for (int it = 0; it < iterations; ++it) {
    std::vector<Vec3> proxy(k);
    for (size_t t = 0; t < n; ++t)
      if (label[t] != kNone) proxy[label[t]] += topo.normal[t] * topo.area[t];
    for (auto& p : proxy) p = normalize(p);
    auto err = [&](size_t t, size_t p) {
      const Vec3 d = topo.normal[t] - proxy[p];
      return dot(d, d) * topo.area[t];
    };
    std::vector<uint32_t> seed(k, kNone);
    std::vector<double> best(k, 1e300);
    for (size_t t = 0; t < n; ++t)
      if (label[t] != kNone && err(t, label[t]) < best[label[t]]) {
        best[label[t]] = err(t, label[t]);
        seed[label[t]] = static_cast<uint32_t>(t);
      }
    std::vector<uint32_t> next(n, kNone);
    std::priority_queue<std::tuple<double, uint32_t, uint32_t>, std::vector<std::tuple<double, uint32_t, uint32_t>>, std::greater<>> q;
    for (size_t p = 0; p < k; ++p) next[seed[p]] = static_cast<uint32_t>(p);
    for (size_t p = 0; p < k; ++p)
      for (uint32_t nb : topo.neighbour[seed[p]])
        if (nb != kNone && next[nb] == kNone) q.emplace(err(nb, p), nb, static_cast<uint32_t>(p));
    while (!q.empty()) {
      auto [e, t, p] = q.top();
      q.pop();
      if (next[t] != kNone) continue;
      next[t] = p;
      for (uint32_t nb : topo.neighbour[t])
        if (nb != kNone && next[nb] == kNone) q.emplace(err(nb, p), nb, p);
    }
    if (next == label) break;
    label = next;
  }
  return label;
}

TEST(ExoSvsa, WithoutPriorsItIsPlainVsa) {
  const Model model = sphereModel(8);
  const MeshTopology topo = buildTopology(model);
  const SvsaRegion region = wholeRegion(model);
  const std::vector<uint32_t> seeds{0, 97, 200, 311, 377};
  SvsaOptions options;
  options.max_iterations = 100;
  options.convergence_share = 0;
  const SvsaResult result = runSvsa(model, topo, region, options, seeds, /*insert=*/false);
  ASSERT_EQ(result.patches.size(), seeds.size());
  EXPECT_LT(result.iterations, options.max_iterations);  // converged
  // The same start as runSvsa: the seed triangles alone.
  std::vector<uint32_t> initial(model.triangles.size(), kNone);
  for (uint32_t p = 0; p < seeds.size(); ++p) initial[seeds[p]] = p;
  const std::vector<uint32_t> reference = referenceVsa(model, topo, initial, 100);
  EXPECT_EQ(reference, result.label);
  // And the result is a fixed point of one more reference iteration.
  EXPECT_EQ(referenceVsa(model, topo, result.label, 1), result.label);
  // Fixed point: proxies are the optimal fits of their patches, and the energy never increased in
  // the last iterations.
  std::vector<Vec3> sum(result.patches.size());
  for (size_t t = 0; t < model.triangles.size(); ++t) sum[result.label[t]] += topo.normal[t] * topo.area[t];
  for (size_t p = 0; p < result.patches.size(); ++p) {
    const Vec3 n = normalize(sum[p]);
    EXPECT_NEAR(length(n - result.patches[p].normal), 0.0, 1e-12);
  }
  ASSERT_GE(result.energy.size(), 2u);
  EXPECT_DOUBLE_EQ(result.energy.back(), result.energy[result.energy.size() - 2]);
  // Every patch is connected (flooding).
  for (size_t p = 0; p < result.patches.size(); ++p) {
    std::vector<uint8_t> seen(model.triangles.size(), 0);
    std::vector<uint32_t> stack{result.patches[p].seed};
    seen[result.patches[p].seed] = 1;
    size_t count = 0;
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      ++count;
      for (uint32_t nb : topo.neighbour[t])
        if (nb != kNone && !seen[nb] && result.label[nb] == p) {
          seen[nb] = 1;
          stack.push_back(nb);
        }
    }
    EXPECT_EQ(count, static_cast<size_t>(std::count(result.label.begin(), result.label.end(), p)));
  }
}

TEST(ExoSvsa, NoPriorInsertionReachesTheErrorBound) {
  const Model model = sphereModel(8);
  const MeshTopology topo = buildTopology(model);
  SvsaOptions options;
  options.max_patches = 12;
  options.insert_error = 0.05;
  const SvsaResult result = runSvsa(model, topo, wholeRegion(model), options);
  double l21 = 0, area = 0;
  for (size_t t = 0; t < model.triangles.size(); ++t) {
    const Vec3 d = topo.normal[t] - result.patches[result.label[t]].normal;
    l21 += dot(d, d) * topo.area[t];
    area += topo.area[t];
  }
  EXPECT_TRUE(l21 / area <= options.insert_error || result.patches.size() == 12u)
      << l21 / area << " with " << result.patches.size();
  EXPECT_EQ(result.insertions + 1, static_cast<int>(result.patches.size()));
}

TEST(ExoSvsa, CoarseStageReachesTheEnergyOfTheTriangleSolve) {
  // D-exo-16: a 19,200-triangle sphere, solved on clusters then refined, against the solve on
  // triangles alone: the same patch count and an energy within 5%; every label is a patch.
  const Model model = sphereModel(40);
  const MeshTopology topo = buildTopology(model);
  const SvsaRegion region = wholeRegion(model);
  SvsaOptions fine_only;
  fine_only.coarse_triangles = 0;
  const SvsaResult fine = runSvsa(model, topo, region, fine_only);
  SvsaOptions coarse;
  coarse.coarse_triangles = 16384;
  coarse.coarse_elements = 1024;
  const SvsaResult two = runSvsa(model, topo, region, coarse);
  ASSERT_FALSE(fine.energy.empty());
  ASSERT_FALSE(two.energy.empty());
  EXPECT_EQ(two.patches.size(), fine.patches.size());
  EXPECT_LE(two.energy.back(), 1.05 * fine.energy.back());
  for (uint32_t l : two.label) EXPECT_LT(l, two.patches.size());
  // The coarse stage changes the result: with it the run is not the triangle solve.
  EXPECT_NE(two.label, fine.label);
}

TEST(ExoSvsa, AttachmentNeverMovesATaggedTriangle) {
  // An open tube whose rims are four prior arcs (two per rim), as a barrel between two processed
  // caps with two patches each.
  const Model model = modelOf({gridCylinder(0.5, 2.0, 24, 12, false)});
  const MeshTopology topo = buildTopology(model);
  SvsaRegion region = wholeRegion(model);
  std::vector<std::vector<uint32_t>> ones(4);
  for (const auto& tri : model.triangles)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = tri[k], b = tri[(k + 1) % 3];
      const Vec3 pa = pos(model, a), pb = pos(model, b);
      if (std::abs(pa.y - pb.y) > 1e-9 || std::abs(std::abs(pa.y) - 1) > 1e-6) continue;
      const int arc = (pa.y > 0 ? 2 : 0) + ((pa.x + pb.x) > 0 ? 1 : 0);
      if (region.priors.size() < 4) region.priors.resize(4);
      region.priors[static_cast<size_t>(arc)].edges.push_back({a, b});
      ones[static_cast<size_t>(arc)].push_back(a);
      ones[static_cast<size_t>(arc)].push_back(b);
    }
  for (auto& o : ones) {
    std::sort(o.begin(), o.end());
    o.erase(std::unique(o.begin(), o.end()), o.end());
  }
  for (uint32_t v : region.vertices)
    if (std::abs(std::abs(model.vertices[v].y) - 1) < 1e-6) region.boundary.push_back(v);
  region.fields = harmonicFields(model, region.triangles, region.vertices, region.boundary, ones);
  SvsaOptions options;
  options.max_patches = 7;
  options.insert_error = 0.0;  // insert up to the cap
  const SvsaResult result = runSvsa(model, topo, region, options, {}, true, /*record_tags=*/true);
  ASSERT_FALSE(result.tagged.empty());
  size_t checked = 0;
  for (size_t it = 0; it < result.tagged.size(); ++it) {
    const auto& after = it + 1 < result.before.size() ? result.before[it + 1] : result.label;
    for (const auto& [t, p] : result.tagged[it]) {
      EXPECT_EQ(result.before[it][t], p);  // a tag is only given inside its own patch
      EXPECT_EQ(after[t], p) << "iteration " << it << " moved tagged triangle " << t;
      ++checked;
    }
  }
  EXPECT_GT(checked, 0u);
  // Continuity: every prior arc's edges stay inside one patch, the one created for it.
  for (size_t i = 0; i < region.priors.size(); ++i) {
    std::set<uint32_t> patches;
    for (const auto& e : region.priors[i].edges)
      for (uint32_t t = 0; t < model.triangles.size(); ++t) {
        const auto& tri = model.triangles[t];
        const int hits = (tri[0] == e[0] || tri[1] == e[0] || tri[2] == e[0]) +
                         (tri[0] == e[1] || tri[1] == e[1] || tri[2] == e[1]);
        if (hits == 2) patches.insert(result.label[t]);
      }
    EXPECT_EQ(patches.size(), 1u) << "prior " << i;
    ASSERT_FALSE(patches.empty());
    EXPECT_EQ(result.patches[*patches.begin()].prior, static_cast<int>(i));
  }
  EXPECT_EQ(result.patches.size(), 7u);
}

TEST(ExoBezier, FitsStayWithinTolerance) {
  for (double tol : {0.05, 0.01, 0.002}) {
    std::vector<Vec3> pts;
    for (int i = 0; i <= 200; ++i) {  // a helix with a kink
      const double t = i / 200.0 * 4 * std::numbers::pi;
      pts.push_back({std::cos(t), std::sin(t), 0.1 * t + (i > 120 ? 0.3 * (i - 120) / 80.0 : 0.0)});
    }
    const auto pieces = fitBeziers(pts, tol);
    ASSERT_FALSE(pieces.empty());
    EXPECT_EQ(pieces.front().first_sample, 0u);
    EXPECT_EQ(pieces.back().last_sample, 200u);
    for (size_t i = 0; i < pieces.size(); ++i) {
      if (i > 0) {
        EXPECT_EQ(pieces[i].first_sample, pieces[i - 1].last_sample);
      }
      EXPECT_LE(pieces[i].max_error, tol);
      EXPECT_EQ(pieces[i].curve.p[0], pts[pieces[i].first_sample]);
      EXPECT_EQ(pieces[i].curve.p[3], pts[pieces[i].last_sample]);
      // Independent check: every covered sample is within tol of the curve (dense nearest point).
      for (uint32_t s = pieces[i].first_sample; s <= pieces[i].last_sample; ++s) {
        double best = 1e300;
        for (int k = 0; k <= 2000; ++k) best = std::min(best, length(pieces[i].curve.at(k / 2000.0) - pts[s]));
        EXPECT_LE(best, tol + 1e-9);
      }
    }
  }
  // A closed circle is split and each half fits.
  std::vector<Vec3> circle;
  for (int i = 0; i <= 64; ++i) {
    const double a = 2 * std::numbers::pi * (i % 64) / 64;
    circle.push_back({std::cos(a), std::sin(a), 0});
  }
  const auto pieces = fitBeziers(circle, 0.01);
  EXPECT_GE(pieces.size(), 2u);
  for (const auto& p : pieces) EXPECT_LE(p.max_error, 0.01);
}

TEST(ExoNetwork, HostileMeshesGiveANetworkOrAClearError) {
  // One triangle.
  {
    SceneMesh m{"tri", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}};
    const Model model = modelOf({m});
    auto net = networkOf(model);
    ASSERT_TRUE(net.ok());
    EXPECT_EQ(net->curves.size(), 1u);  // its boundary, a closed loop
    EXPECT_TRUE(net->curves[0].closed);
  }
  // A non-manifold fan: three triangles on one edge, plus a zero-area triangle.
  {
    SceneMesh m{"fan",
                {{0, 0, 0}, {0, 1, 0}, {1, 0, 0}, {-1, 0, 0}, {0, 0, 1}, {0, 2, 0}},
                {{0, 1, 2}, {0, 1, 3}, {0, 1, 4}, {0, 1, 5}}};
    const Model model = modelOf({m});
    auto net = networkOf(model);
    ASSERT_TRUE(net.ok());
    EXPECT_FALSE(net->curves.empty());
    for (const Curve& c : net->curves) EXPECT_GE(c.vertices.size(), 2u);
  }
  // No triangle at all.
  {
    Model empty;
    auto net = buildNetwork(empty, ShapeGraph{}, {}, RayScene{}, {}, Deadline::never());
    ASSERT_FALSE(net.ok());
    EXPECT_EQ(net.error().code, ErrorCode::kEmptyScene);
  }
}

// Total length of the network's curves in a quad of the xy plane, each edge checked to be
// axis-aligned (no diagonal drawn).
double axisAlignedCurveLength(const Model& model, const Network& net) {
  double total = 0;
  for (const Curve& c : net.curves) {
    total += c.length;
    for (size_t i = 1; i < c.vertices.size(); ++i) {
      const Vec3 d = pos(model, c.vertices[i]) - pos(model, c.vertices[i - 1]);
      EXPECT_TRUE(std::abs(d.x) < 1e-9 || std::abs(d.y) < 1e-9) << "a diagonal edge is drawn";
    }
  }
  return total;
}

TEST(ExoNetwork, AnUnweldedSeamIsNotACurve) {
  // A quad as two meshes of one triangle each: the shared diagonal is a seam (D-exo-8), the four
  // outer edges are curves.
  SceneMesh a{"a", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}, {{0, 1, 2}}};
  SceneMesh b{"b", {{0, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}}};
  const Model model = modelOf({a, b});
  ASSERT_EQ(model.components.size(), 2u);
  auto net = networkOf(model);
  ASSERT_TRUE(net.ok());
  EXPECT_NEAR(axisAlignedCurveLength(model, *net), 8.0, 1e-6);  // normalised: the quad spans [-1, 1]^2
}

TEST(ExoNetwork, OverlappingCoplanarTrianglesGiveNoDiagonal) {
  // D-exo-23 (BoxAnimated's faces): a quad a b c d stored as (a, b, c), (b, c, d), (c, d, a), a strip
  // written as a list. (b, c, d) overlaps the other two; its edge b-d is open but lies inside the
  // quad. The curves are the four sides only.
  SceneMesh quad{"quad", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {1, 2, 3}, {2, 3, 0}}};
  const Model model = modelOf({quad});
  auto net = networkOf(model);
  ASSERT_TRUE(net.ok());
  EXPECT_NEAR(axisAlignedCurveLength(model, *net), 8.0, 1e-6);
  // The same open edge with the third triangle tilted out of the plane is a boundary again.
  SceneMesh folded{"folded", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.5}}, {{0, 1, 2}, {1, 2, 3}, {2, 3, 0}}};
  const Model fmodel = modelOf({folded});
  auto fnet = networkOf(fmodel);
  ASSERT_TRUE(fnet.ok());
  bool diagonal = false;  // b-d runs against the x = y direction
  for (const Curve& c : fnet->curves)
    for (size_t i = 1; i < c.vertices.size(); ++i) {
      const Vec3 d = pos(fmodel, c.vertices[i]) - pos(fmodel, c.vertices[i - 1]);
      diagonal = diagonal || d.x * d.y < -1e-6;
    }
  EXPECT_TRUE(diagonal);
}

TEST(ExoNetwork, CoreOrderPinsTheSinglePriorOfAnExtremity) {
  // Core order on a capped cylinder: the barrel first, the caps last, each with one prior arc when
  // the barrel has one patch along the rim; the run must finish with the rims as curves.
  const Model model = modelOf({gridCylinder(0.5, 2.0, 32, 8, true)});
  NetworkOptions options;
  options.order = Order::kCore;
  auto net = networkOf(model, options);
  ASSERT_TRUE(net.ok());
  EXPECT_EQ(net->parts.size(), 3u);
  uint32_t barrel = 0;
  for (uint32_t p = 0; p < net->parts.size(); ++p)
    if (net->parts[p].neighbours.size() == 2) barrel = p;
  EXPECT_EQ(net->parts[barrel].order, 0u);
  for (uint32_t p = 0; p < net->parts.size(); ++p)
    if (p != barrel) {
      EXPECT_GE(net->parts[p].priors, 1u);
    }
}

TEST(ExoNetwork, CurveBudgetKeepsTheLargestStructure) {
  // D-exo-24: fourteen small cubes of growing size and a large one side by side, 12 curves each
  // (180). Under a budget of 100 the smallest cubes lose their curves first (their merges lose the
  // least sharp length); the largest keeps its 12 edges.
  std::vector<SceneMesh> cubes;
  double x = 0;
  for (int i = 0; i < 15; ++i) {
    const double side = i < 14 ? 0.2 + 0.01 * i : 5.0;
    cubes.push_back(gridBox({x, 0, 0}, {x + side, side, side}, 2));
    x += side + 0.5;
  }
  const Model model = modelOf(cubes);
  ASSERT_EQ(model.components.size(), 15u);
  const uint32_t largest = model.triangle_component.back();
  auto curvesOf = [&](const Network& net, uint32_t component) {
    return std::count_if(net.curves.begin(), net.curves.end(), [&](const Curve& c) { return c.component == component; });
  };
  NetworkOptions unlimited;
  unlimited.max_curves = 0;
  auto all = networkOf(model, unlimited);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->curves.size(), 180u);
  NetworkOptions options;
  options.max_curves = 100;
  auto net = networkOf(model, options);
  ASSERT_TRUE(net.ok());
  EXPECT_LE(net->curves.size(), 100u);
  EXPECT_GE(net->curves.size(), 60u);  // merging stops near the budget, it does not wipe the model
  EXPECT_EQ(curvesOf(*net, largest), 12);
  EXPECT_LT(curvesOf(*net, model.triangle_component.front()), 12);
  // Parts and patches stay consistent: every patch lies in one part, part areas add up.
  double area = 0;
  for (const PartInfo& part : net->parts) area += part.area;
  double patch_area = 0;
  for (const PatchInfo& patch : net->patches) patch_area += patch.area;
  EXPECT_NEAR(area, patch_area, 1e-9 * area);
  for (uint32_t t = 0; t < model.triangles.size(); ++t)
    EXPECT_EQ(net->patches[net->triangle_patch[t]].part, net->triangle_part[t]);
}

SceneMesh shifted(SceneMesh m, Vec3 d) {
  for (Vec3& p : m.positions) p = p + d;
  return m;
}

double sharpCoverage(const Network& net, const Model& model) {
  const NetworkMeasures m = measureNetwork(net, model, findSharpEdges(model, {}));
  return m.sharp_length > 0 ? m.sharp_covered / m.sharp_length : 1.0;
}

TEST(ExoBudget, ACubeWithABudgetOfTwelveKeepsItsTwelveEdges) {
  const Model model = modelOf({gridBox({-1, -1, -1}, {1, 1, 1}, 6)});
  NetworkOptions options;
  options.max_curves = 12;
  auto net = networkOf(model, options);
  ASSERT_TRUE(net.ok());
  EXPECT_EQ(net->curves.size(), 12u);
  EXPECT_EQ(net->curve_budget, 12u);
  EXPECT_EQ(net->full_curves, 12u);
  EXPECT_EQ(net->patches.size(), 6u);
  EXPECT_DOUBLE_EQ(sharpCoverage(*net, model), 1.0);
  // One fewer: a sharp merge is unavoidable, and it takes some edges, never all.
  options.max_curves = 11;
  auto fewer = networkOf(model, options);
  ASSERT_TRUE(fewer.ok());
  EXPECT_LE(fewer->curves.size(), 11u);
  EXPECT_GE(fewer->curves.size(), 4u);
  EXPECT_EQ(fewer->full_curves, 12u);
}

TEST(ExoBudget, ASmoothCylindersPatchBoundariesMergeAwayBeforeItsRims) {
  // D-exo-24: the barrel's S-VSA boundaries are smooth (no sharp edge), the rims are sharp; a budget
  // of two leaves exactly the rims, all sharp length covered.
  const Model model = modelOf({gridCylinder(0.5, 2.0, 32, 8, true)});
  auto full = networkOf(model);
  ASSERT_TRUE(full.ok());
  const NetworkMeasures m = measureNetwork(*full, model, {});
  ASSERT_GE(m.normal_based, 1u);
  ASSERT_GT(full->curves.size(), 2u);
  for (uint32_t budget : {2u, 3u}) {
    NetworkOptions options;
    options.max_curves = budget;
    auto net = networkOf(model, options);
    ASSERT_TRUE(net.ok());
    EXPECT_LE(net->curves.size(), budget);
    uint32_t rims = 0;
    for (const Curve& c : net->curves) {
      if (c.type != CurveType::kPerceptual) continue;
      ++rims;
      EXPECT_TRUE(c.closed);
      for (uint32_t v : c.vertices) EXPECT_NEAR(std::abs(pos(model, v).y), 1.0, 1e-6);
    }
    EXPECT_EQ(rims, 2u) << budget;  // with 3, one barrel boundary may stay beside them
    EXPECT_EQ(net->full_curves, full->curves.size());
    EXPECT_DOUBLE_EQ(sharpCoverage(*net, model), 1.0);
  }
}

TEST(ExoBudget, CurvesAndSharpCoverageFallWithTheBudget) {
  // Three boxes and two capped cylinders of different sizes: every budget is met, and a smaller
  // budget never keeps more curves or more sharp length than a larger one.
  const Model model = modelOf({gridBox({0, 0, 0}, {2, 2, 2}, 4), gridBox({3, 0, 0}, {4, 1, 1}, 3),
                               gridBox({5, 0, 0}, {5.5, 0.5, 0.5}, 2),
                               shifted(gridCylinder(0.8, 2.0, 32, 8, true), {7, 1, 0}),
                               shifted(gridCylinder(0.3, 1.0, 16, 4, true), {9, 0.5, 0})});
  size_t last_curves = 1u << 30;
  double last_coverage = 2;
  for (uint32_t budget : {0u, 40u, 30u, 20u, 12u, 6u, 3u}) {
    NetworkOptions options;
    options.max_curves = budget;
    auto net = networkOf(model, options);
    ASSERT_TRUE(net.ok());
    if (budget > 0) {
      EXPECT_LE(net->curves.size(), budget);
    }
    EXPECT_LE(net->curves.size(), last_curves) << budget;
    const double coverage = sharpCoverage(*net, model);
    EXPECT_LE(coverage, last_coverage + 1e-12) << budget;
    if (budget >= 20) {
      EXPECT_GT(coverage, 0.9) << budget;  // the smooth merges come first
    }
    last_curves = net->curves.size();
    last_coverage = coverage;
    for (uint32_t t = 0; t < model.triangles.size(); ++t)
      ASSERT_EQ(net->patches[net->triangle_patch[t]].part, net->triangle_part[t]);
  }
}

TEST(ExoNetwork, TheTwoSidesOfACrackAreOneCurve) {
  // D-exo-27: two open tubes stacked with a gap of 0.1% of the diagonal: the lower tube's top rim
  // and the upper tube's bottom rim are the two sides of one crack, drawn once; the far rims stay.
  const Model model = modelOf({gridCylinder(0.5, 2.0, 32, 4, false),
                               shifted(gridCylinder(0.5, 2.0, 32, 4, false), {0, 2.004, 0})});
  ASSERT_EQ(model.components.size(), 2u);
  auto rimsOf = [&](const Network& net) {
    std::vector<double> heights;
    for (const Curve& c : net.curves)
      if (c.type == CurveType::kPerceptual) {
        EXPECT_TRUE(c.closed);
        heights.push_back(pos(model, c.vertices[0]).y);
      }
    std::sort(heights.begin(), heights.end());
    return heights;
  };
  NetworkOptions both;
  both.crack_twin_distance = 0;
  auto before = networkOf(model, both);
  ASSERT_TRUE(before.ok());
  EXPECT_EQ(rimsOf(*before).size(), 4u);
  auto net = networkOf(model);
  ASSERT_TRUE(net.ok());
  const std::vector<double> rims = rimsOf(*net);
  ASSERT_EQ(rims.size(), 3u);
  EXPECT_NEAR(rims[0], -1.0, 0.01);  // normalised: the stack spans y in [-1, 1]
  EXPECT_NEAR(rims[1], 0.0, 0.01);   // one rim at the crack
  EXPECT_NEAR(rims[2], 1.0, 0.01);
  // Two rims 10% of the diagonal apart are no crack.
  const Model apart = modelOf({gridCylinder(0.5, 2.0, 32, 4, false),
                               shifted(gridCylinder(0.5, 2.0, 32, 4, false), {0, 2.4, 0})});
  auto far = networkOf(apart);
  ASSERT_TRUE(far.ok());
  size_t perceptual = 0;
  for (const Curve& c : far->curves) perceptual += c.type == CurveType::kPerceptual;
  EXPECT_EQ(perceptual, 4u);
}

TEST(ExoNetwork, NormalBasedCurvesEndOnPerceptualCurves) {
  // D-exo-18: on a sphere (one part, several S-VSA patches) plain insertion leaves junctions of
  // three patches; joined, every normal-based curve is closed or ends on a perceptual curve.
  const Model model = sphereModel(12);
  NetworkOptions raw;
  raw.join_fragments = false;
  raw.max_curves = 0;
  auto before = networkOf(model, raw);
  ASSERT_TRUE(before.ok());
  const NetworkMeasures m0 = measureNetwork(*before, model, {});
  EXPECT_GT(m0.fragmented_ends, 0u);
  auto after = networkOf(model);
  ASSERT_TRUE(after.ok());
  const NetworkMeasures m1 = measureNetwork(*after, model, {});
  EXPECT_EQ(m1.fragmented_ends, 0u);
  EXPECT_GE(after->patches.size(), 2u);  // joined, not collapsed into one patch
  EXPECT_GE(m1.normal_based, 1u);
  // A capped cylinder: the barrel's curves run from rim to rim or around it.
  const Model cylinder = modelOf({gridCylinder(0.5, 2.0, 32, 8, true)});
  auto net = networkOf(cylinder);
  ASSERT_TRUE(net.ok());
  EXPECT_EQ(measureNetwork(*net, cylinder, {}).fragmented_ends, 0u);
}

TEST(ExoNetwork, CrossingAnglesAreMeasuredInsidePerceptualCurves) {
  // D-exo-22 on hand-made curves over a flat grid: a perceptual curve along y = 0, a normal-based
  // one leaving its inside at 90°, one at 45°, and one from its end (a corner: no angle).
  const int n = 8;
  const Model model = modelOf({gridSheet(n)});
  std::map<std::pair<long, long>, uint32_t> at;  // grid position (normalised x, y in quarters) -> vertex
  for (uint32_t v = 0; v < model.vertices.size(); ++v)
    at[{std::lround(pos(model, v).x * 4), std::lround(pos(model, v).y * 4)}] = v;
  auto chain = [&](CurveType type, std::vector<std::pair<long, long>> grid) {
    Curve c;
    c.type = type;
    std::vector<Vec3> pts;
    for (const auto& g : grid) {
      c.vertices.push_back(at.at(g));
      pts.push_back(pos(model, c.vertices.back()));
    }
    c.beziers = fitBeziers(pts, 1e-3);
    c.spans.push_back({0, static_cast<uint32_t>(c.vertices.size() - 1), {0, 1}});
    return c;
  };
  Network net;
  net.diagonal = 2 * std::sqrt(2.0);
  net.curves.push_back(chain(CurveType::kPerceptual, {{-4, 0}, {-3, 0}, {-2, 0}, {-1, 0}, {0, 0}, {1, 0}, {2, 0}}));
  net.curves.push_back(chain(CurveType::kNormalBased, {{0, 0}, {0, 1}, {0, 2}, {0, 3}}));
  net.curves.push_back(chain(CurveType::kNormalBased, {{-2, 0}, {-3, 1}, {-4, 2}}));
  net.curves.push_back(chain(CurveType::kNormalBased, {{2, 0}, {2, 1}, {2, 2}}));
  const NetworkMeasures m = measureNetwork(net, model, {});
  EXPECT_EQ(m.corner_meetings, 1u);
  ASSERT_EQ(m.crossing_deg.size(), 2u);
  ASSERT_EQ(m.crossing_polyline_deg.size(), 2u);
  std::vector<double> angles = m.crossing_deg;
  std::sort(angles.begin(), angles.end());
  EXPECT_NEAR(angles[0], 45.0, 1e-6);
  EXPECT_NEAR(angles[1], 90.0, 1e-6);
  EXPECT_EQ(m.chains, 4u);
  EXPECT_EQ(m.normal_ends, 6u);
}

TEST(ExoStrokes, AChainThroughAG1JunctionIsOneCurveATJunctionIsNot) {
  // D-exo-21: one part, three patches: the left half (0), the right half's top (1) and bottom (2).
  // The vertical boundary (0|1 above the centre, 0|2 below) runs straight through the junction at
  // the centre, where the horizontal 1|2 boundary ends: a T. The open outline changes patch at
  // the middle of the top, right and bottom sides, always straight on.
  const int n = 8;
  const Model model = modelOf({gridSheet(n)});
  const MeshTopology topo = buildTopology(model);
  std::vector<uint32_t> part(model.triangles.size(), 0), patch(model.triangles.size(), 0);
  for (uint32_t t = 0; t < model.triangles.size(); ++t) {
    Vec3 c;
    for (uint32_t v : model.triangles[t]) c = c + pos(model, v) / 3.0;
    patch[t] = c.x < 0 ? 0u : c.y > 0 ? 1u : 2u;
  }
  const std::vector<Curve> chains = extractCurves(model, topo, part, patch, 1e-3);
  ASSERT_EQ(chains.size(), 6u);  // 3 normal-based chains from the centre, 3 outline chains
  const std::vector<Curve> strokes = linkStrokes(model, chains, 30.0);
  ASSERT_EQ(strokes.size(), 3u);
  int vertical = 0, stem = 0, outline = 0;
  for (const Curve& c : strokes) {
    if (c.type == CurveType::kPerceptual) {
      ++outline;
      EXPECT_TRUE(c.closed);
      EXPECT_EQ(c.spans.size(), 3u);
      EXPECT_NEAR(c.length, 8.0, 1e-6);  // normalised: the sheet spans [-1, 1]^2
      EXPECT_EQ(c.vertices.front(), c.vertices.back());
      continue;
    }
    EXPECT_FALSE(c.closed);
    if (c.spans.size() == 2) {
      ++vertical;  // x = 0 from y = -1 to 1, through the junction
      EXPECT_NEAR(c.length, 2.0, 1e-6);
      for (uint32_t v : c.vertices) EXPECT_NEAR(pos(model, v).x, 0.0, 1e-6);
      EXPECT_NEAR(std::abs(pos(model, c.vertices.front()).y), 1.0, 1e-6);
      EXPECT_NEAR(pos(model, c.vertices.front()).y, -pos(model, c.vertices.back()).y, 1e-6);
      // Spans cover the chain and keep their own patches; the Bézier pieces follow the vertices.
      EXPECT_EQ(c.spans.front().first_vertex, 0u);
      EXPECT_EQ(c.spans.back().last_vertex, c.vertices.size() - 1);
      EXPECT_EQ(c.spans[0].last_vertex, c.spans[1].first_vertex);
      EXPECT_NE(c.spans[0].patches, c.spans[1].patches);
      for (const BezierPiece& b : c.beziers) {
        EXPECT_LT(b.last_sample, c.vertices.size());
        EXPECT_NEAR(length(b.curve.p[0] - pos(model, c.vertices[b.first_sample])), 0.0, 1e-9);
        EXPECT_NEAR(length(b.curve.p[3] - pos(model, c.vertices[b.last_sample])), 0.0, 1e-9);
      }
    } else {
      ++stem;  // the T's stem: y = 0 from the centre to x = 1, ends at the junction
      EXPECT_EQ(c.spans.size(), 1u);
      EXPECT_NEAR(c.length, 1.0, 1e-6);
      const Vec3 a = pos(model, c.vertices.front()), b = pos(model, c.vertices.back());
      EXPECT_NEAR(std::min(length(a), length(b)), 0.0, 1e-6);
    }
  }
  EXPECT_EQ(vertical, 1);
  EXPECT_EQ(stem, 1);
  EXPECT_EQ(outline, 1);
  // A corner is not a continuation: at 30° an L (90°) stays two curves; turn 0 keeps the chains.
  EXPECT_EQ(linkStrokes(model, chains, 0.0).size(), 6u);
}

TEST(ExoStrokes, CylinderRimsAreTwoClosedCurves) {
  // The barrel's S-VSA patches cut each rim into chains at their junctions; the rim runs on
  // tangent-continuously through them (D-exo-21), the barrel's normal-based curves end there.
  const Model model = modelOf({gridCylinder(0.5, 2.0, 32, 8, true)});
  NetworkOptions chains_only;
  chains_only.stroke_turn_deg = 0;
  auto before = networkOf(model, chains_only);
  ASSERT_TRUE(before.ok());
  auto net = networkOf(model);
  ASSERT_TRUE(net.ok());
  int rims = 0;
  for (const Curve& c : net->curves) {
    if (c.type != CurveType::kPerceptual) continue;
    ++rims;
    EXPECT_TRUE(c.closed);
    EXPECT_EQ(c.vertices.size(), 33u);
    EXPECT_NEAR(c.length, 32 * 2 * 0.5 * std::sin(std::numbers::pi / 32), 1e-6);
  }
  EXPECT_EQ(rims, 2);
  size_t perceptual_chains = 0;
  for (const Curve& c : before->curves) perceptual_chains += c.type == CurveType::kPerceptual;
  EXPECT_GE(perceptual_chains, 2u);
  EXPECT_LE(net->curves.size(), before->curves.size());
}

TEST(ExoNetwork, DeadlineStopsTheBuild) {
  const Model model = sphereModel(6);
  auto net = buildNetwork(model, ShapeGraph{}, {}, RayScene{}, {}, Deadline::after(std::chrono::milliseconds(-1)));
  ASSERT_FALSE(net.ok());
  EXPECT_EQ(net.error().code, ErrorCode::kDeadlineExceeded);
}

// ---- §5.3 simplification ----------------------------------------------------------------------

// Every undirected edge of a closed, consistently oriented mesh is used once in each direction.
void expectClosedAndOriented(const SimplifiedMesh& mesh) {
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) ++directed[{t[static_cast<size_t>(k)], t[static_cast<size_t>((k + 1) % 3)]}];
  for (const auto& [e, n] : directed) {
    EXPECT_EQ(n, 1) << "edge " << e.first << "-" << e.second << " used " << n << " times one way";
    EXPECT_TRUE(directed.count({e.second, e.first})) << "edge " << e.first << "-" << e.second << " is open";
  }
}

std::vector<Vec3> positions(const Model& m) {
  std::vector<Vec3> out;
  for (const auto& v : m.vertices) out.push_back(v.toDouble());
  return out;
}

TEST(ExoSimplify, ATinyIslandPatchIsNotAHole) {
  // D-exo-19: a flat 100 x 100 grid whose central square (two triangles) is a patch of its own. Its
  // four corners are all on its boundary, the closed chain gets two anchors (diagonal corners) and
  // the other two lie closer to that chord than the tolerance: only two labels, no coarse
  // triangle, a hole in the glb. Now a third anchor covers the square.
  const int n = 100;
  SceneMesh grid;
  grid.name = "grid";
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) grid.positions.push_back({double(i), double(j), 0});
  uint32_t island_a = 0, island_b = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const auto a = static_cast<uint32_t>(i * (n + 1) + j), b = a + static_cast<uint32_t>(n + 1);
      if (i == n / 2 && j == n / 2) island_a = static_cast<uint32_t>(grid.triangles.size());
      grid.triangles.push_back({a, b, b + 1});
      grid.triangles.push_back({a, b + 1, a + 1});
      if (i == n / 2 && j == n / 2) island_b = static_cast<uint32_t>(grid.triangles.size() - 1);
    }
  const Model model = modelOf({grid});
  ASSERT_EQ(model.triangles.size(), grid.triangles.size());
  auto net = networkOf(model);
  ASSERT_TRUE(net.ok());
  ASSERT_EQ(net->patches.size(), 1u);
  Network islands = *net;
  islands.patches.push_back(islands.patches[0]);
  islands.triangle_patch[island_a] = islands.triangle_patch[island_b] = 1;
  auto mesh = simplifyNetwork(islands, model, {}, Deadline::never());
  ASSERT_TRUE(mesh.ok());
  EXPECT_EQ(mesh->empty_patches, 0u);
  EXPECT_TRUE(std::count(mesh->triangle_patch.begin(), mesh->triangle_patch.end(), 1u) > 0);
}

TEST(ExoSimplify, CubeBecomesItsEightCornersAndTwelveTriangles) {
  const Model model = modelOf({gridBox({-1, -1, -1}, {1, 1, 1}, 6)});
  auto net = networkOf(model);
  ASSERT_TRUE(net.ok());
  auto mesh = simplifyNetwork(*net, model, {}, Deadline::never());
  ASSERT_TRUE(mesh.ok());
  EXPECT_EQ(mesh->vertices.size(), 8u);
  EXPECT_EQ(mesh->triangles.size(), 12u);
  EXPECT_EQ(mesh->empty_patches, 0u);
  expectClosedAndOriented(*mesh);
  for (const auto& v : mesh->vertices)
    EXPECT_NEAR(std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)}), 1.0, 1e-6);
  // Same orientation as the input: outward normals.
  for (const auto& t : mesh->triangles) {
    const Vec3 a = mesh->vertices[t[0]], b = mesh->vertices[t[1]], c = mesh->vertices[t[2]];
    EXPECT_GT(dot(cross(b - a, c - a), (a + b + c) / 3.0), 0);
  }
  EXPECT_LT(hausdorffDistance(mesh->vertices, mesh->triangles, positions(model), model.triangles, 20000), 1e-6);
}

TEST(ExoSimplify, CylinderIsClosedAndWithinTheChordTolerance) {
  const Model model = modelOf({gridCylinder(0.5, 1.5, 48, 12, true, 4)});
  auto net = networkOf(model);
  ASSERT_TRUE(net.ok());
  SimplifyOptions options;
  auto mesh = simplifyNetwork(*net, model, options, Deadline::never());
  ASSERT_TRUE(mesh.ok());
  EXPECT_EQ(mesh->empty_patches, 0u);
  expectClosedAndOriented(*mesh);
  EXPECT_LT(mesh->triangles.size() * 4, model.triangles.size());
  // The rims become polygons whose chords stay within the tolerance: the sagitta bound.
  const double h = hausdorffDistance(mesh->vertices, mesh->triangles, positions(model), model.triangles, 50000);
  EXPECT_LT(h, 2.5 * options.chord_tolerance * net->diagonal) << h / net->diagonal;
  // A tighter tolerance gives more anchors and a closer mesh.
  options.chord_tolerance /= 4;
  auto fine = simplifyNetwork(*net, model, options, Deadline::never());
  ASSERT_TRUE(fine.ok());
  EXPECT_GT(fine->vertices.size(), mesh->vertices.size());
  EXPECT_LT(hausdorffDistance(fine->vertices, fine->triangles, positions(model), model.triangles, 50000), h);
}

TEST(ExoSimplify, HausdorffOfKnownPairs) {
  // The unit square z = 0 against the same square lifted by 0.25, and against its half x <= 0.5.
  const std::vector<Vec3> sq{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  const std::vector<std::array<uint32_t, 3>> tris{{0, 1, 2}, {0, 2, 3}};
  std::vector<Vec3> lifted = sq;
  for (auto& v : lifted) v.z = 0.25;
  EXPECT_NEAR(hausdorffDistance(sq, tris, lifted, tris, 1000), 0.25, 1e-6);
  const std::vector<Vec3> half{{0, 0, 0}, {0.5, 0, 0}, {0.5, 1, 0}, {0, 1, 0}};
  EXPECT_NEAR(hausdorffDistance(sq, tris, half, tris, 1000), 0.5, 1e-6);  // the far edge x = 1
  EXPECT_NEAR(hausdorffDistance(sq, tris, sq, tris, 1000), 0.0, 1e-12);
  EXPECT_TRUE(std::isinf(hausdorffDistance(sq, tris, {}, {}, 1000)));
}

TEST(ExoSimplify, GlbReadsBackWithItsReport) {
  const Model model = modelOf({gridBox({-1, -1, -1}, {1, 1, 1}, 4), gridCylinder(0.3, 1, 32, 6, true)});
  auto net = networkOf(model);
  ASSERT_TRUE(net.ok());
  auto mesh = simplifyNetwork(*net, model, {}, Deadline::never());
  ASSERT_TRUE(mesh.ok());
  const SimplifyReport report = compareSimplification(model, *mesh, {});
  EXPECT_EQ(report.triangles, mesh->triangles.size());
  EXPECT_GT(report.meshopt_triangles, 0u);
  EXPECT_LE(report.sloppy_triangles, report.triangles);
  EXPECT_GT(report.hausdorff, 0);
  EXPECT_LT(report.hausdorff, 0.05);
  EXPECT_TRUE(std::isfinite(report.meshopt_hausdorff));
  auto glb = writeSimplifiedGlb(*mesh, model, &report);
  ASSERT_TRUE(glb.ok());
  auto soup = loadGltf(ModelInput{ByteView(glb->data(), glb->size()), {}}, {}, Limits{});
  ASSERT_TRUE(soup.ok()) << soup.error().public_message;
  EXPECT_EQ(soup->triangleCount(), mesh->triangles.size());
  const std::string text(glb->begin(), glb->end());
  EXPECT_NE(text.find("bwthumb_exoskeleton"), std::string::npos);
  EXPECT_NE(text.find("meshopt_sloppy_hausdorff"), std::string::npos);
}

TEST(ExoSimplify, HostileMeshesGiveAMeshOrNothing) {
  // One triangle (an open patch whose three corners are anchors), a non-manifold fan.
  SceneMesh one;
  one.name = "one";
  one.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  one.triangles = {{0, 1, 2}};
  SceneMesh fan;
  fan.name = "fan";
  fan.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  fan.triangles = {{0, 1, 2}, {0, 1, 3}, {1, 0, 4}};
  for (const auto& m : {one, fan}) {
    const Model model = modelOf({m});
    auto net = networkOf(model);
    ASSERT_TRUE(net.ok()) << m.name;
    auto mesh = simplifyNetwork(*net, model, {}, Deadline::never());
    ASSERT_TRUE(mesh.ok()) << m.name;
    EXPECT_EQ(mesh->triangles.size(), model.triangles.size()) << m.name;
  }
}

}  // namespace
}  // namespace bwthumb::engine::exo
