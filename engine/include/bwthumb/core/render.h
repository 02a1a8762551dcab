// SPDX-License-Identifier: GPL-3.0-or-later
// Stage 3: camera and Embree render buffers (paper §5.2: face-ID render at the analysis
// resolution, viewing distance 5.0, 60° field of view).
#pragma once

#include <cstdint>
#include <vector>

#include "bwthumb/core/geometry.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

enum class Projection { kPerspective, kOrthographic };
enum class UpAxis { kY, kZ };  // glTF is +Y up; kZ rotates Z-up exports so +Z is up

// View around the normalised model. Azimuth rotates about the up axis, 0° looks at the model's
// front (+Z, camera on +Z), positive turns the camera towards +X; elevation raises the camera above
// the horizon; roll turns the image clockwise about the view direction. Degrees.
struct ViewParams {
  double azimuth_deg = 35.0;
  double elevation_deg = 25.0;
  double roll_deg = 0.0;
  Projection projection = Projection::kPerspective;
  UpAxis up = UpAxis::kY;
  double distance = 5.0;    // perspective eye distance from the origin (paper §5.2)
  double fov_deg = 60.0;    // perspective vertical field of view (paper §5.2)
  double margin = 0.06;     // fraction of the image's shorter side left free on each side
};

// A pinhole or orthographic camera whose image window is fitted to the model so that it fills
// width x height pixels with the margin. Pixel (0,0) is the top-left; pixel centres at +0.5.
struct Camera {
  Projection projection = Projection::kPerspective;
  Vec3 eye;       // perspective: the centre of projection; orthographic: a point on the near plane
  Vec3 forward;   // unit view direction
  Vec3 right;     // unit, image +x
  Vec3 up;        // unit, image -y (rows grow downwards)
  // Image window on the plane at unit distance (perspective: tangent units; orthographic: world
  // units): x in [x0, x1] maps to columns [0, width], y in [y0, y1] maps to rows [height, 0].
  double x0 = -1, x1 = 1, y0 = -1, y1 = 1;
  int width = 0, height = 0;

  // Ray through pixel coordinates (px, py) (continuous; centre of pixel i is i + 0.5). The
  // direction is unit length; perspective rays start at the eye, orthographic ones on the eye plane.
  void ray(double px, double py, Vec3* origin, Vec3* direction) const;
  // Projects a point to continuous pixel coordinates; returns false when behind the eye.
  bool project(const Vec3& p, double* px, double* py) const;
  // Linear depth along `forward` (perspective: from the eye; orthographic: from the eye plane).
  double depth(const Vec3& p) const { return dot(p - eye, forward); }
};

// Largest accepted render width or height in pixels (a hard sanity bound; the configured
// Limits::max_internal_side is checked by the pipeline before this stage).
constexpr int kMaxRenderSide = 16384;

// Fits the camera to the model (docs/decisions.md "Camera framing"): the eye looks at the origin
// from `distance` (perspective) and the image window is the sub-rectangle of the fov_deg frustum
// (perspective) or the world-unit rectangle (orthographic) that holds the projection of every model
// vertex, centred, with `margin` free on each side, at the aspect ratio of width x height.
// Fails with kInvalidParameter for non-finite or out-of-range view values (fov_deg outside
// (0, 170], margin outside [0, 0.45], a perspective distance that does not put the whole model in
// front of the eye) or a non-positive size; kTooManyPixels when a side exceeds kMaxRenderSide;
// kEmptyScene for a model without vertices.
Result<Camera> makeCamera(const ViewParams& view, const Model& model, int width, int height);

// Per-pixel buffers, row-major, index = y * width + x.
struct RenderBuffers {
  int width = 0, height = 0;
  std::vector<uint32_t> triangle;   // Model triangle index or kNoHit
  std::vector<uint32_t> component;  // Model component index or kNoHit
  std::vector<float> depth;         // linear depth (Camera::depth), +inf where no hit
  std::vector<Vec3f> normal;        // unit geometric normal facing the camera; 0 where no hit;
                                    // empty unless RenderOptions::normals
  uint64_t hit_pixels = 0;
  // Wall-clock timings of this call (for logs and benchmarks; not part of the image contract).
  double build_seconds = 0;  // Embree device + scene creation and BVH build
  double trace_seconds = 0;  // primary rays and buffer fill
  bool hit(size_t i) const { return triangle[i] != kNoHit; }
};


struct RenderOptions {
  unsigned threads = 0;      // threads for the BVH build and the rays; 0: hardware concurrency
  BuildQuality build_quality = BuildQuality::kAuto;
  // Fill RenderBuffers::normal (12 bytes per pixel). The thumbnail pipeline never reads normals
  // (Engine::analyse turns them off); debug images and the DoG baseline do.
  bool normals = true;
  // From this many triangles on, the BVH uses Embree's compact layout (RTC_SCENE_FLAG_COMPACT):
  // 1M triangles at 640 px, peak RSS of the whole job 294 -> 251 MB for ~4% more render time
  // (build +3%, rays +6%). The buffers are the same either way.
  size_t compact_bvh_min_triangles = size_t{1} << 18;
};

// Casts one primary ray per pixel through `scene` (8-ray packets over 4x2 pixel tiles, row bands
// shared by `options.threads` std::threads). Checks the deadline before tracing and between row
// bands (kDeadlineExceeded). Fails with kInvalidParameter when the camera size is not positive,
// kTooManyPixels when a side exceeds kMaxRenderSide, kEmptyScene for an empty scene, kInternal when
// Embree reports an error. Thread-safe; the scene may be shared by concurrent renders.
// options.build_quality and compact_bvh_min_triangles are not read (the scene is built).
Result<RenderBuffers> renderBuffers(const RayScene& scene, const Camera& camera,
                                    const RenderOptions& options, const Deadline& deadline);

// The same through a ray scene built for this render alone: quality options.build_quality with
// kAuto resolved for width x height rays (the build runs in a TBB arena of options.threads).
// Fails like RayScene::build and the overload above; build_seconds is set.
Result<RenderBuffers> renderBuffers(const Model& model, const Camera& camera,
                                    const RenderOptions& options, const Deadline& deadline);

}  // namespace bwthumb::engine
