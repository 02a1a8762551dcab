// SPDX-License-Identifier: GPL-3.0-or-later
// Feature lines (§6.1) and realisation (§6.2) on real renders of the synthetic scenes: model ->
// camera -> Embree buffers -> patch graph -> sharp edges -> labels -> layout.
#include <gtest/gtest.h>

#include <iostream>
#include <opencv2/imgcodecs.hpp>

#include "bwthumb/styles/bw/encode.h"
#include "bwthumb/styles/bw/layout.h"
#include "bwthumb/styles/bw/patches.h"
#include "bwthumb/styles/bw/realise.h"
#include "bwthumb/core/render.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"
#include "scenes.h"
#include "test_paths.h"

namespace bwthumb::engine {
namespace {

struct Pipeline {
  Model model;
  Camera camera;
  RenderBuffers buffers;
  PatchGraph graph;
  std::vector<SharpEdge> edges;
  Labels labels;
  std::vector<FeatureLine> lines;
  LayoutImage image;
};

Pipeline run(const test::SceneDesc& scene, int side, double width_px, const std::string& name) {
  Pipeline p;
  auto model = buildModel(test::toSoup(scene), {});
  EXPECT_TRUE(model.ok());
  p.model = std::move(model).value();
  auto camera = makeCamera(ViewParams{}, p.model, side, side);
  EXPECT_TRUE(camera.ok());
  p.camera = *camera;
  auto buffers = renderBuffers(p.model, p.camera, {}, Deadline::never());
  EXPECT_TRUE(buffers.ok());
  p.buffers = std::move(buffers).value();
  auto graph = buildPatchGraph(p.model, p.buffers, {}, Deadline::never());
  EXPECT_TRUE(graph.ok());
  p.graph = std::move(graph).value();
  p.edges = findSharpEdges(p.model, {});
  const ShapeGraph shapes = findCongruentComponents(p.model, {}, Deadline::never());
  EXPECT_TRUE(shapes.complete);
  LayoutOptions lo;
  lo.width_px = width_px;
  p.labels = optimizeLayout(p.graph, shapes, lo);
  p.lines = traceFeatureLines(p.model, p.camera, p.buffers, p.graph, p.edges, width_px, {});
  p.image = realiseLayout(p.graph, p.labels, p.lines, width_px);
  cv::Mat m(p.image.height, p.image.width, CV_8U);
  for (size_t i = 0; i < p.image.pixels.size(); ++i)
    m.data[i] = p.image.pixels[i] == kPixBlack ? 0 : (p.image.pixels[i] == kPixWhite ? 255 : 200);
  cv::imwrite((test::outputDir("realise") / (name + ".png")).string(), m);
  return p;
}

TEST(FeatureLinesPipeline, ThreadCountAndWidthReuseDoNotChangeTheLines) {
  // 500 boxes: 6,000 sharp edges, so 2 and 3 threads cut them into 2 and 3 chunks.
  test::SceneDesc scene;
  scene.meshes.push_back(test::boxMesh("box", {-0.4, -0.3, -0.2}, {0.4, 0.3, 0.2}));
  for (int i = 0; i < 500; ++i)
    scene.nodes.push_back({"b" + std::to_string(i), 0,
                           test::translation({(i % 25) * 1.1, (i / 25) * 0.9, (i % 7) * 0.3})});
  const Pipeline p = run(scene, 640, 5.0, "pipeline_500_boxes");
  ASSERT_GE(p.edges.size(), 4096u);
  std::vector<FeatureLine> reference;
  for (unsigned threads : {1u, 2u, 3u}) {
    FeatureLineOptions o;
    o.threads = threads;
    auto lines = traceFeatureLines(p.model, p.camera, p.buffers, p.graph, p.edges, 1.0, o);
    ASSERT_FALSE(lines.empty());
    if (threads == 1) reference = lines;
    ASSERT_EQ(lines.size(), reference.size()) << threads;
    for (size_t k = 0; k < lines.size(); ++k) {
      EXPECT_EQ(lines[k].pixels, reference[k].pixels) << threads;
      EXPECT_EQ(lines[k].patch, reference[k].patch);
      EXPECT_EQ(lines[k].kept, reference[k].kept);
    }
  }
  // Lines traced at one Width and re-kept at another equal lines traced at that Width.
  auto at5 = traceFeatureLines(p.model, p.camera, p.buffers, p.graph, p.edges, 5.0, {});
  std::vector<FeatureLine> reused = reference;
  keepFeatureLines(p.graph, 5.0, {}, &reused);
  ASSERT_EQ(reused.size(), at5.size());
  size_t changed = 0;
  for (size_t k = 0; k < reused.size(); ++k) {
    EXPECT_EQ(reused[k].kept, at5[k].kept);
    changed += reused[k].kept != reference[k].kept;
  }
  EXPECT_GT(changed, 0u) << "Width 5 keeps fewer lines than Width 1";
}

TEST(FeatureLinesPipeline, CubeShowsItsThreeInnerEdgesAsOneLine) {
  const Pipeline p = run(test::unitCube(), 400, 5.0, "pipeline_cube_w5");
  ASSERT_EQ(p.graph.patches.size(), 1u) << "one component, welded: one patch";
  // The three visible inner edges meet at the front corner: one traced line; the silhouette
  // edges lie on the background boundary and are not feature lines.
  size_t kept = 0;
  for (const auto& l : p.lines) kept += l.kept;
  ASSERT_EQ(kept, 1u);
  EXPECT_EQ(p.image.lines_drawn, 1u);
  double longest = 0;
  for (const auto& l : p.lines) longest = std::max(longest, l.length_px);
  EXPECT_GT(longest, 200.0);
  // The line pixels all lie inside the silhouette, at least 2 px from the background.
  for (const auto& l : p.lines)
    for (uint32_t i : l.pixels) {
      const int x = static_cast<int>(i % 400), y = static_cast<int>(i / 400);
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          ASSERT_NE(p.graph.labels[static_cast<size_t>(y + dy) * 400 + x + dx], kBackground);
    }
}

TEST(FeatureLinesPipeline, BoxWithFacesStoredTwiceShowsItsInnerEdgesOnlyWhenAsked) {
  // D-sharp-2: BoxAnimated's outer box is non-manifold (duplicated faces). The paper's path
  // (FeatureLineOptions::non_manifold_edges false) traces only manifold edges, so no line; the
  // size policy's option traces the flagged edges: the cube's three inner edges as one line.
  test::SceneDesc scene = test::unitCube();
  auto& tris = scene.meshes[0].triangles;
  const size_t n = tris.size();
  for (size_t t = 0; t < n; ++t) tris.push_back({tris[t][0], tris[t][2], tris[t][1]});
  const Pipeline p = run(scene, 400, 5.0, "pipeline_cube_twice_w5");
  ASSERT_EQ(p.edges.size(), 12u);
  EXPECT_TRUE(p.lines.empty());
  FeatureLineOptions o;
  o.non_manifold_edges = true;
  const auto lines = traceFeatureLines(p.model, p.camera, p.buffers, p.graph, p.edges, 5.0, o);
  size_t kept = 0;
  double longest = 0;
  for (const auto& l : lines) {
    kept += l.kept;
    longest = std::max(longest, l.length_px);
  }
  EXPECT_EQ(kept, 1u);
  EXPECT_GT(longest, 200.0);
}

TEST(FeatureLinesPipeline, HiddenEdgesAreNotTraced) {
  const Pipeline p = run(test::unitCube(), 400, 5.0, "pipeline_cube_hidden");
  // The cube has 12 sharp edges; from a three-quarter view 3 are hidden, 6 on the silhouette,
  // 3 inner. Total traced pixels are about the projected length of the 3 inner edges.
  size_t pixels = 0;
  for (const auto& l : p.lines) pixels += l.pixels.size();
  double inner = 0;
  // Inner edges: those whose midpoint is not near the background.
  for (const SharpEdge& e : p.edges) {
    const Vec3 a = p.model.vertices[e.v0].toDouble(), b = p.model.vertices[e.v1].toDouble();
    double ax, ay, bx, by;
    ASSERT_TRUE(p.camera.project(a, &ax, &ay) && p.camera.project(b, &bx, &by));
    const Vec3 mid = (a + b) * 0.5;
    double mx, my;
    ASSERT_TRUE(p.camera.project(mid, &mx, &my));
    // Visible and interior: the depth at the midpoint pixel matches.
    const size_t i = static_cast<size_t>(my) * 400 + static_cast<size_t>(mx);
    if (!p.buffers.hit(i) || std::abs(p.buffers.depth[i] - p.camera.depth(mid)) > 0.05) continue;
    bool near_bg = false;
    for (int d = -3; d <= 3; ++d)
      for (int k = -3; k <= 3; ++k)
        near_bg =
            near_bg ||
            p.graph.labels[(static_cast<size_t>(my) + d) * 400 + static_cast<size_t>(mx) + k] ==
                kBackground;
    if (!near_bg) inner += std::max(std::abs(ax - bx), std::abs(ay - by));
  }
  EXPECT_GT(inner, 150.0);
  EXPECT_NEAR(static_cast<double>(pixels), inner, 0.15 * inner);
}

TEST(RealisePipeline, TableAndBoxOnBoxRealiseAndEncode) {
  for (const auto& [scene, name] : {std::pair{test::table(), "pipeline_table_w5"},
                                    std::pair{test::boxOnBox(), "pipeline_box_on_box_w5"},
                                    std::pair{test::wheels(4), "pipeline_wheels_w5"}}) {
    const Pipeline p = run(scene, 600, 5.0, name);
    uint64_t fg = 0;
    for (size_t i = 0; i < p.image.pixels.size(); ++i) {
      ASSERT_EQ(p.image.pixels[i] == kPixBackground, p.graph.labels[i] == kBackground);
      fg += p.image.pixels[i] != kPixBackground;
    }
    EXPECT_EQ(fg, p.graph.foreground_px);
    uint32_t halos = 0;
    for (uint8_t h : p.labels.halo) halos += h;
    EXPECT_LE(p.image.halos_drawn, halos);
    for (int side : {64, 256, 1024}) {
      EncodeOptions o;
      o.width = o.height = side;
      auto png = encodePng(p.image, o);
      auto gray = encodeGray(p.image, o);
      SvgStats stats;
      auto svg = encodeSvg(p.image, o, &stats);
      ASSERT_TRUE(png.ok() && gray.ok() && svg.ok());
      std::cout << "[ sizes    ] " << name << " " << side << "px: png " << png->size() << " B, gray "
                << gray->size() << " B, svg " << svg->size() << " B (" << stats.anchors
                << " anchors)\n";
      if (side == 256) {
        test::writeFileBytes(test::outputDir("realise") / (std::string(name) + ".svg"),
                             std::vector<uint8_t>(svg->begin(), svg->end()));
      }
    }
  }
}

}  // namespace
}  // namespace bwthumb::engine
