// SPDX-License-Identifier: GPL-3.0-or-later
// The exoskeleton drawing (issue #16 items 5-6): visibility, formats, the size policy, and every
// corpus model in every format.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "bwthumb/api/exo_json.h"
#include "bwthumb/api/job_runner.h"
#include "bwthumb/api/model_files.h"
#include "bwthumb/api/params.h"
#include "synthetic_gltf.h"
#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/camera.h"
#include "bwthumb/core/render.h"
#include "bwthumb/styles/exo/draw.h"
#include "scenes.h"
#include "test_env.h"
#include "test_paths.h"

namespace bwthumb::engine::exo {
namespace {

struct Built {
  Model model;
  RayScene scene;
  Network network;
};

Built build(const test::SceneDesc& desc, const NetworkOptions& options = {}) {
  Built b;
  auto model = buildModel(test::toSoup(desc), {});
  EXPECT_TRUE(model.ok());
  b.model = std::move(model).value();
  auto scene = RayScene::build(b.model, {}, Deadline::never());
  EXPECT_TRUE(scene.ok());
  b.scene = *scene;
  auto net = buildNetwork(b.model, ShapeGraph{}, {}, b.scene, options, Deadline::never());
  EXPECT_TRUE(net.ok());
  b.network = std::move(net).value();
  return b;
}

Camera frontCamera(const Model& model, int size) {
  ViewParams view;
  view.azimuth_deg = 0;
  view.elevation_deg = 0;
  auto camera = makeCamera(view, model, size, size);
  EXPECT_TRUE(camera.ok());
  return *camera;
}

TEST(ExoDraw, ACurveBehindABoxIsHidden) {
  // A small box behind a big one, seen from the front (+Z): the small box's edges are hidden.
  test::SceneDesc desc;
  desc.meshes.push_back(test::boxMesh("big", {-1, -1, 0}, {1, 1, 1}));
  desc.meshes.push_back(test::boxMesh("small", {-0.3, -0.3, -1}, {0.3, 0.3, -0.5}));
  desc.nodes.push_back({"big", 0, Mat4::identity()});
  desc.nodes.push_back({"small", 1, Mat4::identity()});
  const Built b = build(desc);
  const Camera camera = frontCamera(b.model, 256);
  DrawOptions options;
  options.max_curves = 1000;
  options.hidden = Hidden::kDashed;
  auto drawing = drawNetwork(b.network, b.model, b.scene, camera, options, Deadline::never());
  ASSERT_TRUE(drawing.ok());
  size_t small_curves = 0, big_front = 0;
  for (const DrawnCurve& c : drawing->curves) {
    const Curve& curve = b.network.curves[c.curve];
    const uint32_t comp = b.model.triangle_component[0] == curve.component ? 0 : 1;
    (void)comp;
    const Vec3 p = b.model.vertices[curve.vertices[curve.vertices.size() / 2]].toDouble();
    if (p.z < 0) {  // a curve of the small box
      ++small_curves;
      EXPECT_EQ(c.visible_share, 0.0) << "curve " << c.curve;
      for (const auto& piece : c.pieces) EXPECT_FALSE(piece.visible);
    } else if (p.z > 0.99 * b.model.vertices[curve.vertices[0]].z && curve.vertices.size() > 1 &&
               std::abs(b.model.vertices[curve.vertices[0]].z - p.z) < 1e-6 && p.z > 0.0) {
      // an edge of the big box's front face (constant z = front)
      if (c.visible_share > 0.9) ++big_front;
    }
  }
  EXPECT_EQ(small_curves, 12u);
  EXPECT_GE(big_front, 4u);
  // Omitted by default: no hidden piece is drawn.
  options.hidden = Hidden::kOmit;
  auto omitted = drawNetwork(b.network, b.model, b.scene, camera, options, Deadline::never());
  ASSERT_TRUE(omitted.ok());
  for (const DrawnCurve& c : omitted->curves)
    for (const auto& piece : c.pieces) EXPECT_TRUE(piece.visible);
}

TEST(ExoDraw, TheBudgetIsSharedBetweenParts) {
  // A big box beside a small one, a budget of 9 curves (the big box shows 9 edges): the plain
  // ranking gives them all to the big box; diminishing returns per part (D-exo-9) leave room for
  // the small one.
  test::SceneDesc desc;
  desc.meshes.push_back(test::boxMesh("big", {-1, -1, -1}, {1, 1, 1}));
  desc.meshes.push_back(test::boxMesh("small", {1.5, -1, -1}, {2.1, -0.4, -0.4}));
  desc.nodes.push_back({"big", 0, Mat4::identity()});
  desc.nodes.push_back({"small", 1, Mat4::identity()});
  const Built b = build(desc);
  const Camera camera = *makeCamera(ViewParams{}, b.model, 256, 256);
  auto onSmall = [&](const Drawing& d) {
    size_t n = 0;
    for (const DrawnCurve& c : d.curves)
      n += b.model.vertices[b.network.curves[c.curve].vertices[0]].x > 0.45;
    return n;
  };
  DrawOptions options;
  options.max_curves = 9;
  options.part_decay = 1;
  auto plain = drawNetwork(b.network, b.model, b.scene, camera, options, Deadline::never());
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->curves.size(), 9u);
  EXPECT_EQ(onSmall(*plain), 0u);
  options.part_decay = DrawOptions{}.part_decay;
  auto shared = drawNetwork(b.network, b.model, b.scene, camera, options, Deadline::never());
  ASSERT_TRUE(shared.ok());
  EXPECT_EQ(shared->curves.size(), 9u);
  EXPECT_GE(onSmall(*shared), 2u);
}

TEST(ExoDraw, FormatsAndSizePolicy) {
  const Built b = build(test::table());
  for (int size : {64, 256}) {
    const Camera camera = *makeCamera(ViewParams{}, b.model, size, size);
    for (Format f : {Format::kPng, Format::kGray, Format::kSvg, Format::kJson}) {
      DrawOptions options;
      options.format = f;
      auto d = drawNetwork(b.network, b.model, b.scene, camera, options, Deadline::never());
      ASSERT_TRUE(d.ok());
      EXPECT_FALSE(d->curves.empty());
      EXPECT_FALSE(d->silhouette.empty());
      EXPECT_LE(d->curves.size(), static_cast<size_t>(std::max(12, size / 3)));
      if (f == Format::kJson) {
        EXPECT_TRUE(d->bytes.empty());
      } else if (f == Format::kSvg) {
        const std::string svg(d->bytes.begin(), d->bytes.end());
        EXPECT_NE(svg.find("<g id=\"perceptual\""), std::string::npos);
        EXPECT_NE(svg.find("<g id=\"silhouette\""), std::string::npos);
        // One <path> per drawn curve (visible pieces) plus one per silhouette outline.
        size_t paths = 0;
        for (size_t at = svg.find("<path"); at != std::string::npos; at = svg.find("<path", at + 1)) ++paths;
        EXPECT_EQ(paths, d->curves.size() + d->silhouette.size());
      } else {
        const cv::Mat img = cv::imdecode(d->bytes, cv::IMREAD_UNCHANGED);
        ASSERT_FALSE(img.empty());
        EXPECT_EQ(img.cols, size);
        EXPECT_EQ(img.type(), CV_8UC1);
        double lo, hi;
        cv::minMaxLoc(img, &lo, &hi);
        EXPECT_LT(lo, 64);    // dark lines
        EXPECT_EQ(hi, 255);   // white paper
        // Anti-aliased: intermediate grey values exist.
        int mid = 0;
        for (int y = 0; y < img.rows; ++y)
          for (int x = 0; x < img.cols; ++x) mid += img.at<uint8_t>(y, x) > 40 && img.at<uint8_t>(y, x) < 215;
        EXPECT_GT(mid, 0);
      }
    }
  }
  // The line widths grow with the size; the 64 px drawing keeps fewer curves than the 1024 px one.
  auto small = drawNetwork(b.network, b.model, b.scene, *makeCamera(ViewParams{}, b.model, 64, 64), {}, Deadline::never());
  auto large = drawNetwork(b.network, b.model, b.scene, *makeCamera(ViewParams{}, b.model, 1024, 1024), {}, Deadline::never());
  ASSERT_TRUE(small.ok() && large.ok());
  EXPECT_LT(small->silhouette_width_px, large->silhouette_width_px);
  EXPECT_LE(small->curves.size(), large->curves.size());
  // The json view: curves in world coordinates, pieces in pixels.
  {
    DrawOptions options;
    options.format = Format::kJson;
    auto d = drawNetwork(b.network, b.model, b.scene, *makeCamera(ViewParams{}, b.model, 128, 128), options, Deadline::never());
    ASSERT_TRUE(d.ok());
    const auto j = api::exoJson(b.model, b.network, &*d);
    EXPECT_EQ(j["curves"].size(), b.network.curves.size());
    // D-exo-24: the level (the full network here) is stated.
    EXPECT_EQ(j["level"]["curve_budget"], 0);
    EXPECT_EQ(j["level"]["curves"], b.network.curves.size());
    EXPECT_EQ(j["level"]["full_curves"], b.network.curves.size());
    EXPECT_EQ(j["parts"].size(), b.network.parts.size());
    EXPECT_EQ(j["drawing"]["curves"].size(), d->curves.size());
    // A Bézier end point is a model vertex mapped back to world space.
    const Curve& c0 = b.network.curves[0];
    const Vec3 v = b.model.vertices[c0.vertices[0]].toDouble() / b.model.world_scale + b.model.world_center;
    const auto& p = j["curves"][0]["beziers"][0][0];
    EXPECT_NEAR(p[0].get<double>(), v.x, 1e-6);
    EXPECT_NEAR(p[1].get<double>(), v.y, 1e-6);
    EXPECT_NEAR(p[2].get<double>(), v.z, 1e-6);
  }
  // drawRequest: the camera from the request's view and size, the request's format.
  {
    OutputRequest request;
    request.format = Format::kSvg;
    request.width = 96;
    request.height = 64;
    auto d = drawRequest(b.network, b.model, b.scene, request, Deadline::never());
    ASSERT_TRUE(d.ok());
    EXPECT_EQ(d->format, Format::kSvg);
    EXPECT_EQ(d->width, 96);
    EXPECT_EQ(d->height, 64);
    request.width = 0;
    EXPECT_FALSE(drawRequest(b.network, b.model, b.scene, request, Deadline::never()).ok());
  }
  // renderRequest: one network, one drawing per output, bytes moved out.
  {
    Request request;
    request.outputs.push_back({.format = Format::kPng, .width = 64, .height = 64});
    request.outputs.push_back({.format = Format::kJson, .width = 128, .height = 128});
    auto r = renderRequest(b.model, ShapeGraph{}, {}, b.scene, request, Deadline::never());
    ASSERT_TRUE(r.ok());
    ASSERT_EQ(r->outputs.size(), 2u);
    EXPECT_FALSE(r->outputs[0].bytes.empty());
    EXPECT_TRUE(r->outputs[0].drawing.bytes.empty());
    EXPECT_TRUE(r->outputs[1].bytes.empty());
    EXPECT_EQ(r->network->curves.size(), b.network.curves.size());
  }
  // Outputs of one camera share the layout (visibility, silhouette); the bytes are those of a
  // drawing of their own. glb is the coarse mesh (simplify.h), built once.
  {
    Request request;
    for (Format f : {Format::kPng, Format::kGray, Format::kSvg, Format::kGlb, Format::kGlb})
      request.outputs.push_back({.format = f, .width = 64, .height = 64});
    request.simplify.compare = false;
    auto r = renderRequest(b.model, ShapeGraph{}, {}, b.scene, request, Deadline::never());
    ASSERT_TRUE(r.ok());
    ASSERT_EQ(r->outputs.size(), 5u);
    const Camera camera = *makeCamera(ViewParams{}, b.model, 64, 64);
    for (size_t i = 0; i < 3; ++i) {
      DrawOptions options;
      options.format = request.outputs[i].format;
      auto own = drawNetwork(b.network, b.model, b.scene, camera, options, Deadline::never());
      ASSERT_TRUE(own.ok());
      EXPECT_EQ(r->outputs[i].bytes, own->bytes) << formatName(options.format);
      EXPECT_EQ(r->outputs[i].drawing.curves.size(), own->curves.size());
      const bool shared = r->outputs[i].drawing.timings.size() > 0 &&
                          r->outputs[i].drawing.timings[0].name == "layout_shared";
      EXPECT_EQ(shared, i > 0) << i;
    }
    ASSERT_TRUE(r->simplified);
    EXPECT_FALSE(r->simplify_report);
    EXPECT_EQ(std::string(r->outputs[3].bytes.begin(), r->outputs[3].bytes.begin() + 4), "glTF");
    EXPECT_EQ(r->outputs[3].bytes, r->outputs[4].bytes);
  }
  // glb is not a drawing.
  DrawOptions glb;
  glb.format = Format::kGlb;
  auto bad = drawNetwork(b.network, b.model, b.scene, *makeCamera(ViewParams{}, b.model, 64, 64), glb, Deadline::never());
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidParameter);
}

TEST(ExoDraw, StyleExoskeletonThroughTheJobRunner) {
  // style=exoskeleton end to end: parameters, the facade's exo alternative, bytes and json.
  const test::GltfFile file = test::writeGltf(test::table(), {});
  auto params = api::parseRenderParams({{"style", "exoskeleton"}, {"size", "64,128"}, {"format", "png,svg,json"}});
  ASSERT_TRUE(params.ok()) << params.error().public_message;
  auto job = api::runJob(file.input(), *params, {}, Limits{}, Deadline::never());
  ASSERT_TRUE(job.ok()) << job.error().public_message;
  ASSERT_TRUE(std::holds_alternative<exo::Rendered>(job->result));
  ASSERT_EQ(api::outputCount(*job), 6u);
  for (size_t i = 0; i < 6; ++i) {
    const std::string body = api::outputBody(*job, i, -1);
    EXPECT_FALSE(body.empty()) << i;
    const Format f = api::outputFormat(*job, i);
    if (f == Format::kJson) {
      EXPECT_EQ(body.rfind("{", 0), 0u);
    } else if (f == Format::kSvg) {
      EXPECT_NE(body.find("<svg"), std::string::npos);
    } else {
      EXPECT_EQ(body.substr(1, 3), "PNG");
    }
  }
  // The style's own parameters reach the network and the drawing; glb carries its comparison.
  auto own = api::parseRenderParams({{"style", "exoskeleton"}, {"size", "128"}, {"format", "json,glb"},
                                     {"order", "core"}, {"max_curves", "3"}, {"part_patches", "1"}});
  ASSERT_TRUE(own.ok()) << own.error().public_message;
  auto job2 = api::runJob(file.input(), *own, {}, Limits{}, Deadline::never());
  ASSERT_TRUE(job2.ok()) << job2.error().public_message;
  const auto& r = std::get<exo::Rendered>(job2->result);
  EXPECT_LE(r.outputs[0].drawing.curves.size(), 3u);
  EXPECT_GT(r.outputs[0].drawing.curves_considered, 3u);
  const std::string glb = api::outputBody(*job2, 1, -1);
  EXPECT_EQ(glb.substr(0, 4), "glTF");
  EXPECT_NE(glb.find("meshopt_simplify_hausdorff"), std::string::npos);
  ASSERT_TRUE(r.simplify_report);
  EXPECT_LT(r.simplify_report->hausdorff, 0.05);
  // order=core changes the processing ranks of a model with more than two parts.
  auto ext = api::parseRenderParams({{"style", "exoskeleton"}, {"size", "64"}, {"format", "json"}});
  auto job3 = api::runJob(file.input(), *ext, {}, Limits{}, Deadline::never());
  ASSERT_TRUE(job3.ok());
  const auto& e = std::get<exo::Rendered>(job3->result);
  ASSERT_EQ(e.network->parts.size(), r.network->parts.size());
  bool differs = false;
  for (size_t i = 0; i < e.network->parts.size(); ++i)
    differs = differs || e.network->parts[i].order != r.network->parts[i].order;
  EXPECT_TRUE(differs || e.network->parts.size() <= 2);
}

TEST(ExoDraw, EveryCorpusModelRendersInAllFormats) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  int models = 0;
  for (const auto& path : api::pickModelVariants(corpus / "valid")) {
    auto files = api::readModelFiles(path, Limits{}.max_input_bytes);
    if (!files) continue;
    auto soup = loadGltf(files->input(), {}, Limits{});
    if (!soup) continue;  // the loader's own tests cover failures
    auto model = buildModel(*soup, {});
    if (!model) continue;
    // The largest models (Buggy, GearboxAssy, ToyCar, 2CylinderEngine: 100k-650k triangles) are
    // covered by bwthumb_exotool / docs/perf/exoskeleton.md; they would cost minutes here, and
    // ten times that in the sanitizer phases.
    if (model->triangles.size() > (test::kSanitized ? 10000u : 50000u)) continue;
    auto scene = RayScene::build(*model, {}, Deadline::never());
    ASSERT_TRUE(scene.ok()) << path;
    auto net = buildNetwork(*model, ShapeGraph{}, findSharpEdges(*model, {}), *scene, {}, Deadline::never());
    ASSERT_TRUE(net.ok()) << path;
    EXPECT_FALSE(net->curves.empty()) << path;
    const Camera camera = *makeCamera(ViewParams{}, *model, 128, 128);
    for (Format f : {Format::kPng, Format::kGray, Format::kSvg, Format::kJson}) {
      DrawOptions options;
      options.format = f;
      auto d = drawNetwork(*net, *model, *scene, camera, options, Deadline::never());
      ASSERT_TRUE(d.ok()) << path << " " << formatName(f);
      EXPECT_FALSE(d->silhouette.empty()) << path;
      if (f != Format::kJson) {
        EXPECT_FALSE(d->bytes.empty()) << path;
      }
    }
    auto mesh = simplifyNetwork(*net, *model, {}, Deadline::never());
    ASSERT_TRUE(mesh.ok()) << path;
    EXPECT_FALSE(mesh->triangles.empty()) << path;
    EXPECT_TRUE(writeSimplifiedGlb(*mesh, *model, nullptr).ok()) << path;
    ++models;
  }
  EXPECT_GT(models, test::kSanitized ? 15 : 20);
}

}  // namespace
}  // namespace bwthumb::engine::exo
