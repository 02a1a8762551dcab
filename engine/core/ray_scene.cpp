// SPDX-License-Identifier: GPL-3.0-or-later
// TEMPORARY (branch exo): a minimal RayScene until main's implementation lands; on merge take
// main's engine/core/ray_scene.cpp. Single rays only, no packets.
#include <embree3/rtcore.h>

#include <chrono>
#include <cmath>
#include <vector>

#include "bwthumb/core/ray_scene.h"

namespace bwthumb::engine {

struct RayScene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  const Model* model = nullptr;
  std::vector<float> vertices;
  BuildQuality quality = BuildQuality::kLow;
  double seconds = 0;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

BuildQuality resolveBuildQuality(BuildQuality requested, size_t rays, size_t triangles) {
  if (requested != BuildQuality::kAuto) return requested;
  return static_cast<double>(rays) >= kAutoMediumRaysPerTriangle * static_cast<double>(triangles)
             ? BuildQuality::kMedium
             : BuildQuality::kLow;
}

Result<RayScene> RayScene::build(const Model& model, const RaySceneOptions& options,
                                 const Deadline& deadline) {
  if (model.triangles.empty()) return makeError(ErrorCode::kEmptyScene, "nothing to render");
  if (deadline.expired()) return makeError(ErrorCode::kDeadlineExceeded, "the job took too long");
  for (const auto& t : model.triangles)
    for (uint32_t v : t)
      if (v >= model.vertices.size())
        return makeError(ErrorCode::kInternal, "internal rendering error", "index out of range");
  const auto t0 = std::chrono::steady_clock::now();
  auto impl = std::make_shared<Impl>();
  impl->model = &model;
  impl->vertices.resize(3 * model.vertices.size() + 1);
  for (size_t v = 0; v < model.vertices.size(); ++v) {
    impl->vertices[3 * v] = model.vertices[v].x;
    impl->vertices[3 * v + 1] = model.vertices[v].y;
    impl->vertices[3 * v + 2] = model.vertices[v].z;
  }
  impl->device = rtcNewDevice(nullptr);
  if (!impl->device) return makeError(ErrorCode::kInternal, "internal rendering error", "rtcNewDevice");
  impl->scene = rtcNewScene(impl->device);
  rtcSetSceneFlags(impl->scene, RTC_SCENE_FLAG_ROBUST);
  impl->quality = resolveBuildQuality(options.quality, options.expected_rays, model.triangles.size());
  const RTCBuildQuality q = impl->quality == BuildQuality::kLow    ? RTC_BUILD_QUALITY_LOW
                            : impl->quality == BuildQuality::kHigh ? RTC_BUILD_QUALITY_HIGH
                                                                   : RTC_BUILD_QUALITY_MEDIUM;
  rtcSetSceneBuildQuality(impl->scene, q);
  RTCGeometry g = rtcNewGeometry(impl->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  rtcSetGeometryBuildQuality(g, q);
  rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, impl->vertices.data(), 0,
                             3 * sizeof(float), model.vertices.size());
  rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, model.triangles.data(), 0,
                             sizeof(model.triangles[0]), model.triangles.size());
  rtcCommitGeometry(g);
  rtcAttachGeometry(impl->scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(impl->scene);
  impl->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  RayScene s;
  s.impl_ = impl;
  return s;
}

const Model* RayScene::model() const { return impl_ ? impl_->model : nullptr; }
BuildQuality RayScene::quality() const { return impl_ ? impl_->quality : BuildQuality::kLow; }
double RayScene::buildSeconds() const { return impl_ ? impl_->seconds : 0.0; }
void* RayScene::nativeScene() const { return impl_ ? impl_->scene : nullptr; }

RayHit RayScene::intersect(const Ray& ray) const {
  RayHit out;
  if (!impl_) return out;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh{};
  rh.ray.org_x = ray.origin.x;
  rh.ray.org_y = ray.origin.y;
  rh.ray.org_z = ray.origin.z;
  rh.ray.dir_x = ray.direction.x;
  rh.ray.dir_y = ray.direction.y;
  rh.ray.dir_z = ray.direction.z;
  rh.ray.tnear = ray.t_near;
  rh.ray.tfar = ray.t_far;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return out;
  out.t = rh.ray.tfar;
  out.triangle = rh.hit.primID;
  out.u = rh.hit.u;
  out.v = rh.hit.v;
  out.normal = {rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z};
  return out;
}

bool RayScene::occluded(const Ray& ray) const {
  if (!impl_) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay r{};
  r.org_x = ray.origin.x;
  r.org_y = ray.origin.y;
  r.org_z = ray.origin.z;
  r.dir_x = ray.direction.x;
  r.dir_y = ray.direction.y;
  r.dir_z = ray.direction.z;
  r.tnear = ray.t_near;
  r.tfar = ray.t_far;
  r.mask = 0xFFFFFFFFu;
  rtcOccluded1(impl_->scene, &context, &r);
  return r.tfar < 0;
}

void RayScene::intersect(std::span<const Ray> rays, std::span<RayHit> hits) const {
  for (size_t i = 0; i < rays.size() && i < hits.size(); ++i) hits[i] = intersect(rays[i]);
}

bool RayScene::inside(const Vec3& point) const {
  int in = 0, votes = 0;
  for (int i = 0; i < kInsideRays; ++i) {
    const double z = 1 - (2.0 * i + 1) / kInsideRays, r = std::sqrt(1 - z * z), phi = 2.399963 * i;
    const Vec3 d{r * std::cos(phi), r * std::sin(phi), z};
    const RayHit h = intersect(Ray{Vec3f::from(point), Vec3f::from(d)});
    if (!h.hit()) continue;
    ++votes;
    if (dot(h.normal.toDouble(), d) > 0) ++in;
  }
  return votes > 0 && 2 * in > kInsideRays;
}

}  // namespace bwthumb::engine
