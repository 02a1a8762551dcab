// SPDX-License-Identifier: GPL-3.0-or-later
// Engine-internal access to a RayScene's Embree objects (for the face-ID render and other batched
// casts that want Embree packets directly). Private to the engine library.
#pragma once

#include <embree3/rtcore.h>

#include <mutex>
#include <string>
#include <vector>

#include "bwthumb/core/ray_scene.h"

namespace bwthumb::engine {

// Collects errors from Embree's error callback, which may run on any thread.
struct EmbreeErrorSink {
  mutable std::mutex mutex;
  bool failed = false;
  std::string message;
  void report(RTCError code, const char* text);
  bool hasFailed() const {
    std::lock_guard lock(mutex);
    return failed;
  }
  std::string text() const {
    std::lock_guard lock(mutex);
    return message;
  }
};

struct RayScene::Impl {
  const Model* model = nullptr;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<float> vertices;  // float3 per vertex plus 4 floats of padding (16-byte loads)
  BuildQuality quality = BuildQuality::kLow;
  bool packets = true;  // the Embree build has ray packets (rtcIntersect8 works)
  double build_seconds = 0;
  // Errors Embree reports during queries (none are expected; the render checks after tracing).
  mutable EmbreeErrorSink sink;
  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl();
};

struct RaySceneAccess {
  static const RayScene::Impl* impl(const RayScene& s) { return s.impl_.get(); }
};

}  // namespace bwthumb::engine
