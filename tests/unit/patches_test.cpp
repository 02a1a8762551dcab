// SPDX-License-Identifier: GPL-3.0-or-later
// Patch graph (§5.2) on hand-made face-ID buffers with exact expectations.
#include "bwthumb/styles/bw/patches.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "canvas.h"

namespace bwthumb::engine {
namespace {

using test::Canvas;

PatchGraph build(const Canvas& c, const PatchOptions& options = {}) {
  auto graph = buildPatchGraph(c.model(), c.buffers(), options, Deadline::never());
  EXPECT_TRUE(graph.ok()) << (graph.ok() ? "" : graph.error().internal_message);
  return graph.ok() ? std::move(graph).value() : PatchGraph{};
}

const Boundary* findBoundary(const PatchGraph& g, uint32_t a, uint32_t b) {
  for (const auto& bd : g.boundaries)
    if ((bd.front == a && bd.back == b) || (bd.front == b && bd.back == a)) return &bd;
  return nullptr;
}

// Options making fragments of fewer than `px` pixels at this canvas size.
PatchOptions fragmentsBelow(const Canvas& c, double px) {
  PatchOptions o;
  o.min_fragment_px_at_1600 = px * 1600.0 * 1600.0 / (double(c.width()) * c.height());
  return o;
}

TEST(PatchGraph, TwoRectanglesSideBySide) {
  Canvas c(40, 30);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  c.fill(5, 5, 15, 25, a, 2.0f);   // 10 x 20, nearer
  c.fill(15, 5, 25, 25, b, 3.0f);  // 10 x 20
  PatchOptions o;
  o.min_depth_range = 0;
  const PatchGraph g = build(c, o);
  ASSERT_EQ(g.patches.size(), 2u);
  EXPECT_EQ(g.foreground_px, 400u);
  const Patch& pa = g.patches[0];
  const Patch& pb = g.patches[1];
  EXPECT_EQ(pa.component, 0u);
  EXPECT_EQ(pb.component, 1u);
  EXPECT_EQ(pa.pixels, 200u);
  EXPECT_DOUBLE_EQ(pa.area, 0.5);
  EXPECT_DOUBLE_EQ(pa.perimeter_px, 60);
  EXPECT_DOUBLE_EQ(pa.background_px, 40);
  EXPECT_DOUBLE_EQ(pb.background_px, 40);
  EXPECT_DOUBLE_EQ(pa.border_px, 0);
  EXPECT_DOUBLE_EQ(pa.mean_depth, 2.0);
  EXPECT_EQ(pa.bbox, (std::array<int, 4>{5, 5, 14, 24}));
  EXPECT_EQ(pb.bbox, (std::array<int, 4>{15, 5, 24, 24}));
  EXPECT_DOUBLE_EQ(pa.max_dt_px, 5.0);
  EXPECT_DOUBLE_EQ(g.depth_min, 2.0);
  EXPECT_DOUBLE_EQ(g.depth_max, 3.0);
  ASSERT_EQ(g.boundaries.size(), 1u);
  const Boundary& bd = g.boundaries[0];
  EXPECT_EQ(bd.front, 0u);
  EXPECT_EQ(bd.back, 1u);
  EXPECT_DOUBLE_EQ(bd.length_px, 20);
  EXPECT_DOUBLE_EQ(bd.length, 20.0 / 60.0);
  EXPECT_DOUBLE_EQ(bd.depth_diff, 1.0);  // the whole depth range
  EXPECT_TRUE(g.inclusions.empty());
  EXPECT_EQ(g.fragments_merged, 0u);
  // Labels: exactly the painted pixels.
  EXPECT_EQ(g.labels[10 * 40 + 5], 0);
  EXPECT_EQ(g.labels[10 * 40 + 15], 1);
  EXPECT_EQ(g.labels[10 * 40 + 4], kBackground);
}

TEST(PatchGraph, FrontIsTheNearerSideWhicheverIndex) {
  Canvas c(40, 30);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  c.fill(5, 5, 15, 25, a, 3.0f);
  c.fill(15, 5, 25, 25, b, 2.5f);
  const PatchGraph g = build(c);
  ASSERT_EQ(g.boundaries.size(), 1u);
  EXPECT_EQ(g.boundaries[0].front, 1u);
  EXPECT_EQ(g.boundaries[0].back, 0u);
  // Depth range 0.5 equals the floor: d = 0.5 / 0.5.
  EXPECT_DOUBLE_EQ(g.depth_scale, 0.5);
  EXPECT_NEAR(g.boundaries[0].depth_diff, 1.0, 1e-12);
}

TEST(PatchGraph, DepthRangeFloorKeepsSmallStepsSmall) {
  // D-patch-3: a 0.01 step in a scene 0.01 deep is 2% of the 0.5 floor, not 100%.
  Canvas c(40, 30);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  c.fill(5, 5, 15, 25, a, 2.0f);
  c.fill(15, 5, 25, 25, b, 2.01f);
  const PatchGraph g = build(c);
  ASSERT_EQ(g.boundaries.size(), 1u);
  EXPECT_NEAR(g.boundaries[0].depth_diff, 0.02, 1e-5);
}

TEST(PatchGraph, MedianDecidesOcclusionDespiteOutliers) {
  Canvas c(40, 30);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  c.fill(5, 5, 15, 25, a, 2.0f);
  c.fill(15, 5, 25, 25, b, 2.2f);
  // Three boundary rows of b are much nearer than a (mean says b is in front, median says a).
  for (int y = 5; y < 8; ++y) c.fill(15, y, 25, y + 1, b, 0.5f);
  const PatchGraph g = build(c);
  const Boundary* bd = findBoundary(g, 0, 1);
  ASSERT_NE(bd, nullptr);
  EXPECT_EQ(bd->front, 0u);
}

TEST(PatchGraph, CreaseBetweenTouchingSurfacesHasNoDepthJump) {
  // D-patch-4: two depth ramps meeting continuously at x = 20 (a crease, like a box standing on
  // another): the pixel-to-pixel difference is a slope artefact, the extrapolated jump is 0.
  Canvas c(40, 20);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 40; ++x) {
      const double px = x + 0.5;
      if (x < 20)
        c.set(x, y, a, static_cast<float>(1.0 + 0.05 * px));
      else
        c.set(x, y, b, static_cast<float>(2.0 - 0.03 * (px - 20)));
    }
  const PatchGraph g = build(c);
  ASSERT_EQ(g.boundaries.size(), 1u);
  EXPECT_LT(g.boundaries[0].depth_diff, 1e-5);
  // The same ramps with a 0.3 step are clearly apart.
  for (int y = 0; y < 20; ++y)
    for (int x = 20; x < 40; ++x) c.set(x, y, b, static_cast<float>(2.3 - 0.03 * (x + 0.5 - 20)));
  const PatchGraph g2 = build(c);
  ASSERT_EQ(g2.boundaries.size(), 1u);
  EXPECT_NEAR(g2.boundaries[0].depth_diff, 0.3 / g2.depth_scale, 1e-4);
  EXPECT_EQ(g2.boundaries[0].front, 0u);
}

TEST(PatchGraph, HoleGivesInclusionEdge) {
  Canvas c(50, 50);
  const uint32_t outer = c.addTriangle(0, {0, 1, 2});
  const uint32_t inner = c.addTriangle(1, {3, 4, 5});
  c.fill(10, 10, 40, 40, outer, 5.0f);  // 30 x 30
  c.fill(20, 20, 30, 30, inner, 4.0f);  // 10 x 10 in the middle
  const PatchGraph g = build(c);
  ASSERT_EQ(g.patches.size(), 2u);
  EXPECT_EQ(g.patches[0].component, 0u);
  EXPECT_EQ(g.patches[0].pixels, 800u);
  EXPECT_DOUBLE_EQ(g.patches[0].perimeter_px, 160);
  EXPECT_DOUBLE_EQ(g.patches[0].background_px, 120);
  EXPECT_DOUBLE_EQ(g.patches[1].background_px, 0);
  EXPECT_DOUBLE_EQ(g.patches[1].perimeter_px, 40);
  // The ring is 10 px wide, but in its corners the hole is only diagonally near: pixel (15, 15)
  // is 6 px from the background and sqrt(50) from the hole.
  EXPECT_DOUBLE_EQ(g.patches[0].max_dt_px, 6.0);
  EXPECT_DOUBLE_EQ(g.patches[1].max_dt_px, 5.0);
  ASSERT_EQ(g.boundaries.size(), 1u);
  EXPECT_EQ(g.boundaries[0].front, 1u);
  EXPECT_DOUBLE_EQ(g.boundaries[0].length, 1.0);
  ASSERT_EQ(g.inclusions.size(), 1u);
  EXPECT_EQ(g.inclusions[0], (std::array<uint32_t, 2>{0, 1}));
}

TEST(PatchGraph, NestedHolesAndStraddlingPatches) {
  // D-patch-5. A (outer ring) holds B; B holds C. W is a window in A and X straddles W and A:
  // X is enclosed by A together with W, so A -> X is an inclusion although X also touches W.
  Canvas c(80, 60);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  const uint32_t cc = c.addTriangle(2, {6, 7, 8});
  const uint32_t w = c.addTriangle(3, {9, 10, 11});
  const uint32_t x = c.addTriangle(4, {12, 13, 14});
  c.fill(0, 0, 80, 60, a, 9.0f);  // touches the image border
  c.fill(5, 5, 35, 35, b, 8.0f);
  c.fill(15, 15, 25, 25, cc, 7.0f);
  c.fill(45, 10, 70, 40, w, 8.0f);
  c.fill(40, 20, 50, 25, x, 7.0f);  // half in A, half in W
  const PatchGraph g = build(c);
  ASSERT_EQ(g.patches.size(), 5u);
  auto id = [&](int px, int py) { return static_cast<uint32_t>(g.labels[py * 80 + px]); };
  const uint32_t ia = id(0, 0), ib = id(6, 6), ic = id(20, 20), iw = id(60, 30), ix = id(42, 22);
  EXPECT_DOUBLE_EQ(g.patches[ia].border_px, 2 * (80 + 60));
  EXPECT_DOUBLE_EQ(g.patches[ia].background_px, 2 * (80 + 60));
  std::vector<std::array<uint32_t, 2>> expected{{ia, ib}, {ia, iw}, {ia, ix}, {ib, ic}};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(g.inclusions, expected);
}

TEST(PatchGraph, PatchTouchingBackgroundIsNotEnclosed) {
  Canvas c(50, 30);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  c.fill(5, 5, 45, 25, a, 5.0f);
  c.fill(20, 10, 30, 25, b, 4.0f);  // reaches a's bottom edge: touches the background
  const PatchGraph g = build(c);
  ASSERT_EQ(g.patches.size(), 2u);
  EXPECT_EQ(g.boundaries.size(), 1u);
  EXPECT_TRUE(g.inclusions.empty());
}

TEST(PatchGraph, FloodingFollowsMeshConnectivity) {
  Canvas c(40, 20);
  // Same component, triangles sharing vertex 2: one patch.
  const uint32_t t0 = c.addTriangle(0, {0, 1, 2});
  const uint32_t t1 = c.addTriangle(0, {2, 3, 4});
  // Same component, no shared vertex (self-occlusion): two patches.
  const uint32_t t2 = c.addTriangle(1, {5, 6, 7});
  const uint32_t t3 = c.addTriangle(1, {8, 9, 10});
  c.fill(0, 0, 10, 10, t0, 2.0f);
  c.fill(10, 0, 20, 10, t1, 2.0f);
  c.fill(20, 0, 30, 10, t2, 2.0f);
  c.fill(30, 0, 40, 10, t3, 3.0f);
  const PatchGraph g = build(c);
  ASSERT_EQ(g.patches.size(), 3u);
  EXPECT_EQ(g.patches[0].pixels, 200u);
  EXPECT_EQ(g.patches[1].component, 1u);
  EXPECT_EQ(g.patches[2].component, 1u);
  EXPECT_EQ(g.labels[5 * 40 + 25], 1);
  EXPECT_EQ(g.labels[5 * 40 + 35], 2);
}

TEST(PatchGraph, SharedVertexAcrossComponentsDoesNotJoin) {
  // Components join by shared edges (§5.1): triangles sharing only a vertex may lie in different
  // components, and their pixels then are different patches.
  Canvas c(20, 10);
  const uint32_t t0 = c.addTriangle(0, {0, 1, 2});
  const uint32_t t1 = c.addTriangle(1, {2, 3, 4});
  c.fill(0, 0, 10, 10, t0, 2.0f);
  c.fill(10, 0, 20, 10, t1, 2.0f);
  const PatchGraph g = build(c);
  EXPECT_EQ(g.patches.size(), 2u);
}

TEST(PatchGraph, SpeckleIsMergedAndCounted) {
  Canvas c(30, 30);
  const uint32_t big = c.addTriangle(0, {0, 1, 2});
  const uint32_t other = c.addIsolatedTriangle(0);
  c.fill(5, 5, 25, 25, big, 2.0f);
  c.set(10, 10, other, 2.0f);  // an L of three pixels
  c.set(11, 10, other, 2.0f);
  c.set(10, 11, other, 2.0f);
  const PatchGraph g = build(c, fragmentsBelow(c, 12));
  ASSERT_EQ(g.patches.size(), 1u);
  EXPECT_EQ(g.patches[0].pixels, 400u);
  EXPECT_EQ(g.fragments_merged, 1u);
  EXPECT_TRUE(g.boundaries.empty());
  EXPECT_DOUBLE_EQ(g.patches[0].perimeter_px, 80);
  EXPECT_EQ(g.labels[10 * 30 + 10], 0);
  EXPECT_DOUBLE_EQ(g.patches[0].max_dt_px, 10.0);
}

TEST(PatchGraph, SinglePixelSpeckleNeverBecomesAPatch) {
  // Default options on a small canvas (the area threshold scales below one pixel): single pixels
  // of an unconnected triangle, of the same and of another component, are still merged.
  Canvas c(200, 200);
  const uint32_t big = c.addTriangle(0, {0, 1, 2});
  const uint32_t same = c.addIsolatedTriangle(0);
  const uint32_t foreign = c.addIsolatedTriangle(1);
  c.fill(20, 20, 180, 180, big, 2.0f);
  c.set(50, 50, same, 2.0f);
  c.set(100, 100, foreign, 1.0f);
  c.set(20, 100, foreign, 1.0f);  // on the silhouette
  const PatchGraph g = build(c);
  ASSERT_EQ(g.patches.size(), 1u);
  EXPECT_EQ(g.fragments_merged, 3u);
  EXPECT_EQ(g.patches[0].component, 0u);
  EXPECT_EQ(g.patches[0].pixels, 160u * 160u);
}

TEST(PatchGraph, FragmentPrefersItsOwnComponent) {
  // A 2x2 fragment of component 0 touching the component-0 patch along 2 edges and a
  // component-1 patch along 4 edges joins component 0.
  Canvas c(30, 20);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  const uint32_t frag = c.addIsolatedTriangle(0);
  c.fill(0, 0, 15, 20, a, 2.0f);
  c.fill(15, 0, 30, 20, b, 2.0f);
  c.fill(13, 0, 15, 2, frag, 2.0f);  // left of the seam: 4 edges to a, 2 to b, border above
  c.fill(15, 5, 17, 7, frag, 2.0f);  // inside b, touching a on its left: 2 edges to a, 6 to b
  const PatchGraph g = build(c, fragmentsBelow(c, 12));
  ASSERT_EQ(g.patches.size(), 2u);
  EXPECT_EQ(g.fragments_merged, 2u);
  EXPECT_EQ(g.labels[0 * 30 + 13], 0);
  EXPECT_EQ(g.labels[5 * 30 + 15], 0);
  EXPECT_EQ(g.patches[0].pixels, 300u + 4u);
}

TEST(PatchGraph, FragmentWithoutOwnComponentJoinsLongestBoundary) {
  Canvas c(30, 20);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  const uint32_t frag = c.addTriangle(2, {6, 7, 8});
  c.fill(0, 0, 15, 20, a, 2.0f);
  c.fill(15, 0, 30, 20, b, 2.0f);
  c.fill(14, 8, 17, 11, frag, 1.0f);  // 3x3: one column in a, two in b
  const PatchGraph g = build(c, fragmentsBelow(c, 12));
  ASSERT_EQ(g.patches.size(), 2u);
  EXPECT_EQ(g.fragments_merged, 1u);
  EXPECT_EQ(g.labels[9 * 30 + 14], 1);
  EXPECT_EQ(g.patches[1].component, 1u);
}

TEST(PatchGraph, IsolatedFragmentIsKept) {
  Canvas c(30, 20);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t dot = c.addTriangle(1, {3, 4, 5});
  c.fill(2, 2, 20, 18, a, 2.0f);
  c.fill(25, 5, 27, 7, dot, 2.0f);  // 4 px alone in the background
  const PatchGraph g = build(c, fragmentsBelow(c, 12));
  ASSERT_EQ(g.patches.size(), 2u);
  EXPECT_EQ(g.fragments_merged, 0u);
  EXPECT_EQ(g.foreground_px, 18u * 16u + 4u);
}

TEST(PatchGraph, SliverIsMerged) {
  // A one-pixel-wide line of another triangle group along a boundary is raster noise.
  Canvas c(100, 60);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t line = c.addIsolatedTriangle(0);
  c.fill(10, 10, 90, 50, a, 2.0f);
  c.fill(30, 10, 31, 30, line, 2.0f);  // 20 px line from a's top edge
  PatchOptions keep;
  keep.max_sliver_px_at_1600 = 0;
  EXPECT_EQ(build(c, keep).patches.size(), 2u);
  const PatchGraph g = build(c);  // default: 48 px at 1600 side -> 3 px here; line is longer
  EXPECT_EQ(g.patches.size(), 2u);
  PatchOptions merge;
  merge.max_sliver_px_at_1600 = 21.0 * 1600 / std::sqrt(100.0 * 60.0);
  const PatchGraph gm = build(c, merge);
  EXPECT_EQ(gm.patches.size(), 1u);
  EXPECT_EQ(gm.fragments_merged, 1u);
}

TEST(PatchGraph, DistanceTransformMaximaOfRectangles) {
  // Exact Euclidean DT, distance to the nearest pixel outside the patch: a W x H rectangle has
  // max floor((min(W, H) + 1) / 2) (OpenCV counts the distance between pixel centres).
  struct Case {
    int w, h;
    double expected;
  };
  for (const Case& k : {Case{10, 20, 5}, Case{7, 9, 4}, Case{1, 30, 1}, Case{2, 2, 1},
                        Case{31, 31, 16}, Case{64, 40, 20}}) {
    Canvas c(80, 60);
    const uint32_t t = c.addTriangle(0, {0, 1, 2});
    c.fill(5, 5, 5 + k.w, 5 + k.h, t, 2.0f);
    PatchOptions o;
    o.max_sliver_px_at_1600 = 0;  // keep the thin ones
    const PatchGraph g = build(c, o);
    ASSERT_EQ(g.patches.size(), 1u);
    EXPECT_DOUBLE_EQ(g.patches[0].max_dt_px, k.expected) << k.w << "x" << k.h;
  }
}

TEST(PatchGraph, DistanceTransformTreatsImageBorderAsOutside) {
  Canvas c(10, 40);
  const uint32_t t = c.addTriangle(0, {0, 1, 2});
  c.fill(0, 0, 10, 40, t, 2.0f);  // the whole image
  const PatchGraph g = build(c);
  ASSERT_EQ(g.patches.size(), 1u);
  EXPECT_DOUBLE_EQ(g.patches[0].max_dt_px, 5.0);
  EXPECT_DOUBLE_EQ(g.patches[0].border_px, 100);
  EXPECT_DOUBLE_EQ(g.patches[0].background_px, 100);
}

TEST(PatchGraph, DistanceTransformIsPerPatchNotPerForeground) {
  // Two touching 10-wide rectangles form a 20-wide foreground, yet each patch's D is 5.
  Canvas c(40, 40);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  c.fill(5, 5, 15, 35, a, 2.0f);
  c.fill(15, 5, 25, 35, b, 2.0f);
  const PatchGraph g = build(c);
  ASSERT_EQ(g.patches.size(), 2u);
  EXPECT_DOUBLE_EQ(g.patches[0].max_dt_px, 5.0);
  EXPECT_DOUBLE_EQ(g.patches[1].max_dt_px, 5.0);
}

TEST(PatchGraph, ManyOverlappingBoundingBoxesUseColouredTransforms) {
  // Concentric square rings: the bounding boxes overlap heavily, so D(P) runs one transform per
  // colour class. Each ring is 3 px wide (D = 2), the centre square 6 px (D = 3).
  const int rings = 12, side = 2 * 3 * rings + 6;
  Canvas c(side, side);
  for (int r = 0; r <= rings; ++r) {
    const uint32_t t = c.addTriangle(static_cast<uint32_t>(r), {3u * r, 3u * r + 1, 3u * r + 2});
    c.fill(3 * r, 3 * r, side - 3 * r, side - 3 * r, t, 10.0f - 0.1f * r);
  }
  const PatchGraph g = build(c);
  ASSERT_EQ(g.patches.size(), static_cast<size_t>(rings + 1));
  for (int r = 0; r < rings; ++r) EXPECT_DOUBLE_EQ(g.patches[r].max_dt_px, 2.0) << r;
  EXPECT_DOUBLE_EQ(g.patches[rings].max_dt_px, 3.0);
  EXPECT_EQ(g.inclusions.size(), static_cast<size_t>(rings));
  for (const auto& inc : g.inclusions) EXPECT_EQ(inc[1], inc[0] + 1);
}

TEST(PatchGraph, MinBoundaryPxDropsShortContacts) {
  Canvas c(30, 20);
  const uint32_t a = c.addTriangle(0, {0, 1, 2});
  const uint32_t b = c.addTriangle(1, {3, 4, 5});
  c.fill(0, 0, 10, 10, a, 2.0f);
  c.fill(10, 9, 20, 19, b, 2.0f);  // touches a along one pixel edge
  PatchOptions o;
  EXPECT_EQ(build(c, o).boundaries.size(), 1u);
  o.min_boundary_px = 2;
  const PatchGraph g = build(c, o);
  EXPECT_TRUE(g.boundaries.empty());
  EXPECT_DOUBLE_EQ(g.patches[0].perimeter_px, 40);  // the contact still counts as perimeter
}

TEST(PatchGraph, EmptyRenderIsEmptyScene) {
  Canvas c(20, 20);
  c.addTriangle(0, {0, 1, 2});
  auto g = buildPatchGraph(c.model(), c.buffers(), {}, Deadline::never());
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.error().code, ErrorCode::kEmptyScene);
}

TEST(PatchGraph, InconsistentBuffersAreRejected) {
  Canvas c(20, 20);
  const uint32_t t = c.addTriangle(0, {0, 1, 2});
  c.fill(2, 2, 10, 10, t, 2.0f);
  {
    RenderBuffers b = c.buffers();
    b.depth.pop_back();
    auto g = buildPatchGraph(c.model(), b, {}, Deadline::never());
    ASSERT_FALSE(g.ok());
    EXPECT_EQ(g.error().code, ErrorCode::kInvalidParameter);
  }
  {
    RenderBuffers b = c.buffers();
    b.triangle[3 * 20 + 3] = 7;  // no such triangle
    auto g = buildPatchGraph(c.model(), b, {}, Deadline::never());
    ASSERT_FALSE(g.ok());
    EXPECT_EQ(g.error().code, ErrorCode::kInvalidParameter);
  }
  {
    RenderBuffers b = c.buffers();
    b.component[3 * 20 + 3] = 1;  // disagrees with the model
    auto g = buildPatchGraph(c.model(), b, {}, Deadline::never());
    ASSERT_FALSE(g.ok());
    EXPECT_EQ(g.error().code, ErrorCode::kInvalidParameter);
  }
  {
    RenderBuffers b = c.buffers();
    b.depth[3 * 20 + 3] = std::nanf("");
    auto g = buildPatchGraph(c.model(), b, {}, Deadline::never());
    ASSERT_FALSE(g.ok());
    EXPECT_EQ(g.error().code, ErrorCode::kInvalidParameter);
  }
  {
    RenderBuffers b;
    auto g = buildPatchGraph(c.model(), b, {}, Deadline::never());
    ASSERT_FALSE(g.ok());
    EXPECT_EQ(g.error().code, ErrorCode::kInvalidParameter);
  }
}

TEST(PatchGraph, ExpiredDeadlineFails) {
  Canvas c(20, 20);
  const uint32_t t = c.addTriangle(0, {0, 1, 2});
  c.fill(2, 2, 10, 10, t, 2.0f);
  auto g = buildPatchGraph(c.model(), c.buffers(), {}, Deadline(Deadline::Clock::now()));
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.error().code, ErrorCode::kDeadlineExceeded);
}

// Invariants on a seeded Voronoi scene with speckle.
TEST(PatchGraph, VoronoiInvariants) {
  const Canvas c = test::voronoiCanvas(400, 400, 12, 7, 500);
  const PatchGraph g = build(c);
  ASSERT_FALSE(g.patches.empty());
  uint64_t pixels = 0;
  double area = 0;
  for (const auto& p : g.patches) {
    pixels += p.pixels;
    area += p.area;
    EXPECT_GE(p.pixels, 2u);
    EXPECT_GE(p.max_dt_px, 1.0);
    EXPECT_GE(p.perimeter_px, p.background_px);
  }
  EXPECT_EQ(pixels, g.foreground_px);
  EXPECT_EQ(g.foreground_px, c.buffers().hit_pixels);
  EXPECT_NEAR(area, 1.0, 1e-9);
  EXPECT_GT(g.fragments_merged, 50u);  // the speckle
  // Every cell (one component each) is one patch: speckle never survives.
  std::vector<int> per_component(c.model().components.size(), 0);
  for (const auto& p : g.patches) ++per_component[p.component];
  for (int n : per_component) EXPECT_EQ(n, 1);
  // Perimeter = background edges + shared edges (min_boundary_px = 1 keeps all contacts).
  std::vector<double> shared(g.patches.size(), 0);
  for (const auto& b : g.boundaries) {
    shared[b.front] += b.length_px;
    shared[b.back] += b.length_px;
    EXPECT_GT(b.length, 0);
    EXPECT_LE(b.length, 1);
    EXPECT_GE(b.depth_diff, 0);
    EXPECT_LE(b.depth_diff, 1);
    EXPECT_LE(g.patches[b.front].mean_depth, g.patches[b.back].mean_depth + 0.05);
  }
  for (size_t p = 0; p < g.patches.size(); ++p)
    EXPECT_DOUBLE_EQ(g.patches[p].perimeter_px, g.patches[p].background_px + shared[p]);
  for (size_t i = 1; i < g.boundaries.size(); ++i) {
    const auto& x = g.boundaries[i - 1];
    const auto& y = g.boundaries[i];
    EXPECT_LT(std::pair(std::min(x.front, x.back), std::max(x.front, x.back)),
              std::pair(std::min(y.front, y.back), std::max(y.front, y.back)));
  }
}

// Flooding agrees with a plain breadth-first search over the join rule on random 2x2-block noise
// (no fragment is small enough to merge), and the graph invariants hold.
TEST(PatchGraph, RandomNoiseMatchesReferenceFlood) {
  std::mt19937 rng(12345);
  for (int round = 0; round < 20; ++round) {
    const int w = 64, h = 48;
    Canvas c(w, h);
    std::uniform_int_distribution<uint32_t> vertex(0, 29), comp(0, 2);
    const int ntri = 40;
    for (int t = 0; t < ntri; ++t)
      c.addTriangle(comp(rng), {vertex(rng), vertex(rng), vertex(rng)});
    std::uniform_int_distribution<int> pick(-8, ntri - 1);  // negative: background
    std::uniform_real_distribution<float> depth(1.0f, 3.0f);
    for (int by = 0; by < h; by += 2)
      for (int bx = 0; bx < w; bx += 2) {
        const int t = pick(rng);
        if (t >= 0) c.fill(bx, by, bx + 2, by + 2, static_cast<uint32_t>(t), depth(rng));
      }
    PatchOptions o;
    o.min_fragment_px_at_1600 = 0;
    o.max_sliver_px_at_1600 = 0;
    auto result = buildPatchGraph(c.model(), c.buffers(), o, Deadline::never());
    if (c.buffers().hit_pixels == 0) continue;
    ASSERT_TRUE(result.ok());
    const PatchGraph& g = *result;
    EXPECT_EQ(g.fragments_merged, 0u);

    // Reference: BFS with the join rule.
    const auto& tri = c.buffers().triangle;
    const auto& m = c.model();
    auto joins = [&](uint32_t a, uint32_t b) {
      if (a == b) return true;
      if (m.triangle_component[a] != m.triangle_component[b]) return false;
      for (uint32_t va : m.triangles[a])
        for (uint32_t vb : m.triangles[b])
          if (va == vb) return true;
      return false;
    };
    std::vector<int> ref(static_cast<size_t>(w) * h, -1);
    int regions = 0;
    for (size_t s0 = 0; s0 < ref.size(); ++s0) {
      if (tri[s0] == kNoHit || ref[s0] >= 0) continue;
      std::vector<size_t> stack{s0};
      ref[s0] = regions;
      while (!stack.empty()) {
        const size_t i = stack.back();
        stack.pop_back();
        const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
        const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
        for (int k = 0; k < 4; ++k) {
          const int nx = x + dx[k], ny = y + dy[k];
          if (nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
          const size_t j = static_cast<size_t>(ny) * w + nx;
          if (tri[j] == kNoHit || ref[j] >= 0 || !joins(tri[i], tri[j])) continue;
          ref[j] = regions;
          stack.push_back(j);
        }
      }
      ++regions;
    }
    ASSERT_EQ(g.patches.size(), static_cast<size_t>(regions)) << "round " << round;
    // Same partition: labels map one to one.
    std::vector<int> map(regions, -1);
    for (size_t i = 0; i < ref.size(); ++i) {
      ASSERT_EQ(ref[i] < 0, g.labels[i] < 0);
      if (ref[i] < 0) continue;
      if (map[ref[i]] < 0) map[ref[i]] = g.labels[i];
      ASSERT_EQ(map[ref[i]], g.labels[i]);
    }
    // Invariants.
    std::vector<double> shared(g.patches.size(), 0);
    for (const auto& b : g.boundaries) {
      shared[b.front] += b.length_px;
      shared[b.back] += b.length_px;
    }
    for (size_t p = 0; p < g.patches.size(); ++p)
      EXPECT_DOUBLE_EQ(g.patches[p].perimeter_px, g.patches[p].background_px + shared[p]);
    for (const auto& inc : g.inclusions) {
      EXPECT_EQ(g.patches[inc[1]].background_px, 0);
      EXPECT_NE(findBoundary(g, inc[0], inc[1]), nullptr);
    }
  }
}

// Flooding and measuring run in row bands (PatchOptions::threads); the graph must not depend on
// the band count: the same labels, patches and boundaries (sums of depth samples may differ in
// the last bits, as they are added in another order). Random noise puts regions across every
// seam; the Voronoi canvas has large cells spanning several bands.
TEST(PatchGraph, BandCountDoesNotChangeTheGraph) {
  std::mt19937 rng(777);
  std::vector<Canvas> canvases;
  canvases.push_back(test::voronoiCanvas(400, 400, 12, 7, 500));
  for (int round = 0; round < 4; ++round) {
    const int w = 96, h = 320;
    Canvas& c = canvases.emplace_back(w, h);
    std::uniform_int_distribution<uint32_t> vertex(0, 29), comp(0, 2);
    const int ntri = 40;
    for (int t = 0; t < ntri; ++t) c.addTriangle(comp(rng), {vertex(rng), vertex(rng), vertex(rng)});
    std::uniform_int_distribution<int> pick(-8, ntri - 1);
    std::uniform_real_distribution<float> depth(1.0f, 3.0f);
    for (int by = 0; by < h; by += 2)
      for (int bx = 0; bx < w; bx += 2) {
        const int t = pick(rng);
        if (t >= 0) c.fill(bx, by, bx + 2, by + 2, static_cast<uint32_t>(t), depth(rng));
      }
  }
  for (size_t k = 0; k < canvases.size(); ++k) {
    PatchOptions one;
    one.threads = 1;
    const PatchGraph ref = build(canvases[k], one);
    ASSERT_FALSE(ref.patches.empty());
    for (unsigned threads : {2u, 3u, 5u}) {
      PatchOptions o;
      o.threads = threads;
      const PatchGraph g = build(canvases[k], o);
      SCOPED_TRACE("canvas " + std::to_string(k) + ", " + std::to_string(threads) + " threads");
      ASSERT_EQ(g.labels, ref.labels);
      EXPECT_EQ(g.fragments_merged, ref.fragments_merged);
      ASSERT_EQ(g.patches.size(), ref.patches.size());
      for (size_t p = 0; p < g.patches.size(); ++p) {
        const Patch &a = g.patches[p], &b = ref.patches[p];
        EXPECT_EQ(a.component, b.component);
        EXPECT_EQ(a.pixels, b.pixels);
        EXPECT_EQ(a.bbox, b.bbox);
        EXPECT_EQ(a.perimeter_px, b.perimeter_px);
        EXPECT_EQ(a.background_px, b.background_px);
        EXPECT_EQ(a.border_px, b.border_px);
        EXPECT_EQ(a.max_dt_px, b.max_dt_px);
        EXPECT_NEAR(a.mean_depth, b.mean_depth, 1e-12);
      }
      ASSERT_EQ(g.boundaries.size(), ref.boundaries.size());
      for (size_t i = 0; i < g.boundaries.size(); ++i) {
        EXPECT_EQ(g.boundaries[i].front, ref.boundaries[i].front);
        EXPECT_EQ(g.boundaries[i].back, ref.boundaries[i].back);
        EXPECT_EQ(g.boundaries[i].length_px, ref.boundaries[i].length_px);
        EXPECT_NEAR(g.boundaries[i].depth_diff, ref.boundaries[i].depth_diff, 1e-12);
      }
      EXPECT_EQ(g.inclusions, ref.inclusions);
    }
  }
}

}  // namespace
}  // namespace bwthumb::engine
