// SPDX-License-Identifier: GPL-3.0-or-later
// A reusable ray scene: one Embree BVH over a Model's welded triangles, built once and queried by
// every style (the B&W face-ID render, the exoskeleton's visibility and shape-diameter rays, the
// fill style's inside tests, view=auto's low-resolution casts). Embree types stay in
// engine/core/ray_scene.cpp.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <span>

#include "bwthumb/core/geometry.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

constexpr uint32_t kNoHit = 0xFFFFFFFFu;

// BVH build quality (Embree RTC_BUILD_QUALITY_*). kAuto picks MEDIUM (binned SAH) when the caller
// will cast at least kAutoMediumRaysPerTriangle rays per triangle and LOW (Morton) otherwise: the
// SAH build costs ~3x more but its rays are ~1.5x faster, which pays off only with enough rays
// (figures in ray_scene.cpp).
enum class BuildQuality { kAuto, kLow, kMedium, kHigh };
constexpr double kAutoMediumRaysPerTriangle = 16.0;

// The quality kAuto resolves to for `rays` expected rays over `triangles` triangles (never kAuto).
BuildQuality resolveBuildQuality(BuildQuality requested, size_t rays, size_t triangles);

struct RaySceneOptions {
  unsigned threads = 0;  // threads of the BVH build (a TBB arena); 0: hardware concurrency
  BuildQuality quality = BuildQuality::kLow;  // kAuto is resolved with expected_rays
  size_t expected_rays = 0;                   // only read when quality is kAuto
  // From this many triangles on, the BVH uses Embree's compact layout (RTC_SCENE_FLAG_COMPACT):
  // 1M triangles at 640 px, peak RSS of the whole job 294 -> 251 MB for ~4% more render time.
  size_t compact_bvh_min_triangles = size_t{1} << 18;
};

// One ray in normalised model space. `direction` need not be unit length; t is in units of it.
struct Ray {
  Vec3f origin;
  Vec3f direction;
  float t_near = 0.0f;
  float t_far = std::numeric_limits<float>::infinity();
};

struct RayHit {
  float t = std::numeric_limits<float>::infinity();  // kNoHit: +inf
  uint32_t triangle = kNoHit;                        // Model triangle index
  float u = 0, v = 0;                                // barycentrics of corners 1 and 2
  Vec3f normal;  // geometric normal (corner 1-0 x corner 2-0, not normalised); as wound
  bool hit() const { return triangle != kNoHit; }
};

// Immutable after build; copies share one BVH. Every const member is thread-safe and may be called
// from any number of threads at once. Both faces of every triangle are hit (no culling); traversal
// is robust (watertight edges). The Model must outlive the scene: the index array is shared, the
// vertices are copied into a padded float buffer.
class RayScene {
 public:
  RayScene() = default;  // empty: every query misses

  // Fails with kEmptyScene for a model without triangles, kInternal when Embree reports an error
  // (never aborts) or the model's arrays are inconsistent (an index out of range),
  // kDeadlineExceeded when the deadline passed before or during the build.
  static Result<RayScene> build(const Model& model, const RaySceneOptions& options,
                                const Deadline& deadline);

  bool empty() const { return impl_ == nullptr; }
  const Model* model() const;
  BuildQuality quality() const;
  double buildSeconds() const;

  // Closest hit along the ray within [t_near, t_far].
  RayHit intersect(const Ray& ray) const;
  // Whether anything lies within [t_near, t_far] (cheaper than intersect).
  bool occluded(const Ray& ray) const;
  // Batched closest hits, hits.size() == rays.size(); uses 8-wide packets when the Embree build
  // has them.
  void intersect(std::span<const Ray> rays, std::span<RayHit> hits) const;

  // Inside/outside of a point for closed and for open or self-intersecting soups: the point is
  // inside when most of kInsideRays fixed directions (a deterministic spherical Fibonacci set)
  // first hit a triangle from its back (the hit normal points along the ray). For a closed,
  // consistently outward-wound mesh this is exact up to rays grazing an edge; for an open soup it is
  // the majority vote of the rays that hit anything (a ray that escapes votes outside).
  static constexpr int kInsideRays = 7;
  bool inside(const Vec3& point) const;

  struct Impl;  // opaque; defined in engine/core/ray_scene_internal.h

 private:
  friend struct RaySceneAccess;
  std::shared_ptr<const Impl> impl_;
};

}  // namespace bwthumb::engine
