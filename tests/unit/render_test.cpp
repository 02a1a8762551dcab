// SPDX-License-Identifier: GPL-3.0-or-later
// Camera and render buffers (stage 3) on analytic scenes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>

#include "bwthumb/styles/bw/debug_images.h"
#include "bwthumb/core/model.h"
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

struct Rendered {
  Camera camera;
  RenderBuffers buffers;
};

Rendered render(const Model& model, const ViewParams& view, int width, int height,
                unsigned threads = 0) {
  auto camera = makeCamera(view, model, width, height);
  EXPECT_TRUE(camera.ok());
  RenderOptions options;
  options.threads = threads;
  auto buffers = renderBuffers(model, *camera, options, Deadline::never());
  EXPECT_TRUE(buffers.ok()) << (buffers.ok() ? "" : buffers.error().internal_message);
  return {*camera, std::move(buffers).value()};
}

ViewParams view(double azimuth, double elevation, Projection projection = Projection::kPerspective) {
  ViewParams v;
  v.azimuth_deg = azimuth;
  v.elevation_deg = elevation;
  v.projection = projection;
  return v;
}

// Area of the convex hull of 2D points (Andrew's monotone chain + shoelace).
double convexHullArea(std::vector<std::pair<double, double>> p) {
  std::sort(p.begin(), p.end());
  auto turn = [](auto o, auto a, auto b) {
    return (a.first - o.first) * (b.second - o.second) - (a.second - o.second) * (b.first - o.first);
  };
  std::vector<std::pair<double, double>> hull(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && turn(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  for (size_t i = p.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && turn(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  hull.resize(k - 1);
  double area = 0;
  for (size_t i = 0; i < hull.size(); ++i) {
    const auto& a = hull[i];
    const auto& b = hull[(i + 1) % hull.size()];
    area += a.first * b.second - b.first * a.second;
  }
  return std::abs(area) / 2;
}

struct HitBox {
  int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
};
HitBox hitBox(const RenderBuffers& b) {
  HitBox box;
  for (int y = 0; y < b.height; ++y)
    for (int x = 0; x < b.width; ++x)
      if (b.hit(static_cast<size_t>(y) * b.width + x)) {
        box.x0 = std::min(box.x0, x);
        box.x1 = std::max(box.x1, x);
        box.y0 = std::min(box.y0, y);
        box.y1 = std::max(box.y1, y);
      }
  return box;
}

// Z-up copy of a scene: every node rotated +90° about X (+Y -> +Z).
test::SceneDesc zUp(test::SceneDesc scene) {
  Mat4 rx;
  rx(1, 1) = 0;
  rx(1, 2) = -1;
  rx(2, 1) = 1;
  rx(2, 2) = 0;
  for (auto& node : scene.nodes) node.world = rx * node.world;
  return scene;
}

TEST(Camera, AzimuthElevationAndUpConventions) {
  const Model model = modelOf(test::unitCube());
  auto eyeOf = [&](double az, double el, UpAxis up) {
    ViewParams v = view(az, el);
    v.up = up;
    auto cam = makeCamera(v, model, 100, 100);
    EXPECT_TRUE(cam.ok());
    return cam->eye;
  };
  auto near = [](Vec3 a, Vec3 b) { return length(a - b) < 1e-9; };
  EXPECT_TRUE(near(eyeOf(0, 0, UpAxis::kY), {0, 0, 5}));   // glTF front
  EXPECT_TRUE(near(eyeOf(90, 0, UpAxis::kY), {5, 0, 0}));  // positive azimuth towards +X
  EXPECT_TRUE(near(eyeOf(0, 90, UpAxis::kY), {0, 5, 0}));  // elevation raises the camera
  EXPECT_TRUE(near(eyeOf(0, 0, UpAxis::kZ), {0, -5, 0}));  // Z-up front is -Y
  EXPECT_TRUE(near(eyeOf(0, 90, UpAxis::kZ), {0, 0, 5}));

  auto cam = makeCamera(view(0, 0), model, 100, 100);
  ASSERT_TRUE(cam.ok());
  EXPECT_TRUE(near(cam->right, {1, 0, 0}));
  EXPECT_TRUE(near(cam->up, {0, 1, 0}));
  EXPECT_TRUE(near(cam->forward, {0, 0, -1}));

  ViewParams rolled = view(0, 0);
  rolled.roll_deg = 90;  // content turns clockwise: world up appears on the image's right
  cam = makeCamera(rolled, model, 100, 100);
  ASSERT_TRUE(cam.ok());
  EXPECT_TRUE(near(cam->right, {0, 1, 0}));
  EXPECT_TRUE(near(cam->up, {-1, 0, 0}));
}

TEST(Camera, ProjectInvertsRay) {
  const Model model = modelOf(test::table());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  for (Projection projection : {Projection::kPerspective, Projection::kOrthographic})
    for (UpAxis up : {UpAxis::kY, UpAxis::kZ}) {
      ViewParams v = view(-120, 40, projection);
      v.roll_deg = 17;
      v.up = up;
      auto cam = makeCamera(v, model, 640, 480);
      ASSERT_TRUE(cam.ok());
      for (int k = 0; k < 100; ++k) {
        const double px = u(rng) * 640, py = u(rng) * 480, t = 1 + 6 * u(rng);
        Vec3 origin, dir;
        cam->ray(px, py, &origin, &dir);
        EXPECT_NEAR(length(dir), 1.0, 1e-12);
        double qx = 0, qy = 0;
        ASSERT_TRUE(cam->project(origin + dir * t, &qx, &qy));
        EXPECT_NEAR(qx, px, 1e-7);
        EXPECT_NEAR(qy, py, 1e-7);
      }
    }
}

TEST(Camera, WindowStaysInsideTheFrustum) {
  const Model model = modelOf(test::boxOnBox());
  for (double az : {0.0, 35.0, 90.0, 200.0}) {
    auto cam = makeCamera(view(az, 25), model, 1600, 1200);
    ASSERT_TRUE(cam.ok());
    const double half_h = std::tan(M_PI / 6), half_w = half_h * 1600 / 1200;
    EXPECT_GE(cam->x0, -half_w);
    EXPECT_LE(cam->x1, half_w);
    EXPECT_GE(cam->y0, -half_h);
    EXPECT_LE(cam->y1, half_h);
    EXPECT_NEAR((cam->x1 - cam->x0) / (cam->y1 - cam->y0), 1600.0 / 1200.0, 1e-12);
  }
}

TEST(Camera, RejectsBadParameters) {
  const Model model = modelOf(test::unitCube());
  auto code = [&](ViewParams v, int w, int h) {
    auto cam = makeCamera(v, model, w, h);
    return cam.ok() ? std::optional<ErrorCode>() : cam.error().code;
  };
  ViewParams v;
  EXPECT_EQ(code(v, 0, 100), ErrorCode::kInvalidParameter);
  EXPECT_EQ(code(v, 100, -3), ErrorCode::kInvalidParameter);
  EXPECT_EQ(code(v, 20000, 100), ErrorCode::kTooManyPixels);
  v.azimuth_deg = std::nan("");
  EXPECT_EQ(code(v, 100, 100), ErrorCode::kInvalidParameter);
  v = {};
  v.roll_deg = INFINITY;
  EXPECT_EQ(code(v, 100, 100), ErrorCode::kInvalidParameter);
  v = {};
  v.elevation_deg = -INFINITY;
  EXPECT_EQ(code(v, 100, 100), ErrorCode::kInvalidParameter);
  v = {};
  v.fov_deg = 0;
  EXPECT_EQ(code(v, 100, 100), ErrorCode::kInvalidParameter);
  v = {};
  v.margin = 0.5;
  EXPECT_EQ(code(v, 100, 100), ErrorCode::kInvalidParameter);
  v = {};
  v.distance = 1.0;  // the cube's corners (radius sqrt 3) would be behind the eye
  EXPECT_EQ(code(v, 100, 100), ErrorCode::kInvalidParameter);
  v.projection = Projection::kOrthographic;  // orthographic ignores the distance
  EXPECT_FALSE(code(v, 100, 100).has_value());
}

TEST(Render, CubeSilhouetteMatchesAnalyticArea) {
  const Model model = modelOf(test::unitCube());
  for (Projection projection : {Projection::kPerspective, Projection::kOrthographic})
    for (auto [az, el] : {std::pair{35.0, 25.0}, {45.0, 35.26}, {0.0, 0.0}, {-70.0, -50.0}}) {
      const Rendered r = render(model, view(az, el, projection), 480, 360);
      std::vector<std::pair<double, double>> corners;
      for (int i = 0; i < 8; ++i) {
        double px = 0, py = 0;
        ASSERT_TRUE(r.camera.project({i & 1 ? 1.0 : -1.0, i & 2 ? 1.0 : -1.0, i & 4 ? 1.0 : -1.0},
                                     &px, &py));
        corners.push_back({px, py});
      }
      const double area = convexHullArea(corners);
      EXPECT_NEAR(static_cast<double>(r.buffers.hit_pixels), area, 0.01 * area)
          << "azimuth " << az << " elevation " << el << " projection " << int(projection);
    }
}

TEST(Render, FrontalOrthographicBoxIsExactRectangle) {
  test::SceneDesc scene;
  scene.meshes.push_back(test::boxMesh("b", {-1, -0.5, -0.25}, {1, 0.5, 0.25}));
  scene.nodes.push_back({"b", 0, Mat4::identity()});
  const Model model = modelOf(scene);
  ViewParams v = view(0, 0, Projection::kOrthographic);
  v.margin = 0.1;
  const Rendered r = render(model, v, 200, 200);
  // margin 20 px; 2 world units over 160 px, so the 1-unit height spans 80 px centred: rows 60..139.
  for (int y = 0; y < 200; ++y)
    for (int x = 0; x < 200; ++x) {
      const size_t i = static_cast<size_t>(y) * 200 + x;
      const bool inside = x >= 20 && x < 180 && y >= 60 && y < 140;
      ASSERT_EQ(r.buffers.hit(i), inside) << x << "," << y;
      if (!inside) continue;
      EXPECT_NEAR(r.buffers.depth[i], 5.0 - 0.25, 1e-5);
      EXPECT_EQ(r.buffers.normal[i], (Vec3f{0, 0, 1}));
    }
  EXPECT_EQ(r.buffers.hit_pixels, 160u * 80u);
}

TEST(Render, FramingMarginIsRespected) {
  const Model model = modelOf(test::table());
  for (Projection projection : {Projection::kPerspective, Projection::kOrthographic})
    for (auto [w, h] : {std::pair{400, 300}, {300, 400}}) {
      ViewParams v = view(35, 25, projection);
      const Rendered r = render(model, v, w, h);
      const double m = v.margin * std::min(w, h);
      const HitBox box = hitBox(r.buffers);
      EXPECT_GE(box.x0, m - 1e-9);
      EXPECT_GE(box.y0, m - 1e-9);
      EXPECT_LE(box.x1 + 1, w - m + 1e-9);
      EXPECT_LE(box.y1 + 1, h - m + 1e-9);
      const bool x_limits = box.x0 - m <= 2 && (w - m) - (box.x1 + 1) <= 2;
      const bool y_limits = box.y0 - m <= 2 && (h - m) - (box.y1 + 1) <= 2;
      EXPECT_TRUE(x_limits || y_limits)
          << w << "x" << h << " box " << box.x0 << "," << box.y0 << " " << box.x1 << "," << box.y1;
      // Centred on the limiting and on the free axis alike.
      EXPECT_NEAR(box.x0 - m, (w - m) - (box.x1 + 1), 2.0);
      EXPECT_NEAR(box.y0 - m, (h - m) - (box.y1 + 1), 2.0);
    }
}

TEST(Render, BuffersAreConsistentWithTheModel) {
  const Model model = modelOf(test::table());
  const Rendered r = render(model, view(35, 25), 320, 240);
  const RenderBuffers& b = r.buffers;
  uint64_t hits = 0;
  std::set<uint32_t> components;
  for (int y = 0; y < b.height; ++y)
    for (int x = 0; x < b.width; ++x) {
      const size_t i = static_cast<size_t>(y) * b.width + x;
      if (!b.hit(i)) {
        EXPECT_EQ(b.component[i], kNoHit);
        EXPECT_TRUE(std::isinf(b.depth[i]));
        EXPECT_EQ(b.normal[i], Vec3f{});
        continue;
      }
      ++hits;
      ASSERT_LT(b.triangle[i], model.triangles.size());
      EXPECT_EQ(b.component[i], model.triangle_component[b.triangle[i]]);
      components.insert(b.component[i]);
      const Vec3 n = b.normal[i].toDouble();
      EXPECT_NEAR(length(n), 1.0, 1e-6);
      Vec3 origin, dir;
      r.camera.ray(x + 0.5, y + 0.5, &origin, &dir);
      EXPECT_LE(dot(n, dir), 1e-9);  // faces the camera
      // The depth is that of the ray's hit on the recorded triangle's plane.
      const auto& tri = model.triangles[b.triangle[i]];
      const Vec3 a = model.vertices[tri[0]].toDouble();
      const double t = dot(a - origin, n) / dot(dir, n);
      EXPECT_NEAR(b.depth[i], r.camera.depth(origin + dir * t), 1e-4);
    }
  EXPECT_EQ(b.hit_pixels, hits);
  EXPECT_EQ(components.size(), model.components.size());  // top and all four legs show
}

TEST(Render, NearFaceOfBoxOnBoxIsCloser) {
  const Model model = modelOf(test::boxOnBox());
  for (Projection projection : {Projection::kPerspective, Projection::kOrthographic}) {
    const Rendered r = render(model, view(0, 0, projection), 256, 256);
    // Front faces: base at z = 1 (depth 4), top box at z = 0.4 (depth 4.6).
    uint64_t base = 0, top = 0;
    for (size_t i = 0; i < r.buffers.triangle.size(); ++i) {
      if (!r.buffers.hit(i) || r.buffers.normal[i].z < 0.99f) continue;  // front faces only
      const bool is_base = model.components[r.buffers.component[i]].mesh == 0;
      EXPECT_NEAR(r.buffers.depth[i], is_base ? 4.0 : 4.6, 1e-4);
      (is_base ? base : top) += 1;
    }
    EXPECT_GT(base, 1000u);
    EXPECT_GT(top, 1000u);
  }
  // Seen from above, depth grows strictly up each image column across an upward-facing face.
  const Rendered r = render(model, view(20, 30), 256, 256);
  for (int x = 0; x < 256; ++x)
    for (int y = 1; y < 256; ++y) {
      const size_t i = static_cast<size_t>(y) * 256 + x, above = i - 256;
      if (!r.buffers.hit(i) || !r.buffers.hit(above)) continue;
      if (r.buffers.triangle[i] != r.buffers.triangle[above]) continue;
      const Vec3f n = r.buffers.normal[i];
      if (n.y > 0.99f) {
        EXPECT_LT(r.buffers.depth[i], r.buffers.depth[above]);
      }
    }
}

TEST(Render, UpZTurnsAZUpModelUpright) {
  const Model y_up = modelOf(test::boxOnBox());
  const Model z_up = modelOf(zUp(test::boxOnBox()));
  ViewParams v = view(30, 20);
  const Rendered a = render(y_up, v, 300, 240);
  v.up = UpAxis::kZ;
  const Rendered b = render(z_up, v, 300, 240);
  uint64_t differ = 0;
  for (size_t i = 0; i < a.buffers.triangle.size(); ++i) differ += a.buffers.hit(i) != b.buffers.hit(i);
  EXPECT_LE(differ, a.buffers.hit_pixels / 1000);
  // The small box stands on top: its pixels are above (smaller rows than) the base's lowest row.
  double top_y = 0, base_y = 0;
  uint64_t top_n = 0, base_n = 0;
  for (size_t i = 0; i < b.buffers.triangle.size(); ++i) {
    if (!b.buffers.hit(i)) continue;
    const double y = static_cast<double>(i / 300);
    if (z_up.components[b.buffers.component[i]].mesh == 1) {
      top_y += y;
      ++top_n;
    } else {
      base_y += y;
      ++base_n;
    }
  }
  ASSERT_GT(top_n, 0u);
  ASSERT_GT(base_n, 0u);
  EXPECT_LT(top_y / top_n, base_y / base_n - 30);

  // A tall Z-up pillar seen from the front is taller than wide only when up = kZ.
  test::SceneDesc pillar;
  pillar.meshes.push_back(test::boxMesh("p", {-0.2, -0.2, -1}, {0.2, 0.2, 1}));
  pillar.nodes.push_back({"p", 0, Mat4::identity()});
  const Model pm = modelOf(pillar);
  ViewParams front = view(0, 0, Projection::kOrthographic);
  front.up = UpAxis::kZ;
  const HitBox upright = hitBox(render(pm, front, 200, 200).buffers);
  EXPECT_GT(upright.y1 - upright.y0, 4 * (upright.x1 - upright.x0));
}

TEST(Render, Roll90TransposesTheSilhouette) {
  const Model model = modelOf(test::table());
  for (Projection projection : {Projection::kPerspective, Projection::kOrthographic}) {
    ViewParams v = view(35, 25, projection);
    const Rendered a = render(model, v, 300, 200);
    v.roll_deg = 90;
    const Rendered b = render(model, v, 200, 300);
    // Clockwise quarter turn: pixel (x, y) of the 300x200 image lands at (199 - y, x).
    uint64_t differ = 0;
    for (int y = 0; y < 200; ++y)
      for (int x = 0; x < 300; ++x) {
        const size_t i = static_cast<size_t>(y) * 300 + x;
        const size_t j = static_cast<size_t>(x) * 200 + (199 - y);
        differ += a.buffers.triangle[i] != b.buffers.triangle[j];
      }
    EXPECT_LE(differ, a.buffers.hit_pixels / 1000) << int(projection);
    EXPECT_EQ(a.buffers.hit_pixels, b.buffers.hit_pixels);
  }
}

TEST(Render, ThreadCountDoesNotChangeTheBuffers) {
  const Model model = modelOf(test::wheels(5));
  const Rendered a = render(model, view(35, 25), 333, 211, 1);
  const Rendered b = render(model, view(35, 25), 333, 211, 3);
  EXPECT_EQ(a.buffers.triangle, b.buffers.triangle);
  EXPECT_EQ(a.buffers.depth, b.buffers.depth);
  EXPECT_EQ(a.buffers.hit_pixels, b.buffers.hit_pixels);
}

TEST(Render, CompactBvhGivesTheSameBuffers) {
  const Model model = modelOf(test::wheels(5));
  auto cam = makeCamera(view(35, 25), model, 301, 203);
  ASSERT_TRUE(cam.ok());
  RenderOptions compact, plain;
  compact.compact_bvh_min_triangles = 0;
  plain.compact_bvh_min_triangles = std::numeric_limits<size_t>::max();
  auto a = renderBuffers(model, *cam, compact, Deadline::never());
  auto b = renderBuffers(model, *cam, plain, Deadline::never());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT(a->hit_pixels, 0u);
  EXPECT_EQ(a->hit_pixels, b->hit_pixels);
  EXPECT_EQ(a->depth, b->depth);
  uint64_t differ = 0;  // only rays through a shared edge may pick the other triangle
  for (size_t i = 0; i < a->triangle.size(); ++i) differ += a->triangle[i] != b->triangle[i];
  EXPECT_LE(differ, a->hit_pixels / 1000);
}

TEST(Render, BuildQualityDoesNotChangeTheImage) {
  const Model model = modelOf(test::wheels(4));
  auto cam = makeCamera(view(35, 25), model, 256, 192);
  ASSERT_TRUE(cam.ok());
  std::vector<RenderBuffers> results;
  for (BuildQuality q : {BuildQuality::kLow, BuildQuality::kMedium, BuildQuality::kHigh,
                         BuildQuality::kAuto}) {
    RenderOptions options;
    options.build_quality = q;
    auto r = renderBuffers(model, *cam, options, Deadline::never());
    ASSERT_TRUE(r.ok());
    results.push_back(std::move(r).value());
  }
  for (const RenderBuffers& r : results) {
    EXPECT_EQ(r.hit_pixels, results[0].hit_pixels);
    uint64_t differ = 0;  // only rays through a shared edge may pick the other triangle
    for (size_t i = 0; i < r.triangle.size(); ++i) {
      EXPECT_EQ(r.hit(i), results[0].hit(i));
      differ += r.triangle[i] != results[0].triangle[i];
    }
    EXPECT_LE(differ, r.hit_pixels / 1000);
  }
}

TEST(Render, InconsistentModelIsAnInternalError) {
  Model model = modelOf(test::unitCube());
  auto cam = makeCamera({}, model, 32, 32);
  ASSERT_TRUE(cam.ok());
  model.triangles[3][1] = static_cast<uint32_t>(model.vertices.size());
  auto r = renderBuffers(model, *cam, {}, Deadline::never());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInternal);
}

TEST(Render, DeadlineInThePastFails) {
  const Model model = modelOf(test::unitCube());
  auto cam = makeCamera({}, model, 64, 64);
  ASSERT_TRUE(cam.ok());
  auto r = renderBuffers(model, *cam, {}, Deadline(Deadline::Clock::now() - std::chrono::seconds(1)));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kDeadlineExceeded);
}

TEST(Render, BadSizesFail) {
  const Model model = modelOf(test::unitCube());
  auto cam = makeCamera({}, model, 64, 64);
  ASSERT_TRUE(cam.ok());
  Camera zero = *cam;
  zero.width = 0;
  auto r = renderBuffers(model, zero, {}, Deadline::never());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidParameter);
  Camera huge = *cam;
  huge.height = kMaxRenderSide + 1;
  r = renderBuffers(model, huge, {}, Deadline::never());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kTooManyPixels);
  EXPECT_FALSE(renderBuffers(Model{}, *cam, {}, Deadline::never()).ok());
}

TEST(Render, DebugImagesOfBoxOnBoxAndTable) {
  const auto dir = test::outputDir("render");
  for (auto [name, scene] : {std::pair{"box_on_box", test::boxOnBox()}, {"table", test::table()}}) {
    const Model model = modelOf(scene);
    const Rendered r = render(model, view(35, 25), 512, 512);
    const std::pair<const char*, std::vector<uint8_t>> images[] = {
        {"triangles", triangleIdPng(r.buffers)}, {"components", componentIdPng(r.buffers)},
        {"depth", depthPng(r.buffers)},          {"normals", normalPng(r.buffers)},
        {"shaded", shadedPng(r.buffers, r.camera)}};
    for (const auto& [kind, png] : images) {
      ASSERT_FALSE(png.empty()) << kind;
      const cv::Mat decoded = cv::imdecode(png, cv::IMREAD_COLOR);
      EXPECT_EQ(decoded.cols, 512);
      EXPECT_EQ(decoded.rows, 512);
      // Background stays white: the corner pixel is outside the margin.
      EXPECT_EQ(decoded.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 255, 255));
      test::writeFileBytes(dir / (std::string(name) + "_" + kind + ".png"), png);
    }
  }
}

}  // namespace
}  // namespace bwthumb::engine
