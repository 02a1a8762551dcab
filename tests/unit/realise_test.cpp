// SPDX-License-Identifier: GPL-3.0-or-later
// Layout realisation (§6.2) and feature-line tracing (§6.1) on hand-built patch graphs.
#include "bwthumb/styles/bw/realise.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <opencv2/imgcodecs.hpp>

#include "test_paths.h"

namespace bwthumb::engine {
namespace {

// A patch graph from a label function; D(P) is measured by brute force (tiny images only) unless
// overridden by the caller afterwards.
PatchGraph makeGraph(int w, int h, int patches, const std::function<int32_t(int, int)>& label) {
  PatchGraph g;
  g.width = w;
  g.height = h;
  g.labels.resize(static_cast<size_t>(w) * h);
  g.patches.resize(patches);
  for (auto& p : g.patches) p.bbox = {w, h, -1, -1};
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int32_t l = label(x, y);
      g.labels[static_cast<size_t>(y) * w + x] = l;
      if (l < 0) continue;
      Patch& p = g.patches[l];
      ++p.pixels;
      ++g.foreground_px;
      p.bbox = {std::min(p.bbox[0], x), std::min(p.bbox[1], y), std::max(p.bbox[2], x),
                std::max(p.bbox[3], y)};
    }
  }
  for (auto& p : g.patches) p.max_dt_px = 1000;  // wide unless a test says otherwise
  return g;
}

Labels makeLabels(const PatchGraph& g, std::vector<uint8_t> colours, std::vector<uint8_t> halos) {
  Labels l;
  l.color = std::move(colours);
  l.halo = std::move(halos);
  EXPECT_EQ(l.color.size(), g.patches.size());
  EXPECT_EQ(l.halo.size(), g.boundaries.size());
  return l;
}

uint8_t at(const LayoutImage& img, int x, int y) {
  return img.pixels[static_cast<size_t>(y) * img.width + x];
}

// Writes the layout for eyeballing: black, white, background as light grey.
void dump(const LayoutImage& img, const std::string& name) {
  cv::Mat m(img.height, img.width, CV_8U);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const uint8_t v = at(img, x, y);
      m.at<uint8_t>(y, x) = v == kPixBlack ? 0 : (v == kPixWhite ? 255 : 200);
    }
  cv::imwrite((test::outputDir("realise") / (name + ".png")).string(), m);
}

// Two black patches side by side (front left, back right) inside a background margin.
PatchGraph sideBySide() {
  PatchGraph g = makeGraph(200, 100, 2, [](int x, int y) -> int32_t {
    if (x < 10 || x >= 190 || y < 10 || y >= 90) return kBackground;
    return x < 100 ? 0 : 1;
  });
  g.boundaries.push_back(Boundary{0, 1, 80, 0.5, 0.3});
  return g;
}

class RealiseHaloWidth : public ::testing::TestWithParam<double> {};

TEST_P(RealiseHaloWidth, BandAcrossStraightBoundaryIsWidthWideOnBackPatchInOppositeColour) {
  const double width = GetParam();
  PatchGraph g = sideBySide();
  LayoutImage img = realiseLayout(g, makeLabels(g, {kBlack, kBlack}, {1}), {}, width);
  EXPECT_EQ(img.halos_drawn, 1u);
  EXPECT_EQ(img.lines_drawn, 0u);
  for (int y = 10 + 15; y < 90 - 15; ++y) {  // away from the band's rounded ends
    int band = 0, first = -1;
    for (int x = 0; x < img.width; ++x) {
      const uint8_t v = at(img, x, y);
      if (x < 10 || x >= 190) {
        ASSERT_EQ(v, kPixBackground);
      } else if (x < 100) {
        ASSERT_EQ(v, kPixBlack) << "front patch must not be touched at x=" << x;
      } else if (v == kPixWhite) {
        if (first < 0) first = x;
        ++band;
      }
    }
    EXPECT_EQ(first, 100) << "band starts at the boundary";
    EXPECT_NEAR(band, width, 1.0) << "row " << y;
    EXPECT_EQ(band, static_cast<int>(std::floor(width))) << "row " << y;
  }
  if (width == 5.0) dump(img, "halo_straight_w5");
}

INSTANTIATE_TEST_SUITE_P(Widths, RealiseHaloWidth, ::testing::Values(5.0, 8.0, 12.5, 35.0));

TEST(Realise, HaloDisabledDrawsNoBand) {
  PatchGraph g = sideBySide();
  LayoutImage img = realiseLayout(g, makeLabels(g, {kBlack, kBlack}, {0}), {}, 5.0);
  EXPECT_EQ(img.halos_drawn, 0u);
  for (int y = 10; y < 90; ++y)
    for (int x = 10; x < 190; ++x) ASSERT_EQ(at(img, x, y), kPixBlack);
}

TEST(Realise, ColoursPatchesAndKeepsBackground) {
  PatchGraph g = sideBySide();
  LayoutImage img = realiseLayout(g, makeLabels(g, {kWhite, kBlack}, {0}), {}, 5.0);
  EXPECT_EQ(at(img, 0, 0), kPixBackground);
  EXPECT_EQ(at(img, 50, 50), kPixWhite);
  EXPECT_EQ(at(img, 150, 50), kPixBlack);
}

TEST(Realise, HaloOnWhiteBackPatchIsBlack) {
  PatchGraph g = sideBySide();
  LayoutImage img = realiseLayout(g, makeLabels(g, {kBlack, kWhite}, {1}), {}, 5.0);
  EXPECT_EQ(at(img, 100, 50), kPixBlack);
  EXPECT_EQ(at(img, 104, 50), kPixBlack);
  EXPECT_EQ(at(img, 105, 50), kPixWhite);
  EXPECT_EQ(at(img, 99, 50), kPixBlack);
}

// A disk (front, patch 1) over a rectangle (back, patch 0): the halo is
// exactly the back pixels within Width of a front pixel that touches the back patch.
TEST(Realise, HaloAroundDiskMatchesBruteForceAndStaysOnBackPatch) {
  const int w = 160, h = 120;
  const double width = 7.0;
  PatchGraph g = makeGraph(w, h, 2, [](int x, int y) -> int32_t {
    if (x < 8 || x >= 152 || y < 8 || y >= 112) return kBackground;
    const double dx = x + 0.5 - 60, dy = y + 0.5 - 60;
    return dx * dx + dy * dy <= 30 * 30 ? 1 : 0;
  });
  g.boundaries.push_back(Boundary{1, 0, 188, 0.5, 0.2});
  LayoutImage img = realiseLayout(g, makeLabels(g, {kBlack, kBlack}, {1}), {}, width);
  dump(img, "halo_disk_w7");
  std::vector<std::pair<int, int>> sources;
  auto label = [&](int x, int y) {
    if (x < 0 || y < 0 || x >= w || y >= h) return kBackground;
    return g.labels[static_cast<size_t>(y) * w + x];
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (label(x, y) == 1 && (label(x - 1, y) == 0 || label(x + 1, y) == 0 ||
                               label(x, y - 1) == 0 || label(x, y + 1) == 0))
        sources.emplace_back(x, y);
  ASSERT_FALSE(sources.empty());
  int band = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int32_t l = label(x, y);
      bool within = false;
      for (const auto& [sx, sy] : sources)
        within = within || (sx - x) * (sx - x) + (sy - y) * (sy - y) <= width * width;
      const uint8_t expected = l == kBackground     ? kPixBackground
                               : (l == 0 && within) ? kPixWhite
                                                    : kPixBlack;
      ASSERT_EQ(at(img, x, y), expected) << x << "," << y;
      band += expected == kPixWhite;
    }
  EXPECT_GT(band, 1000);
}

TEST(Realise, HaloClippedByBackgroundAndOtherPatches) {
  // Back patch 1 is a thin strip (3 px) next to the front: the band cannot spill onto the
  // background or onto patch 2 beyond it.
  PatchGraph g = makeGraph(60, 40, 3, [](int x, int y) -> int32_t {
    if (y < 5 || y >= 35) return kBackground;
    if (x < 20) return 0;
    if (x < 23) return 1;
    if (x < 50) return 2;
    return kBackground;
  });
  g.boundaries.push_back(Boundary{0, 1, 30, 0.5, 0.2});
  g.boundaries.push_back(Boundary{1, 2, 30, 0.5, 0.2});
  LayoutImage img = realiseLayout(g, makeLabels(g, {kBlack, kBlack, kWhite}, {1, 0}), {}, 5.0);
  for (int y = 5; y < 35; ++y) {
    for (int x = 20; x < 23; ++x) EXPECT_EQ(at(img, x, y), kPixWhite);
    for (int x = 23; x < 50; ++x) EXPECT_EQ(at(img, x, y), kPixWhite);  // patch 2 is white anyway
    EXPECT_EQ(at(img, 10, y), kPixBlack);
  }
  EXPECT_EQ(at(img, 21, 4), kPixBackground);
}

// ---------------------------------------------------------------------------------------------
// Feature lines (§6.1).

// One big patch 0 (component 0) at constant depth 5, plus a thin strip patch 1 (component 1).
struct FlatScene {
  PatchGraph graph;
  RenderBuffers buffers;
};

FlatScene flatScene() {
  FlatScene s;
  const int w = 320, h = 240;
  s.graph = makeGraph(w, h, 2, [](int x, int y) -> int32_t {
    if (x < 10 || x >= 310 || y < 10 || y >= 230) return kBackground;
    if (y >= 200 && y < 208) return 1;  // an 8-px strip
    return 0;
  });
  s.graph.patches[0].max_dt_px = 80;
  s.graph.patches[1].max_dt_px = 4;
  s.graph.patches[1].component = 1;
  s.graph.boundaries.push_back(Boundary{1, 0, 300, 0.1, 0.1});
  RenderBuffers& b = s.buffers;
  b.width = w;
  b.height = h;
  const size_t n = static_cast<size_t>(w) * h;
  b.triangle.assign(n, kNoHit);
  b.component.assign(n, kNoHit);
  b.depth.assign(n, std::numeric_limits<float>::infinity());
  b.normal.assign(n, Vec3f{});
  for (size_t i = 0; i < n; ++i) {
    const int32_t l = s.graph.labels[i];
    if (l == kBackground) continue;
    b.triangle[i] = 0;
    b.component[i] = static_cast<uint32_t>(l);
    b.depth[i] = 5.0f;
    ++b.hit_pixels;
  }
  return s;
}

ProjectionInfo flatProjection() {
  return ProjectionInfo{true, 0.002};
}

ProjectedEdge edge(double x0, double y0, double x1, double y1, uint32_t component = 0,
                   double depth = 5.0) {
  return ProjectedEdge{x0, y0, x1, y1, depth, depth, component};
}

TEST(FeatureLines, LongLineInWidePatchIsKeptWithTracedLength) {
  FlatScene s = flatScene();
  auto lines = traceProjectedFeatureLines({edge(40.5, 100.5, 240.5, 100.5)}, flatProjection(),
                                          s.buffers, s.graph, 5.0, {});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].patch, 0u);
  EXPECT_EQ(lines[0].pixels.size(), 201u);
  EXPECT_NEAR(lines[0].length_px, 200.0, 1e-9);
  EXPECT_TRUE(lines[0].kept);
}

TEST(FeatureLines, DiagonalStepsCountAsSqrtTwo) {
  FlatScene s = flatScene();
  auto lines = traceProjectedFeatureLines({edge(50.5, 30.5, 150.5, 130.5)}, flatProjection(),
                                          s.buffers, s.graph, 5.0, {});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].pixels.size(), 101u);
  EXPECT_NEAR(lines[0].length_px, 100.0 * std::sqrt(2.0), 1e-9);
}

TEST(FeatureLines, ShortLineIsDropped) {
  FlatScene s = flatScene();
  // 40 px < W_F * Width = 50.
  auto lines = traceProjectedFeatureLines({edge(40.5, 100.5, 80.5, 100.5)}, flatProjection(),
                                          s.buffers, s.graph, 5.0, {});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_NEAR(lines[0].length_px, 40.0, 1e-9);
  EXPECT_FALSE(lines[0].kept);
  // The same line is salient at a smaller Width.
  lines = traceProjectedFeatureLines({edge(40.5, 100.5, 80.5, 100.5)}, flatProjection(), s.buffers,
                                     s.graph, 3.0, {});
  EXPECT_TRUE(lines[0].kept);
}

TEST(FeatureLines, LongLineInNarrowPatchIsDropped) {
  FlatScene s = flatScene();
  auto lines = traceProjectedFeatureLines({edge(20.5, 203.5, 300.5, 203.5, 1)}, flatProjection(),
                                          s.buffers, s.graph, 5.0, {});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].patch, 1u);
  EXPECT_GT(lines[0].length_px, 250.0);
  EXPECT_FALSE(lines[0].kept) << "D(P_L) = 4 is not above Width = 5";
  lines = traceProjectedFeatureLines({edge(20.5, 203.5, 300.5, 203.5, 1)}, flatProjection(),
                                     s.buffers, s.graph, 3.5, {});
  EXPECT_TRUE(lines[0].kept) << "D(P_L) = 4 > Width = 3.5 and 279 > 35";
}

TEST(FeatureLines, OccludedOrForeignEdgesProduceNoPixels) {
  FlatScene s = flatScene();
  // Behind the surface (depth 6 vs 5; tolerance 3 px * 0.002 * 6 = 0.036).
  EXPECT_TRUE(traceProjectedFeatureLines({edge(40.5, 100.5, 240.5, 100.5, 0, 6.0)},
                                         flatProjection(), s.buffers, s.graph, 5.0, {})
                  .empty());
  // Within the tolerance: visible.
  EXPECT_EQ(traceProjectedFeatureLines({edge(40.5, 100.5, 240.5, 100.5, 0, 5.02)}, flatProjection(),
                                       s.buffers, s.graph, 5.0, {})
                .size(),
            1u);
  // An edge of component 1 over pixels of component 0.
  EXPECT_TRUE(traceProjectedFeatureLines({edge(40.5, 100.5, 240.5, 100.5, 1)}, flatProjection(),
                                         s.buffers, s.graph, 5.0, {})
                  .empty());
  // Off-image and non-finite edges are ignored.
  EXPECT_TRUE(traceProjectedFeatureLines({edge(-500, -10, 900, -10), edge(NAN, 1, 2, 3)},
                                         flatProjection(), s.buffers, s.graph, 5.0, {})
                  .empty());
}

TEST(FeatureLines, DepthIsInterpolatedPerspectiveCorrectly) {
  // Surface tilted in depth: buffer depth along x follows a plane seen in perspective, for which
  // 1/depth is affine in x. A line on that plane must be visible along its whole length.
  FlatScene s = flatScene();
  const double d0 = 4.0, d1 = 6.0, xa = 10, xb = 310;
  for (int y = 0; y < s.buffers.height; ++y)
    for (int x = 0; x < s.buffers.width; ++x) {
      const size_t i = static_cast<size_t>(y) * s.buffers.width + x;
      if (!s.buffers.hit(i)) continue;
      const double t = (x + 0.5 - xa) / (xb - xa);
      s.buffers.depth[i] = static_cast<float>(1.0 / ((1 - t) / d0 + t / d1));
    }
  auto plane = [&](double x) {
    const double t = (x - xa) / (xb - xa);
    return 1.0 / ((1 - t) / d0 + t / d1);
  };
  ProjectedEdge e = edge(xa + 0.5, 100.5, xb - 0.5, 100.5);
  e.depth0 = plane(xa + 0.5);
  e.depth1 = plane(xb - 0.5);
  // Linear interpolation would be off by up to ~0.2 in the middle; allow 0.05 px (0.0005).
  FeatureLineOptions tight;
  tight.depth_tolerance_px = 0.05;
  auto lines = traceProjectedFeatureLines({e}, flatProjection(), s.buffers, s.graph, 5.0, tight);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].pixels.size(), 298u) << "all but the pixel next to each side";
}

TEST(FeatureLines, LinesOnPatchBoundariesAndSilhouetteAreNotFeatureLines) {
  FlatScene s = flatScene();
  // Along the top silhouette (row 10 is the first foreground row) and along the strip boundary
  // (rows 199/200): within one pixel of another label, so dropped (D-realise-1).
  auto lines =
      traceProjectedFeatureLines({edge(20.5, 10.2, 300.5, 10.2), edge(20.5, 199.5, 300.5, 199.5),
                                  edge(20.5, 200.5, 300.5, 200.5, 1)},
                                 flatProjection(), s.buffers, s.graph, 5.0, {});
  EXPECT_TRUE(lines.empty());
  // Two pixels inside the silhouette it is a feature line again.
  lines = traceProjectedFeatureLines({edge(20.5, 12.5, 300.5, 12.5)}, flatProjection(), s.buffers,
                                     s.graph, 5.0, {});
  EXPECT_EQ(lines.size(), 1u);
}

TEST(FeatureLines, JunctionTracesAsOneLineAndGapsSplitLines) {
  FlatScene s = flatScene();
  // A "Y" of three edges meeting at (150.5, 100.5) plus a separate segment.
  auto lines = traceProjectedFeatureLines(
      {edge(150.5, 100.5, 150.5, 30.5), edge(150.5, 100.5, 90.5, 160.5),
       edge(150.5, 100.5, 210.5, 160.5), edge(250.5, 30.5, 250.5, 190.5)},
      flatProjection(), s.buffers, s.graph, 5.0, {});
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NEAR(lines[0].length_px, 70 + 2 * 60 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(lines[1].length_px, 160, 1e-9);
}

// D-quality-4: two 30-px runs of one component with a 3-px break are one 63-px chain for the
// length test (W_F * Width = 50), and a run of another component nearby is not chained to them.
TEST(FeatureLines, ChainsAcrossSmallGapsBeforeTheLengthTest) {
  FlatScene s = flatScene();
  const std::vector<ProjectedEdge> edges = {edge(40.5, 100.5, 70.5, 100.5), edge(73.5, 100.5, 103.5, 100.5)};
  auto paper = traceProjectedFeatureLines(edges, flatProjection(), s.buffers, s.graph, 5.0, {});
  ASSERT_EQ(paper.size(), 2u);
  EXPECT_FALSE(paper[0].kept);
  EXPECT_FALSE(paper[1].kept);
  FeatureLineOptions o;
  o.chain_gap_px = 3;
  auto chained = traceProjectedFeatureLines(edges, flatProjection(), s.buffers, s.graph, 5.0, o);
  ASSERT_EQ(chained.size(), 2u);
  for (const FeatureLine& l : chained) {
    EXPECT_NEAR(l.length_px, 30.0, 1e-9);
    EXPECT_NEAR(l.chain_length_px, 60.0, 1e-9);
    EXPECT_TRUE(l.kept);
  }
  o.chain_gap_px = 2;  // the break is 3 px wide (x = 71, 72 empty, next pixel at 73)
  chained = traceProjectedFeatureLines(edges, flatProjection(), s.buffers, s.graph, 5.0, o);
  EXPECT_FALSE(chained[0].kept);
}

// D-quality-8: with alike_congruent, the k-th longest chain of every member of a congruence class
// passes the length test when the k-th chain of some member does; D(P) > Width stays per patch,
// and components without a twin keep the paper's test.
TEST(FeatureLines, CongruentComponentsKeepLinesAlikeByChainRank) {
  PatchGraph g;
  g.width = 100;
  g.height = 1;
  for (uint32_t c : {0u, 1u, 2u, 3u}) {
    Patch p;
    p.component = c;
    p.max_dt_px = c == 3 ? 4.0 : 20.0;  // component 3: a patch too thin for lines
    g.patches.push_back(p);
  }
  ShapeGraph shapes;
  shapes.component_class = {0, 0, 1, 0};
  shapes.classes = {{0, 1, 3}, {2}};
  auto line = [](uint32_t patch, uint32_t first_pixel, double length) {
    FeatureLine l;
    l.patch = patch;
    l.pixels = {first_pixel};
    l.chain = first_pixel;
    l.length_px = l.chain_length_px = length;
    return l;
  };
  // Need > W_F * Width = 50. Component 0: chains of 60 and 20; 1: 30 and 25; 2 (alone): 30; 3: 60.
  std::vector<FeatureLine> lines = {line(0, 0, 60), line(0, 1, 20), line(1, 2, 30), line(1, 3, 25),
                                    line(2, 4, 30), line(3, 5, 60)};
  FeatureLineOptions o;
  keepFeatureLines(g, 5.0, o, &lines, &shapes);  // alike_congruent off: the paper's test
  EXPECT_TRUE(lines[0].kept);
  EXPECT_FALSE(lines[2].kept);
  o.alike_congruent = true;
  keepFeatureLines(g, 5.0, o, &lines, &shapes);
  EXPECT_TRUE(lines[0].kept);   // rank 0 passes on component 0 ...
  EXPECT_TRUE(lines[2].kept);   // ... so component 1's longest chain is kept too
  EXPECT_FALSE(lines[1].kept);  // rank 1: 20 and 25, no member passes
  EXPECT_FALSE(lines[3].kept);
  EXPECT_FALSE(lines[4].kept);  // no twin: 30 < 50
  EXPECT_FALSE(lines[5].kept);  // passes by length, but D(P) = 4 <= Width
  keepFeatureLines(g, 5.0, o, &lines, nullptr);  // without the classes: the paper's test
  EXPECT_FALSE(lines[2].kept);
}

TEST(Realise, KeptFeatureLineIsWidthWideInOppositeColourInsideItsPatch) {
  FlatScene s = flatScene();
  auto lines =
      traceProjectedFeatureLines({edge(40.5, 100.5, 240.5, 100.5), edge(40.5, 60.5, 70.5, 60.5),
                                  edge(20.5, 203.5, 300.5, 203.5, 1)},
                                 flatProjection(), s.buffers, s.graph, 5.0, {});
  ASSERT_EQ(lines.size(), 3u);
  Labels labels = makeLabels(s.graph, {kWhite, kBlack}, {0});
  LayoutImage img = realiseLayout(s.graph, labels, lines, 5.0);
  dump(img, "feature_lines_w5");
  EXPECT_EQ(img.lines_drawn, 1u);
  for (int x = 45; x < 235; ++x) {
    int band = 0;
    for (int y = 10; y < 200; ++y) band += at(img, x, y) == kPixBlack;
    ASSERT_EQ(band, 5) << "x=" << x;
    EXPECT_EQ(at(img, x, 98), kPixBlack);
    EXPECT_EQ(at(img, x, 102), kPixBlack);
    EXPECT_EQ(at(img, x, 97), kPixWhite);
    EXPECT_EQ(at(img, x, 60), kPixWhite) << "the short line is not drawn";
  }
  // The narrow strip keeps its colour (its line was dropped).
  for (int x = 20; x < 300; ++x) EXPECT_EQ(at(img, x, 203), kPixBlack);
}

TEST(Realise, FeatureLineIsClippedToItsPatch) {
  FlatScene s = flatScene();
  // A line 3 px above the strip: its band (radius 2.5) stays in patch 0.
  auto lines = traceProjectedFeatureLines({edge(40.5, 197.5, 240.5, 197.5)}, flatProjection(),
                                          s.buffers, s.graph, 5.0, {});
  ASSERT_EQ(lines.size(), 1u);
  ASSERT_TRUE(lines[0].kept);
  LayoutImage img = realiseLayout(s.graph, makeLabels(s.graph, {kBlack, kBlack}, {0}), lines, 5.0);
  for (int x = 45; x < 235; ++x) {
    EXPECT_EQ(at(img, x, 195), kPixWhite);
    EXPECT_EQ(at(img, x, 199), kPixWhite);
    EXPECT_EQ(at(img, x, 200), kPixBlack) << "strip untouched";
  }
}

// D-quality-2: the closed outline turns white pixels within outline_px of the background black and
// leaves everything farther in alone; 0 is the paper's realisation.
// D-quality-10: two congruent squares (components 0 and 1, 400 px each); square 0 lies behind an
// occluder (component 2, 600 px; with `twin`, a congruent unoccluded copy, component 3). A halo of
// 6 px into square 0 takes 30% of it while square 1 keeps all.
PatchGraph congruentBehindOccluder(bool twin) {
  PatchGraph g = makeGraph(130, 40, twin ? 4 : 3, [&](int x, int y) -> int32_t {
    if (y >= 10 && y < 30 && x >= 10 && x < 30) return 0;
    if (y >= 10 && y < 30 && x >= 60 && x < 80) return 1;
    if (y >= 5 && y < 35 && x >= 30 && x < 50) return 2;
    if (twin && y >= 5 && y < 35 && x >= 100 && x < 120) return 3;
    return kBackground;
  });
  for (uint32_t p = 0; p < g.patches.size(); ++p) g.patches[p].component = p;
  g.boundaries.push_back(Boundary{2, 0, 20, 0.25, 0.5});
  return g;
}

ShapeGraph twoClasses(bool twin) {
  ShapeGraph s;
  s.component_class = twin ? std::vector<uint32_t>{0, 0, 1, 1} : std::vector<uint32_t>{0, 0, 1};
  s.classes = twin ? std::vector<std::vector<uint32_t>>{{0, 1}, {2, 3}}
                   : std::vector<std::vector<uint32_t>>{{0, 1}, {2}};
  return s;
}

TEST(Realise, CongruentMembersHaloMovesToTheOccluderWhenItWouldSetThemApart) {
  const PatchGraph g = congruentBehindOccluder(false);
  Labels l = makeLabels(g, {kBlack, kBlack, kBlack}, {1});
  sideCongruentHalos(g, twoClasses(false), 6.0, 0.2, &l);
  ASSERT_EQ(l.halo_side, std::vector<uint8_t>{1});
  const LayoutImage img = realiseLayout(g, l, {}, 6.0);
  dump(img, "halo_congruent_front");
  EXPECT_EQ(img.halos_drawn, 1u);
  for (int y = 10; y < 30; ++y)
    for (int x = 10; x < 30; ++x) ASSERT_EQ(at(img, x, y), kPixBlack) << x << "," << y;
  for (int y = 12; y < 28; ++y) {  // the band runs along the occluder's side of the boundary
    for (int x = 30; x < 36; ++x) EXPECT_EQ(at(img, x, y), kPixWhite) << x << "," << y;
    EXPECT_EQ(at(img, 36, y), kPixBlack);
  }
  // A looser tolerance leaves the halo where §6.2 puts it: in the occluded square.
  Labels loose = makeLabels(g, {kBlack, kBlack, kBlack}, {1});
  sideCongruentHalos(g, twoClasses(false), 6.0, 0.35, &loose);
  EXPECT_EQ(loose.halo_side, std::vector<uint8_t>{0});
  const LayoutImage paper = realiseLayout(g, loose, {}, 6.0);
  for (int y = 10; y < 30; ++y) {
    EXPECT_EQ(at(paper, 24, y), kPixWhite);
    EXPECT_EQ(at(paper, 23, y), kPixBlack);
    EXPECT_EQ(at(paper, 30, y), kPixBlack);
  }
}

TEST(Realise, CongruentHaloStaysWhenMovingItWouldSetTheOccludersClassApart) {
  // A 9-px halo takes 45% of square 0; in the occluder it would take 258 of 600 px (43%), which
  // its unoccluded twin (component 3) does not lose: refused.
  const PatchGraph g = congruentBehindOccluder(true);
  Labels l = makeLabels(g, {kBlack, kBlack, kBlack, kBlack}, {1});
  sideCongruentHalos(g, twoClasses(true), 9.0, 0.2, &l);
  EXPECT_EQ(l.halo_side, std::vector<uint8_t>{0});
  // Without the twin the same halo moves.
  const PatchGraph single = congruentBehindOccluder(false);
  Labels m = makeLabels(single, {kBlack, kBlack, kBlack}, {1});
  sideCongruentHalos(single, twoClasses(false), 9.0, 0.2, &m);
  EXPECT_EQ(m.halo_side, std::vector<uint8_t>{1});
}

TEST(Realise, OutlineClosesTheSilhouetteOfWhitePatches) {
  PatchGraph g = sideBySide();
  const Labels labels = makeLabels(g, {kWhite, kBlack}, {0});
  const LayoutImage paper = realiseLayout(g, labels, {}, RealiseOptions{.width_px = 5.0, .outline_px = 0});
  const LayoutImage plain = realiseLayout(g, labels, {}, 5.0);
  EXPECT_EQ(paper.pixels, plain.pixels);
  const LayoutImage img = realiseLayout(g, labels, {}, RealiseOptions{.width_px = 5.0, .outline_px = 3.0});
  for (int x = 10; x < 100; ++x) {
    EXPECT_EQ(at(img, x, 10), kPixBlack) << x;   // distance 1 to the background row above
    EXPECT_EQ(at(img, x, 12), kPixBlack) << x;   // distance 3
  }
  EXPECT_EQ(at(img, 10, 50), kPixBlack);
  EXPECT_EQ(at(img, 13, 50), kPixWhite);  // distance 4
  EXPECT_EQ(at(img, 50, 50), kPixWhite);
  EXPECT_EQ(at(img, 150, 50), kPixBlack);
  EXPECT_EQ(at(img, 0, 0), kPixBackground);
}

// A white halo that reaches the silhouette does not open it.
TEST(Realise, OutlineStopsAHaloAtTheSilhouette) {
  PatchGraph g = sideBySide();
  const Labels labels = makeLabels(g, {kBlack, kBlack}, {1});
  const LayoutImage img = realiseLayout(g, labels, {}, RealiseOptions{.width_px = 5.0, .outline_px = 2.0});
  EXPECT_EQ(at(img, 102, 10), kPixBlack);  // halo column, on the silhouette row
  EXPECT_EQ(at(img, 102, 11), kPixBlack);
  EXPECT_EQ(at(img, 102, 12), kPixWhite);  // halo below the outline
  EXPECT_EQ(at(img, 102, 50), kPixWhite);
}

}  // namespace
}  // namespace bwthumb::engine
