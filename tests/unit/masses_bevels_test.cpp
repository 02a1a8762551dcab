// SPDX-License-Identifier: GPL-3.0-or-later
// D-quality-20: a cluster of parts narrower than Width is one mass patch (a city of small boxes on
// a plate); D-sharp-3: a bevel narrower than an output pixel is a sharp edge at that size.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include "bwthumb/api/params.h"
#include "bwthumb/engine.h"
#include "scenes.h"
#include "synthetic_gltf.h"
#include "test_paths.h"

namespace bwthumb::engine {
namespace {

struct Rendered {
  Analysis analysis;
  Output output;
};

Rendered renderWith(const test::SceneDesc& scene, const api::KeyValues& kv, const std::string& name) {
  const test::GltfFile f = test::writeGltf(scene, {});
  api::KeyValues with_format = kv;
  with_format.push_back({"format", "png"});
  auto params = api::parseRenderParams(with_format);
  EXPECT_TRUE(params.ok());
  const uint32_t internal = api::internalLongSide(*params);
  auto analysis = Engine::analyse(f.input(), api::analysisOptions(*params), {}, Deadline::never());
  EXPECT_TRUE(analysis.ok());
  auto outputs = Engine::renderAll(*analysis, api::outputRequests(*params, internal), {},
                                   Deadline::never());
  EXPECT_TRUE(outputs.ok()) << (outputs.ok() ? "" : outputs.error().public_message + " | " + outputs.error().internal_message);
  Rendered r{std::move(analysis).value(), std::move(outputs->front())};
  cv::Mat png = cv::imdecode(r.output.bytes, cv::IMREAD_GRAYSCALE);
  cv::imwrite((test::outputDir("masses") / (name + ".png")).string(), png);
  return r;
}

// `n` x `n` boxes (side `box`, height 2 * box, spacing `step`) centred at x = cx on the plate.
void addGrid(test::SceneDesc* s, int n, double box, double step, double cx) {
  const int mesh = static_cast<int>(s->meshes.size());
  s->meshes.push_back(test::boxMesh("building", {0, 0, 0}, {box, 2 * box, box}));
  const double x0 = cx - (n - 1) * step / 2 - box / 2, z0 = -(n - 1) * step / 2 - box / 2;
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < n; ++k)
      s->nodes.push_back({"b", mesh, test::translation({x0 + i * step, 0.1, z0 + k * step})});
}

// A 4 x 0.1 x 4 plate (node 0, component 0).
test::SceneDesc plate() {
  test::SceneDesc s;
  s.meshes.push_back(test::boxMesh("plate", {-2, 0, -2}, {2, 0.1, 2}));
  s.nodes.push_back({"plate", 0, Mat4::identity()});
  return s;
}

std::vector<const Patch*> masses(const Rendered& r) {
  std::vector<const Patch*> out;
  for (const Patch& p : r.output.layoutGraph(r.analysis).patches)
    if (p.mass) out.push_back(&p);
  return out;
}

// Visible components (model indices) other than the plate.
std::set<uint32_t> visibleParts(const Rendered& r) {
  std::set<uint32_t> out;
  for (const Patch& p : r.analysis.graph.patches)
    if (p.component != 0) out.insert(p.component);
  return out;
}

// Share of the parts' (components other than the plate) visible pixels in mass patches of colour
// `c`, and the parts with at least one pixel in such a mass.
std::pair<double, std::set<uint32_t>> partsInMasses(const Rendered& r, Color c) {
  const PatchGraph& g = r.analysis.graph;
  const PatchGraph& lg = r.output.layoutGraph(r.analysis);
  uint64_t parts = 0, in = 0;
  std::set<uint32_t> touching;
  for (size_t i = 0; i < g.labels.size(); ++i) {
    if (g.labels[i] == kBackground) continue;
    const uint32_t comp = g.patches[static_cast<size_t>(g.labels[i])].component;
    if (comp == 0) continue;
    const auto l = static_cast<size_t>(lg.labels[i]);
    ++parts;
    if (lg.patches[l].mass && r.output.labels.color[l] == c) {
      ++in;
      touching.insert(comp);
    }
  }
  return {parts ? static_cast<double>(in) / static_cast<double>(parts) : 0.0, touching};
}

TEST(Masses, GridOfSubWidthBoxesOnAPlateIsOneBlackMassOnTheWhitePlate) {
  // 36 boxes of 0.04 (about an output pixel at 64 and 128 px) with gaps of 0.04 (under Width):
  // one mass, black, holding the boxes; the plate (a base, D-quality-5) stays white around it.
  test::SceneDesc s = plate();
  addGrid(&s, 6, 0.04, 0.08, 0.0);
  for (int size : {64, 128}) {
    const Rendered r = renderWith(s, {{"size", std::to_string(size)}}, "grid_" + std::to_string(size));
    ASSERT_NE(r.output.graph, nullptr) << size;
    const auto m = masses(r);
    ASSERT_EQ(m.size(), 1u) << size;
    EXPECT_GE(2 * m[0]->max_dt_px, r.output.request.width_px) << size;
    EXPECT_GE(visibleParts(r).size(), 18u) << size;  // the others are hidden behind them
    // Most of the boxes' pixels are the mass (64 px: 83%, 128 px: 98%); what is left are tips
    // narrower than Width (the mass is the closing's opening), which stay as they were.
    const auto [share, touching] = partsInMasses(r, kBlack);
    EXPECT_GE(share, size == 64 ? 0.8 : 0.95) << size;
    EXPECT_GE(touching.size(), visibleParts(r).size() * 8 / 10) << size;
    // The plate's patches outside the mass are white.
    const PatchGraph& lg = r.output.layoutGraph(r.analysis);
    for (size_t p = 0; p < lg.patches.size(); ++p) {
      if (lg.patches[p].component == 0) {
        EXPECT_EQ(r.output.labels.color[p], kWhite) << size;
      }
    }
    // The paper's path at the same analysis resolution forms no mass.
    const Rendered paper =
        renderWith(s, {{"size", std::to_string(size)}, {"resolution", std::to_string(api::defaultInternalLongSide(size))}},
                   "grid_paper_" + std::to_string(size));
    EXPECT_EQ(paper.output.graph, nullptr) << size;
  }
}

TEST(Masses, StreetsWiderThanWidthKeepTwoMassesApartAndLargeBoxesAreNoMass) {
  // Two grids 1.0 apart (far more than Width at 64 px): two masses, the street between them white.
  test::SceneDesc s = plate();
  addGrid(&s, 5, 0.04, 0.08, -0.9);
  addGrid(&s, 5, 0.04, 0.08, 0.9);
  const Rendered r = renderWith(s, {{"size", "64"}}, "two_grids_64");
  ASSERT_EQ(masses(r).size(), 2u);
  EXPECT_GE(partsInMasses(r, kBlack).first, 0.7);  // 75%: 5 x 5 boxes have more tips
  const PatchGraph& lg = r.output.layoutGraph(r.analysis);
  for (size_t p = 0; p < lg.patches.size(); ++p) {
    if (lg.patches[p].component == 0) {
      EXPECT_EQ(r.output.labels.color[p], kWhite);
    }
  }
  // At 1024 px the same boxes are ~9 px wide: recognisable (2 D(P) >= Width), no mass.
  const Rendered big = renderWith(s, {{"size", "1024"}}, "two_grids_1024");
  EXPECT_TRUE(masses(big).empty());
  EXPECT_EQ(big.output.graph, nullptr);
}

// A cube [-1, 1]^3 whose 12 edges (and corners) are rounded by radius `b` in `steps` flat strips
// per face side: the surface p -> c + b * normalize(p - c), c = clamp(p, 1 - b), on a grid per
// face whose lines near the edges sit at the angles k * 45° / steps.
test::SceneMesh bevelledCube(double b, int steps) {
  std::vector<double> ticks = {-1};
  for (int k = steps; k >= 0; --k) ticks.push_back(-(1 - b) - b * std::tan(k * 0.25 * std::numbers::pi / steps));
  ticks.erase(ticks.begin() + 1);  // k = steps gives -1 again
  const size_t half = ticks.size();
  for (size_t k = half; k-- > 0;) ticks.push_back(-ticks[k]);
  test::SceneMesh m;
  m.name = "bevelled";
  const int n = static_cast<int>(ticks.size());
  for (int axis = 0; axis < 3; ++axis)
    for (int sign : {-1, 1}) {
      const uint32_t base = static_cast<uint32_t>(m.positions.size());
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          double p[3];
          p[axis] = sign;
          p[(axis + 1) % 3] = ticks[static_cast<size_t>(i)];
          p[(axis + 2) % 3] = ticks[static_cast<size_t>(j)];
          double c[3], d[3], len = 0;
          for (int a = 0; a < 3; ++a) {
            c[a] = std::clamp(p[a], -(1 - b), 1 - b);
            d[a] = p[a] - c[a];
            len += d[a] * d[a];
          }
          len = std::sqrt(len);
          m.positions.push_back({c[0] + b * d[0] / len, c[1] + b * d[1] / len, c[2] + b * d[2] / len});
        }
      for (int i = 0; i + 1 < n; ++i)
        for (int j = 0; j + 1 < n; ++j) {
          const uint32_t v00 = base + i * n + j, v10 = base + (i + 1) * n + j, v01 = base + i * n + j + 1,
                         v11 = base + (i + 1) * n + j + 1;
          // (axis+1, axis+2, axis) is right-handed: counter-clockwise seen from +axis.
          if (sign > 0) {
            m.triangles.push_back({v00, v10, v11});
            m.triangles.push_back({v00, v11, v01});
          } else {
            m.triangles.push_back({v00, v11, v10});
            m.triangles.push_back({v00, v01, v11});
          }
        }
    }
  return m;
}

test::SceneDesc bevelledScene(double b, int steps) {
  test::SceneDesc s;
  s.meshes.push_back(bevelledCube(b, steps));
  s.nodes.push_back({"cube", 0, Mat4::identity()});
  return s;
}

// Which of the cube's 12 edges (axis of the edge, signs of the other two coordinates) each bevel
// edge lies along: its midpoint beyond 1 - b in the two other coordinates.
std::set<int> cubeEdgesOf(const Model& model, const std::vector<SharpEdge>& edges, double b) {
  std::set<int> found;
  for (const SharpEdge& e : edges) {
    const Vec3 a = model.vertices[e.v0].toDouble(), c = model.vertices[e.v1].toDouble();
    const double mid[3] = {(a.x + c.x) / 2, (a.y + c.y) / 2, (a.z + c.z) / 2};
    const double dir[3] = {std::abs(c.x - a.x), std::abs(c.y - a.y), std::abs(c.z - a.z)};
    const int axis = static_cast<int>(std::max_element(dir, dir + 3) - dir);
    const double o1 = mid[(axis + 1) % 3], o2 = mid[(axis + 2) % 3];
    if (std::abs(o1) < 1 - 1.01 * b || std::abs(o2) < 1 - 1.01 * b) continue;  // a corner piece
    found.insert(axis * 4 + (o1 > 0) * 2 + (o2 > 0));
  }
  return found;
}

TEST(Bevels, NarrowBevelsAreFoundAlongAllTwelveEdgesWideOnesAreNot) {
  for (int steps : {2, 3}) {
    auto model = buildModel(test::toSoup(bevelledScene(0.01, steps)), {});
    ASSERT_TRUE(model.ok());
    EXPECT_TRUE(findSharpEdges(*model, {}).empty()) << steps;  // no single step reaches 80°
    const auto bevels = findBevelEdges(*model, {});
    EXPECT_EQ(cubeEdgesOf(*model, bevels, 0.01).size(), 12u) << steps;
    for (const SharpEdge& e : bevels) EXPECT_LE(e.bevel_width, 0.01 * 1.5) << steps;
  }
  // A bevel of 0.3 is wider than the search (0.1): a rounded box, no bevel edge.
  auto wide = buildModel(test::toSoup(bevelledScene(0.3, 3)), {});
  ASSERT_TRUE(wide.ok());
  EXPECT_TRUE(findBevelEdges(*wide, {}).empty());
}

TEST(Bevels, ANarrowBevelIsDrawnAt256PxAndNotAt1024PxOrOnThePapersPath) {
  // The cube's three inner edges (the other nine are hidden or on the silhouette) are lines at
  // 256 px, where the 0.01 bevel is under an output pixel (~0.015); at 1024 px (pixel ~0.004) the
  // bevel is wider than a pixel and no line is drawn; the paper's path never uses bevels.
  const test::SceneDesc s = bevelledScene(0.01, 3);
  const Rendered small = renderWith(s, {{"size", "256"}}, "bevel_256");
  EXPECT_GE(small.output.lines_drawn, 3u);
  std::set<uint32_t> chains;
  for (const FeatureLine& l : small.output.feature_lines)
    if (l.kept) chains.insert(l.chain);
  EXPECT_GE(chains.size(), 1u);
  const Rendered big = renderWith(s, {{"size", "1024"}}, "bevel_1024");
  EXPECT_EQ(big.output.lines_drawn, 0u);
  const Rendered paper = renderWith(s, {{"size", "256"}, {"resolution", "640"}}, "bevel_paper_256");
  EXPECT_EQ(paper.output.lines_drawn, 0u);
  // Wide bevels (0.2) are smooth at every size.
  const Rendered wide = renderWith(bevelledScene(0.2, 3), {{"size", "256"}}, "bevel_wide_256");
  EXPECT_EQ(wide.output.lines_drawn, 0u);
}

}  // namespace
}  // namespace bwthumb::engine
