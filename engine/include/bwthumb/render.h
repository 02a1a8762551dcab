// SPDX-License-Identifier: GPL-3.0-or-later
// Stage 3: camera and Embree render buffers (paper §5.2: face-ID render at the analysis
// resolution, viewing distance 5.0, 60° field of view).
#pragma once

#include <cstdint>
#include <vector>

#include "bwthumb/geometry.h"
#include "bwthumb/limits.h"
#include "bwthumb/model.h"
#include "bwthumb/result.h"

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

  // Ray through pixel coordinates (px, py) (continuous; centre of pixel i is i + 0.5).
  void ray(double px, double py, Vec3* origin, Vec3* direction) const;
  // Projects a point to continuous pixel coordinates; returns false when behind the eye.
  bool project(const Vec3& p, double* px, double* py) const;
  // Linear depth along `forward` (perspective: from the eye; orthographic: from the eye plane).
  double depth(const Vec3& p) const { return dot(p - eye, forward); }
};

// Fails with kInvalidParameter for non-finite angles or a non-positive size.
Result<Camera> makeCamera(const ViewParams& view, const Model& model, int width, int height);

constexpr uint32_t kNoHit = 0xFFFFFFFFu;

// Per-pixel buffers, row-major, index = y * width + x.
struct RenderBuffers {
  int width = 0, height = 0;
  std::vector<uint32_t> triangle;   // Model triangle index or kNoHit
  std::vector<uint32_t> component;  // Model component index or kNoHit
  std::vector<float> depth;         // linear depth (Camera::depth), +inf where no hit
  std::vector<Vec3f> normal;        // unit geometric normal facing the camera; 0 where no hit
  uint64_t hit_pixels = 0;
  bool hit(size_t i) const { return triangle[i] != kNoHit; }
};

struct RenderOptions {
  unsigned threads = 0;      // 0: hardware concurrency
};

// Builds an Embree BVH of the model and casts one primary ray per pixel (packets over threads).
// Checks the deadline between row bands. Thread-safe; each call owns its Embree device and scene.
Result<RenderBuffers> renderBuffers(const Model& model, const Camera& camera,
                                    const RenderOptions& options, const Deadline& deadline);

}  // namespace bwthumb::engine
