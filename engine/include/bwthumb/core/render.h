// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `render`: the face-ID render buffers cast through the ray scene (paper §5.2: face-ID render
// at the analysis resolution). The camera is in camera.h.
#pragma once

#include <cstdint>
#include <vector>

#include "bwthumb/core/camera.h"
#include "bwthumb/core/geometry.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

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
