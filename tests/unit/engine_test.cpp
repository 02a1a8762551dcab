// SPDX-License-Identifier: GPL-3.0-or-later
// The whole pipeline on analytic scenes with exact expected layouts (paper §3, §6).
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "bwthumb/engine.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace bwthumb::engine {
namespace {

using test::SceneDesc;

// A large flat "wall" and a small box in front of it, seen frontally (orthographic).
SceneDesc boxBeforeWall(double gap) {
  SceneDesc s;
  s.meshes.push_back(test::splitBoxMesh("wall", {-1, -1, -1}, {1, 1, -0.8}));
  s.meshes.push_back(test::splitBoxMesh("box", {-0.35, -0.35, -0.8 + gap}, {0.35, 0.35, -0.6 + gap}));
  s.nodes.push_back({"wall", 0, Mat4::identity()});
  s.nodes.push_back({"box", 1, Mat4::identity()});
  return s;
}

struct PipelineRun {
  Analysis analysis;
  Output output;
};

PipelineRun render(const SceneDesc& scene, double width_px, ViewParams view, std::map<uint32_t, Color> fixed = {},
           uint32_t resolution = 800) {
  auto file = test::writeGltf(scene, {});
  AnalysisOptions ao;
  ao.view = view;
  ao.internal_long_side = resolution;
  auto a = Engine::analyse(file.input(), ao, Limits{}, Deadline::never());
  EXPECT_TRUE(a.ok()) << (a.ok() ? "" : a.error().internal_message);
  OutputRequest r;
  r.format = Format::kPng;
  r.width = r.height = 128;
  r.width_px = width_px;
  r.fixed = std::move(fixed);
  auto o = Engine::renderOutput(*a, r, Limits{}, Deadline::never());
  EXPECT_TRUE(o.ok());
  return {std::move(a).value(), std::move(o).value()};
}

ViewParams frontal() {
  ViewParams v;
  v.azimuth_deg = 0;
  v.elevation_deg = 0;
  v.projection = Projection::kOrthographic;
  return v;
}

// Patch index of the component with glTF mesh `mesh` (the largest such patch).
int patchOfMesh(const PipelineRun& r, int mesh) {
  int best = -1;
  for (size_t i = 0; i < r.analysis.graph.patches.size(); ++i) {
    const auto& p = r.analysis.graph.patches[i];
    if (r.analysis.model().components[p.component].mesh != mesh) continue;
    if (best < 0 || p.pixels > r.analysis.graph.patches[best].pixels) best = static_cast<int>(i);
  }
  return best;
}

int boundaryBetween(const PipelineRun& r, int a, int b) {
  for (size_t i = 0; i < r.analysis.graph.boundaries.size(); ++i) {
    const auto& bd = r.analysis.graph.boundaries[i];
    if ((static_cast<int>(bd.front) == a && static_cast<int>(bd.back) == b) ||
        (static_cast<int>(bd.front) == b && static_cast<int>(bd.back) == a))
      return static_cast<int>(i);
  }
  return -1;
}

TEST(Engine, BoxInFrontOfWallGetsHaloOnTheWall) {
  PipelineRun r = render(boxBeforeWall(0.9), 5.0, frontal());
  const int wall = patchOfMesh(r, 0), box = patchOfMesh(r, 1);
  ASSERT_GE(wall, 0);
  ASSERT_GE(box, 0);
  const int b = boundaryBetween(r, wall, box);
  ASSERT_GE(b, 0);
  const auto& bd = r.analysis.graph.boundaries[b];
  EXPECT_EQ(static_cast<int>(bd.front), box);  // the box occludes the wall
  EXPECT_GT(bd.depth_diff, 0.5);
  EXPECT_EQ(r.output.labels.color[wall], kBlack);
  EXPECT_EQ(r.output.labels.color[box], kBlack);
  EXPECT_EQ(r.output.labels.halo[b], 1);
  EXPECT_EQ(r.output.halos_drawn, 1u);
}

TEST(Engine, EnclosedPatchCloseInDepthGetsContrast) {
  // The box sits on the wall's face: enclosed and close in depth -> the "hollow" treatment.
  PipelineRun r = render(boxBeforeWall(0.0), 5.0, frontal());
  const int wall = patchOfMesh(r, 0), box = patchOfMesh(r, 1);
  ASSERT_GE(boundaryBetween(r, wall, box), 0);
  const auto& inc = r.analysis.graph.inclusions;
  EXPECT_NE(std::find(inc.begin(), inc.end(), std::array<uint32_t, 2>{static_cast<uint32_t>(wall),
                                                                        static_cast<uint32_t>(box)}),
            inc.end());
  EXPECT_EQ(r.output.labels.color[wall], kBlack);
  EXPECT_EQ(r.output.labels.color[box], kWhite);
  EXPECT_EQ(r.output.halos_drawn, 0u);
}

TEST(Engine, HaloDisappearsWhenWidthExceedsPatchWidth) {
  // Same scene; Width beyond D(P) of the box (~120 px at 800) switches the halo off (Eq. 7).
  PipelineRun big = render(boxBeforeWall(0.9), 5.0, frontal());
  PipelineRun small = render(boxBeforeWall(0.9), 200.0, frontal());
  EXPECT_EQ(big.output.halos_drawn, 1u);
  EXPECT_EQ(small.output.halos_drawn, 0u);
  const int box = patchOfMesh(small, 1);
  EXPECT_LT(small.analysis.graph.patches[box].max_dt_px, 200.0);
}

TEST(Engine, FixedComponentKeepsItsColour) {
  PipelineRun free_run = render(boxBeforeWall(0.9), 5.0, frontal());
  const int box = patchOfMesh(free_run, 1);
  const uint32_t comp = free_run.analysis.graph.patches[box].component;
  PipelineRun fixed = render(boxBeforeWall(0.9), 5.0, frontal(), {{comp, kWhite}});
  EXPECT_EQ(free_run.output.labels.color[box], kBlack);
  EXPECT_EQ(fixed.output.labels.color[patchOfMesh(fixed, 1)], kWhite);
}

TEST(Engine, TableLegsShareOneColourAndBackgroundPatchesAreBlack) {
  for (double width : {5.0, 15.0, 35.0}) {
    PipelineRun r = render(test::table(), width, ViewParams{});
    const auto& g = r.analysis.graph;
    int legs = 0;
    std::set<uint8_t> leg_colours;
    for (size_t i = 0; i < g.patches.size(); ++i) {
      const auto& p = g.patches[i];
      if (r.analysis.model().components[p.component].mesh == 1) {
        ++legs;
        leg_colours.insert(r.output.labels.color[i]);
      }
      if (p.background_px > 0) {
        EXPECT_EQ(r.output.labels.color[i], kBlack) << "patch " << i << " width " << width;
      }
    }
    EXPECT_GE(legs, 4);
    EXPECT_EQ(leg_colours.size(), 1u) << "width " << width;
    // The four legs are one congruence class.
    std::set<uint32_t> classes;
    for (const auto& c : r.analysis.model().components)
      if (c.mesh == 1) classes.insert(r.analysis.shapes().component_class[&c - &r.analysis.model().components[0]]);
    EXPECT_EQ(classes.size(), 1u);
  }
}

TEST(Engine, ScaleChangesTheLayoutNotOnlyThePixels) {
  // s = 1 (Width 5 at 1600) and s = 0 (Width 35) must differ in labels or halos on a scene with
  // halos at the large scale (§6.3).
  SceneDesc s = boxBeforeWall(0.9);
  s.meshes.push_back(test::splitBoxMesh("tiny", {0.5, 0.5, -0.7}, {0.54, 0.54, -0.6}));
  s.nodes.push_back({"tiny", 2, Mat4::identity()});
  PipelineRun large = render(s, widthForScale(1.0, 5.0, 800), frontal());
  PipelineRun small = render(s, widthForScale(0.0, 5.0, 800), frontal());
  EXPECT_NE(std::make_pair(large.output.labels.color, large.output.labels.halo),
            std::make_pair(small.output.labels.color, small.output.labels.halo));
}

TEST(Engine, SeveralOutputsShareOneLabelling) {
  auto file = test::writeGltf(test::table(), {});
  auto a = Engine::analyse(file.input(), AnalysisOptions{}, Limits{}, Deadline::never());
  ASSERT_TRUE(a.ok());
  std::vector<OutputRequest> reqs;
  for (Format f : {Format::kPng, Format::kGray, Format::kSvg}) {
    OutputRequest r;
    r.format = f;
    r.width = r.height = 200;
    r.width_px = widthForSize(200, 1600, 5);
    reqs.push_back(r);
  }
  auto outs = Engine::renderAll(*a, reqs, Limits{}, Deadline::never());
  ASSERT_TRUE(outs.ok());
  ASSERT_EQ(outs->size(), 3u);
  EXPECT_EQ((*outs)[0].labels.color, (*outs)[2].labels.color);
  // Only the first output of a group carries the optimise/realise timings.
  auto has = [](const Output& o, const char* name) {
    return std::any_of(o.timings.begin(), o.timings.end(), [&](const StageTime& t) { return t.name == name; });
  };
  EXPECT_TRUE(has((*outs)[0], "optimise"));
  EXPECT_FALSE(has((*outs)[1], "optimise"));
  cv::Mat png = cv::imdecode((*outs)[0].bytes, cv::IMREAD_UNCHANGED);
  EXPECT_EQ(png.cols, 200);
}

TEST(Engine, DeadlineInThePastIsReported) {
  auto file = test::writeGltf(test::table(), {});
  auto a = Engine::analyse(file.input(), AnalysisOptions{}, Limits{}, Deadline::after(std::chrono::milliseconds(-1)));
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.error().code, ErrorCode::kDeadlineExceeded);
}

// With more than one thread, congruence and sharp edges run beside render and patches
// (engine.cpp); the analysis must be the same as on one thread. 48 wheels (~4.7k triangles) are
// above the size at which the helper thread is used, with congruent parts and sharp edges.
TEST(Engine, SideBySideStagesGiveTheSameAnalysis) {
  auto file = test::writeGltf(test::wheels(48), {});
  auto run = [&](unsigned threads) {
    AnalysisOptions ao;
    ao.internal_long_side = 400;
    ao.render.threads = threads;
    ao.patches.threads = threads;
    auto a = Engine::analyse(file.input(), ao, Limits{}, Deadline::never());
    EXPECT_TRUE(a.ok()) << (a.ok() ? "" : a.error().internal_message);
    return std::move(a).value();
  };
  const Analysis one = run(1), two = run(2);
  ASSERT_GE(one.model().triangles.size(), 4096u);
  EXPECT_GE(one.shapes().classes.size(), 1u);
  EXPECT_FALSE(one.sharpEdges().empty());
  EXPECT_EQ(two.shapes().component_class, one.shapes().component_class);
  EXPECT_EQ(two.shapes().classes, one.shapes().classes);
  EXPECT_EQ(two.shapes().edges, one.shapes().edges);
  ASSERT_EQ(two.sharpEdges().size(), one.sharpEdges().size());
  for (size_t i = 0; i < one.sharpEdges().size(); ++i) {
    EXPECT_EQ(two.sharpEdges()[i].v0, one.sharpEdges()[i].v0);
    EXPECT_EQ(two.sharpEdges()[i].v1, one.sharpEdges()[i].v1);
  }
  EXPECT_EQ(two.graph.labels, one.graph.labels);
  EXPECT_EQ(two.graph.boundaries.size(), one.graph.boundaries.size());
  for (const Analysis* a : {&one, &two}) {  // every stage reported once
    for (const char* name : {"load", "weld", "congruence", "sharp_edges", "render", "patches"})
      EXPECT_EQ(std::count_if(a->timings.begin(), a->timings.end(), [&](const StageTime& t) { return t.name == name; }), 1)
          << name;
  }
}


}  // namespace
}  // namespace bwthumb::engine
