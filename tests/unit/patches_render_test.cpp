// SPDX-License-Identifier: GPL-3.0-or-later
// Patch graph (§5.2) on real Embree renders of the synthetic scenes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "bwthumb/core/model.h"
#include "bwthumb/styles/bw/patches.h"
#include "bwthumb/core/render.h"
#include "scenes.h"
#include "test_paths.h"

namespace bwthumb::engine {
namespace {

Model modelOf(const test::SceneDesc& scene) {
  auto model = buildModel(test::toSoup(scene), {});
  EXPECT_TRUE(model.ok());
  return std::move(model).value();
}

ViewParams view(double azimuth, double elevation) {
  ViewParams v;
  v.azimuth_deg = azimuth;
  v.elevation_deg = elevation;
  return v;
}

PatchGraph analyse(const Model& model, const ViewParams& v, int width, int height,
                   const std::string& png = {}) {
  auto camera = makeCamera(v, model, width, height);
  EXPECT_TRUE(camera.ok());
  auto buffers = renderBuffers(model, *camera, {}, Deadline::never());
  EXPECT_TRUE(buffers.ok());
  auto graph = buildPatchGraph(model, *buffers, {}, Deadline::never());
  EXPECT_TRUE(graph.ok()) << (graph.ok() ? "" : graph.error().internal_message);
  if (!graph.ok()) return {};
  if (!png.empty()) {
    // Debug view: patches in hashed colours, boundaries dark.
    cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const int32_t l = graph->labels[static_cast<size_t>(y) * width + x];
        if (l < 0) continue;
        const uint32_t h = static_cast<uint32_t>(l) * 2654435761u;
        img.at<cv::Vec3b>(y, x) = {uint8_t(64 + (h >> 8) % 160), uint8_t(64 + (h >> 16) % 160),
                                   uint8_t(64 + (h >> 24) % 160)};
      }
    cv::imwrite((test::outputDir("patches") / (png + ".png")).string(), img);
  }
  return std::move(graph).value();
}

std::set<uint32_t> componentsOf(const PatchGraph& g) {
  std::set<uint32_t> s;
  for (const auto& p : g.patches) s.insert(p.component);
  return s;
}

// A U profile (arms up along +Y) extruded along Z: one edge-connected component.
test::SceneDesc uShape() {
  test::SceneMesh m;
  m.name = "u";
  const double px[10][2] = {{0, 0}, {1, 0}, {2, 0}, {3, 0}, {3, 3},
                            {2, 3}, {2, 1}, {1, 1}, {1, 3}, {0, 3}};  // outline, CCW
  for (int z = 0; z < 2; ++z)
    for (const auto& p : px) m.positions.push_back({p[0], p[1], double(z)});
  auto cap = [&](int z, std::array<uint32_t, 3> t) {
    const uint32_t o = 10 * z;
    if (z == 0)
      m.triangles.push_back({o + t[0], o + t[2], o + t[1]});
    else
      m.triangles.push_back({o + t[0], o + t[1], o + t[2]});
  };
  const std::array<std::array<uint32_t, 3>, 8> caps{{
      {0, 1, 7},
      {0, 7, 8},
      {0, 8, 9},  // left arm (fan, with the T-vertex 7 on its edge)
      {1, 2, 6},
      {1, 6, 7},  // base between the arms
      {3, 4, 5},
      {3, 5, 6},
      {3, 6, 2},  // right arm
  }};
  for (int z = 0; z < 2; ++z)
    for (const auto& t : caps) cap(z, t);
  for (uint32_t i = 0; i < 10; ++i) {
    const uint32_t j = (i + 1) % 10;
    m.triangles.push_back({i, j, j + 10});
    m.triangles.push_back({i, j + 10, i + 10});
  }
  test::SceneDesc s;
  s.meshes.push_back(m);
  s.nodes.push_back({"u", 0, Mat4::identity()});
  return s;
}

TEST(PatchRender, BoxFacesAreOnePatch) {
  for (const auto& scene : {test::unitCube()}) {
    const Model model = modelOf(scene);
    const PatchGraph g = analyse(model, view(35, 25), 400, 400, "cube");
    ASSERT_EQ(g.patches.size(), 1u);
    EXPECT_TRUE(g.boundaries.empty());
    EXPECT_DOUBLE_EQ(g.patches[0].area, 1.0);
    EXPECT_EQ(g.patches[0].perimeter_px, g.patches[0].background_px);
  }
  // Per-face split vertices weld back: still one patch.
  test::SceneDesc split;
  split.meshes.push_back(test::splitBoxMesh("b", {-1, -1, -1}, {1, 1, 1}));
  split.nodes.push_back({"b", 0, Mat4::identity()});
  const PatchGraph g = analyse(modelOf(split), view(-50, 30), 400, 300);
  EXPECT_EQ(g.patches.size(), 1u);
}

TEST(PatchRender, BoxOnBox) {
  const Model model = modelOf(test::boxOnBox());
  const PatchGraph g = analyse(model, view(35, 25), 800, 800, "box_on_box");
  ASSERT_EQ(g.patches.size(), 2u);
  ASSERT_EQ(g.boundaries.size(), 1u);
  const Boundary& b = g.boundaries[0];
  // Component 1 is the top box.
  EXPECT_EQ(g.patches[b.front].component, 1u);
  EXPECT_EQ(g.patches[b.back].component, 0u);
  // They touch: most of the boundary is the contact crease (D-patch-4); the rest is the top box's
  // silhouette over the base's top face just behind it.
  EXPECT_LT(b.depth_diff, 0.12);
  EXPECT_GT(b.length, 0.3);
  EXPECT_TRUE(g.inclusions.empty());
}

TEST(PatchRender, BoxWellInFrontHasLargeDepthDifference) {
  test::SceneDesc s;
  s.meshes.push_back(test::boxMesh("back", {-1, -1, -1}, {1, 1, -0.6}));
  s.meshes.push_back(test::boxMesh("front", {-0.3, -0.3, 0.6}, {0.3, 0.3, 1}));
  s.nodes.push_back({"back", 0, Mat4::identity()});
  s.nodes.push_back({"front", 1, Mat4::identity()});
  const Model model = modelOf(s);
  const PatchGraph g = analyse(model, view(10, 10), 600, 600, "box_in_front");
  ASSERT_EQ(g.patches.size(), 2u);
  ASSERT_EQ(g.boundaries.size(), 1u);
  const Boundary& b = g.boundaries[0];
  EXPECT_EQ(g.patches[b.front].component, 1u);
  EXPECT_GT(b.depth_diff, 0.5);
  // The front box lies inside the back box's silhouette: an inclusion edge.
  ASSERT_EQ(g.inclusions.size(), 1u);
  EXPECT_EQ(g.inclusions[0], (std::array<uint32_t, 2>{b.back, b.front}));
}

TEST(PatchRender, TableLegsAreSeparatePatches) {
  const Model model = modelOf(test::table());
  const PatchGraph g = analyse(model, view(35, 25), 800, 600, "table");
  ASSERT_GE(g.patches.size(), 5u);
  EXPECT_EQ(componentsOf(g).size(), 5u);
  std::vector<int> per_component(5, 0);
  for (const auto& p : g.patches) ++per_component[p.component];
  for (int n : per_component) EXPECT_EQ(n, 1);
  // Every leg meets the top, which occludes it; the far back leg is seen far behind the top's
  // front edge and has the largest depth difference.
  uint32_t top = 0;
  for (uint32_t i = 0; i < g.patches.size(); ++i)
    if (g.patches[i].component == 0) top = i;
  EXPECT_EQ(g.boundaries.size(), 4u);
  const Boundary* far_leg = nullptr;
  for (const auto& b : g.boundaries) {
    EXPECT_EQ(b.front, top);
    if (!far_leg || b.depth_diff > far_leg->depth_diff) far_leg = &b;
  }
  ASSERT_NE(far_leg, nullptr);
  EXPECT_EQ(g.patches[far_leg->back].component, 1u);  // leg0 at (-0.85, -0.45)
  EXPECT_TRUE(g.inclusions.empty());
}

TEST(PatchRender, SelfOcclusionSplitsAComponent) {
  const Model model = modelOf(uShape());
  ASSERT_EQ(model.components.size(), 1u);
  // Seen from +X the near arm hides the base; above it the far arm shows: pixels of non-adjacent
  // triangles of one component meet, so the component is two patches, the near arm in front.
  const PatchGraph g = analyse(model, view(90, 25), 600, 600, "u_shape");
  ASSERT_EQ(g.patches.size(), 2u);
  EXPECT_EQ(g.patches[0].component, 0u);
  EXPECT_EQ(g.patches[1].component, 0u);
  ASSERT_EQ(g.boundaries.size(), 1u);
  const uint32_t near_arm = g.patches[0].area > g.patches[1].area ? 0 : 1;
  EXPECT_EQ(g.boundaries[0].front, near_arm);
  EXPECT_GT(g.boundaries[0].depth_diff, 0.2);
}

TEST(PatchRender, WheelsSplitTheAxleAndEncloseItsEnd) {
  // Three wheels on an axle: the wheels occlude the axle, which shows as three pieces; the piece
  // sticking out of the near wheel is enclosed by it. Cylinder caps (fans) are one patch each.
  const Model model = modelOf(test::wheels(3));
  const PatchGraph g = analyse(model, view(60, 20), 800, 600, "wheels");
  std::vector<int> per_component(model.components.size(), 0);
  for (const auto& p : g.patches) ++per_component[p.component];
  EXPECT_EQ(per_component[0], 3);  // the axle
  for (size_t c = 1; c < per_component.size(); ++c) EXPECT_EQ(per_component[c], 1);
  ASSERT_EQ(g.inclusions.size(), 1u);
  EXPECT_NE(g.patches[g.inclusions[0][0]].component, 0u);
  EXPECT_EQ(g.patches[g.inclusions[0][1]].component, 0u);
  EXPECT_EQ(g.patches[g.inclusions[0][1]].background_px, 0);
}

// Patch index -> (component, rank among that component's patches in raster order).
std::vector<std::pair<uint32_t, int>> keys(const PatchGraph& g) {
  std::vector<std::pair<uint32_t, int>> k;
  std::map<uint32_t, int> seen;
  for (const auto& p : g.patches) k.push_back({p.component, seen[p.component]++});
  return k;
}

// The graph does not depend on the analysis resolution (areas as fractions, lengths as ratios);
// D(P) is in pixels and doubles with the resolution.
void expectResolutionIndependent(const test::SceneDesc& scene, const ViewParams& v,
                                 const char* name) {
  SCOPED_TRACE(name);
  const Model model = modelOf(scene);
  const PatchGraph lo = analyse(model, v, 800, 600, std::string(name) + "_800");
  const PatchGraph hi = analyse(model, v, 1600, 1200);
  ASSERT_EQ(lo.patches.size(), hi.patches.size());
  ASSERT_EQ(lo.boundaries.size(), hi.boundaries.size());
  EXPECT_EQ(lo.inclusions.size(), hi.inclusions.size());
  const auto klo = keys(lo), khi = keys(hi);
  std::map<std::pair<uint32_t, int>, uint32_t> hi_index;
  for (uint32_t i = 0; i < khi.size(); ++i) hi_index[khi[i]] = i;
  std::vector<uint32_t> to_hi(lo.patches.size());
  for (uint32_t i = 0; i < klo.size(); ++i) {
    ASSERT_TRUE(hi_index.count(klo[i]));
    const uint32_t j = to_hi[i] = hi_index[klo[i]];
    const Patch& a = lo.patches[i];
    const Patch& b = hi.patches[j];
    EXPECT_NEAR(a.area, b.area, 0.01 * b.area) << "patch " << i;
    EXPECT_NEAR(b.max_dt_px / a.max_dt_px, 2.0, 0.06) << "patch " << i;
  }
  for (const Boundary& a : lo.boundaries) {
    const uint32_t f = to_hi[a.front], k = to_hi[a.back];
    const Boundary* b = nullptr;
    for (const auto& x : hi.boundaries)
      if (x.front == f && x.back == k) b = &x;
    ASSERT_NE(b, nullptr) << "boundary " << a.front << "->" << a.back << " changed";
    // 3%, plus the raster quantisation of a short boundary: about one pixel edge at each end, in
    // each direction, at the lower resolution.
    const double quantum =
        4.0 / std::min(lo.patches[a.front].perimeter_px, lo.patches[a.back].perimeter_px);
    EXPECT_NEAR(a.length, b->length, 0.03 * b->length + quantum);
    if (a.length_px >= 100) {
      EXPECT_NEAR(a.length, b->length, 0.03 * b->length);
    }
    EXPECT_NEAR(a.depth_diff, b->depth_diff, 0.02 * b->depth_diff + 1e-3);
  }
  for (const auto& inc : lo.inclusions) {
    const std::array<uint32_t, 2> mapped{to_hi[inc[0]], to_hi[inc[1]]};
    EXPECT_NE(std::find(hi.inclusions.begin(), hi.inclusions.end(), mapped), hi.inclusions.end());
  }
}

TEST(PatchRender, ResolutionIndependent) {
  expectResolutionIndependent(test::boxOnBox(), view(35, 25), "box_on_box");
  expectResolutionIndependent(test::table(), view(35, 25), "table");
  expectResolutionIndependent(uShape(), view(90, 25), "u_shape");
  expectResolutionIndependent(test::wheels(3), view(60, 20), "wheels");
}

}  // namespace
}  // namespace bwthumb::engine
