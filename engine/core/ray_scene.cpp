// SPDX-License-Identifier: GPL-3.0-or-later
// The ray scene (one Embree 3 BVH per Model, shared by every style) and the face-ID render buffers
// cast through it (paper §5.2: "render the 3D shape into a 2D image while recording triangle face
// ID in the frame buffer").
//
// Build quality, measured with tests/bench/render_bench.cpp (Release, Embree 3.13.5 + TBB, AVX-512
// host with 2 cores shared with other jobs, load average 5-7, so wall times are inflated and noisy;
// medians of 3, main-thread CPU time of the single-thread runs in brackets). Cylinder fields,
// default view (35°, 25°), one primary ray per pixel:
//
//   model / image        quality   build ms     trace ms     total wall ms (1-thread CPU ms)
//   102k tris / 1600^2   LOW          21           307          328 (150)
//   102k tris / 1600^2   MEDIUM       67           200          266 (129)
//   1.0M tris / 1600^2   LOW         301           741         1259 (416)
//   1.0M tris / 1600^2   MEDIUM      865           523         1387 (456)
//   102k tris / 1024^2   LOW / MED    22 / 57      166 / 96     CPU 75 / 75
//   102k tris / 256^2    LOW / MED    18 / 57       23 / 13     CPU 16 / 33
//   BVH build alone, 1 thread: 102k LOW 8 ms, MEDIUM 50 ms; 1M LOW 145 ms, MEDIUM 609 ms.
//
// MEDIUM's SAH build costs 3-6x LOW's Morton build and makes rays ~1.5x faster, so it wins only
// with many rays per triangle: crossover near 10 pixels per triangle. BuildQuality::kAuto therefore
// takes MEDIUM at >= 16 pixels per triangle (100k at 1600^2: 25) and LOW below (1M at 1600^2: 2.6).
#include "bwthumb/core/ray_scene.h"

#include <embree3/rtcore.h>
#include <tbb/info.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cassert>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <new>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "bands.h"
#include "bwthumb/core/render.h"
#include "ray_scene_internal.h"

namespace bwthumb::engine {
namespace {

using SteadyClock = std::chrono::steady_clock;

// Packet geometry: 8 rays over a 4x2 pixel tile; rows are handed out to threads in bands.
constexpr int kTileW = 4, kTileH = 2;
constexpr int kBandRows = 16;  // multiple of kTileH; the deadline is checked once per band

RTCBuildQuality toEmbree(BuildQuality q) {
  switch (q) {
    case BuildQuality::kAuto:  // resolved by the caller; MEDIUM is the safe middle
    case BuildQuality::kMedium:
      return RTC_BUILD_QUALITY_MEDIUM;
    case BuildQuality::kLow:
      return RTC_BUILD_QUALITY_LOW;
    case BuildQuality::kHigh:
      return RTC_BUILD_QUALITY_HIGH;
  }
  return RTC_BUILD_QUALITY_MEDIUM;
}

double secondsSince(SteadyClock::time_point t0) {
  return std::chrono::duration<double>(SteadyClock::now() - t0).count();
}

// Per-thread ray setup in float: the camera basis and window mapping, with perspective directions
// left unnormalised (forward component 1) so that Embree's t is the linear depth directly.
struct RayGen {
  bool perspective = true;
  float ex, ey, ez, fx, fy, fz, rx, ry, rz, ux, uy, uz;
  double x0, sx, y1, sy;  // window coordinate = x0 + (px) * sx, y1 - (py) * sy

  explicit RayGen(const Camera& c)
      : perspective(c.projection == Projection::kPerspective),
        ex(float(c.eye.x)),
        ey(float(c.eye.y)),
        ez(float(c.eye.z)),
        fx(float(c.forward.x)),
        fy(float(c.forward.y)),
        fz(float(c.forward.z)),
        rx(float(c.right.x)),
        ry(float(c.right.y)),
        rz(float(c.right.z)),
        ux(float(c.up.x)),
        uy(float(c.up.y)),
        uz(float(c.up.z)),
        x0(c.x0),
        sx((c.x1 - c.x0) / c.width),
        y1(c.y1),
        sy((c.y1 - c.y0) / c.height) {}
};

// The packet fields Embree never writes, set once per thread: perspective origins (the eye),
// tnear, time, mask, id, flags and instID.
void initPacket(const RayGen& g, RTCRayHit8& rh) {
  for (int lane = 0; lane < 8; ++lane) {
    rh.ray.org_x[lane] = g.ex;
    rh.ray.org_y[lane] = g.ey;
    rh.ray.org_z[lane] = g.ez;
    rh.ray.tnear[lane] = 0.0f;
    rh.ray.time[lane] = 0.0f;
    rh.ray.mask[lane] = 0xFFFFFFFFu;
    rh.ray.id[lane] = 0;
    rh.ray.flags[lane] = 0;
    rh.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
  }
}

// Aims the packet at the 4x2 pixel tile with top-left pixel (tx, ty): lane l is pixel
// (tx + l % 4, ty + l / 4), through its centre. Lanes past the image edge get the continued
// window coordinates (finite) and are masked off by the caller.
void aimPacket(const RayGen& g, int tx, int ty, RTCRayHit8& rh) {
  float xs[kTileW], ys[kTileH];
  for (int c = 0; c < kTileW; ++c) xs[c] = static_cast<float>(g.x0 + (tx + c + 0.5) * g.sx);
  for (int r = 0; r < kTileH; ++r) ys[r] = static_cast<float>(g.y1 - (ty + r + 0.5) * g.sy);
  for (int lane = 0; lane < 8; ++lane) {
    const float x = xs[lane % kTileW], y = ys[lane / kTileW];
    if (g.perspective) {
      rh.ray.dir_x[lane] = g.fx + g.rx * x + g.ux * y;
      rh.ray.dir_y[lane] = g.fy + g.ry * x + g.uy * y;
      rh.ray.dir_z[lane] = g.fz + g.rz * x + g.uz * y;
    } else {
      rh.ray.org_x[lane] = g.ex + g.rx * x + g.ux * y;
      rh.ray.org_y[lane] = g.ey + g.ry * x + g.uy * y;
      rh.ray.org_z[lane] = g.ez + g.rz * x + g.uz * y;
      rh.ray.dir_x[lane] = g.fx;
      rh.ray.dir_y[lane] = g.fy;
      rh.ray.dir_z[lane] = g.fz;
    }
    rh.ray.tfar[lane] = std::numeric_limits<float>::infinity();
    rh.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID[lane] = RTC_INVALID_GEOMETRY_ID;
  }
}

// Single-ray fallback for Embree builds without packet support.
void intersectLane(RTCScene scene, RTCIntersectContext* context, RTCRayHit8& rh, int lane) {
  RTCRayHit one;
  one.ray.org_x = rh.ray.org_x[lane];
  one.ray.org_y = rh.ray.org_y[lane];
  one.ray.org_z = rh.ray.org_z[lane];
  one.ray.dir_x = rh.ray.dir_x[lane];
  one.ray.dir_y = rh.ray.dir_y[lane];
  one.ray.dir_z = rh.ray.dir_z[lane];
  one.ray.tnear = rh.ray.tnear[lane];
  one.ray.tfar = rh.ray.tfar[lane];
  one.ray.time = 0.0f;
  one.ray.mask = 0xFFFFFFFFu;
  one.ray.id = 0;
  one.ray.flags = 0;
  one.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  one.hit.primID = RTC_INVALID_GEOMETRY_ID;
  one.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene, context, &one);
  rh.ray.tfar[lane] = one.ray.tfar;
  rh.hit.geomID[lane] = one.hit.geomID;
  rh.hit.primID[lane] = one.hit.primID;
  rh.hit.Ng_x[lane] = one.hit.Ng_x;
  rh.hit.Ng_y[lane] = one.hit.Ng_y;
  rh.hit.Ng_z[lane] = one.hit.Ng_z;
}

struct TraceJob {
  const Model* model;
  const Camera* camera;
  RTCScene scene;
  RenderBuffers* out;
  const Deadline* deadline;
  bool packets = true;  // the Embree build has ray packets/streams (rtcIntersect8 works)
  bool normals = true;  // fill RenderBuffers::normal
  // Pixel rectangle [x0, x1) x [y0, y1) that can contain the model (its projected bounds); rays
  // are cast only there, everything outside stays background.
  int x0 = 0, x1 = 0, y0 = 0, y1 = 0;
  std::atomic<int> next_band{0};
  std::atomic<bool> expired{false};
  std::atomic<uint64_t> hits{0};
};

void traceBands(TraceJob& job) {
  const Camera& cam = *job.camera;
  const Model& model = *job.model;
  RenderBuffers& out = *job.out;
  const RayGen gen(cam);
  const Vec3 forward = cam.forward;
  const int bands = (job.y1 - job.y0 + kBandRows - 1) / kBandRows;
  uint64_t hits = 0;

  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(32) RTCRayHit8 rh;
  alignas(32) int valid[8];
  initPacket(gen, rh);

  for (;;) {
    if (job.expired.load(std::memory_order_relaxed)) break;
    const int band = job.next_band.fetch_add(1, std::memory_order_relaxed);
    if (band >= bands) break;
    if (job.deadline->expired()) {
      job.expired.store(true, std::memory_order_relaxed);
      break;
    }
    const int row_end = std::min(job.y1, job.y0 + (band + 1) * kBandRows);
    for (int ty = job.y0 + band * kBandRows; ty < row_end; ty += kTileH) {
      for (int tx = job.x0; tx < job.x1; tx += kTileW) {
        for (int lane = 0; lane < 8; ++lane)
          valid[lane] = tx + lane % kTileW < job.x1 && ty + lane / kTileW < row_end ? -1 : 0;
        aimPacket(gen, tx, ty, rh);
        if (job.packets) {
          rtcIntersect8(valid, job.scene, &context, &rh);
        } else {
          for (int lane = 0; lane < 8; ++lane)
            if (valid[lane]) intersectLane(job.scene, &context, rh, lane);
        }
        for (int lane = 0; lane < 8; ++lane) {
          if (!valid[lane] || rh.hit.geomID[lane] == RTC_INVALID_GEOMETRY_ID) continue;
          const int px = tx + lane % kTileW, py = ty + lane / kTileW;
          const size_t i = static_cast<size_t>(py) * cam.width + px;
          const uint32_t prim = rh.hit.primID[lane];
          const Vec3 dir{rh.ray.dir_x[lane], rh.ray.dir_y[lane], rh.ray.dir_z[lane]};
          // Linear depth along `forward` of the hit point org + t*dir.
          const double t = rh.ray.tfar[lane];
          out.triangle[i] = prim;
          out.component[i] = model.triangle_component[prim];
          out.depth[i] = static_cast<float>(gen.perspective ? t * dot(dir, forward) : t);
          if (job.normals) {
            // Embree's Ng is the unnormalised geometric normal (e1 x e2 of its own convention).
            Vec3 n = normalize(Vec3{rh.hit.Ng_x[lane], rh.hit.Ng_y[lane], rh.hit.Ng_z[lane]});
            if (dot(n, dir) > 0) n = -n;
            out.normal[i] = Vec3f::from(n);
          }
          ++hits;
        }
      }
    }
  }
  job.hits.fetch_add(hits, std::memory_order_relaxed);
}

// The pixel rectangle covering the projections of all vertices, one pixel of margin, clipped to
// the image. The whole image when a vertex is behind the eye (the projection is then unbounded).
void projectedBounds(const Model& model, const Camera& cam, int* x0, int* x1, int* y0, int* y1) {
  *x0 = 0, *x1 = cam.width, *y0 = 0, *y1 = cam.height;
  double lo_x = std::numeric_limits<double>::infinity(), lo_y = lo_x, hi_x = -lo_x, hi_y = -lo_x;
  for (const auto& v : model.vertices) {
    double px, py;
    if (!cam.project(v.toDouble(), &px, &py) || !std::isfinite(px) || !std::isfinite(py)) return;
    lo_x = std::min(lo_x, px), hi_x = std::max(hi_x, px);
    lo_y = std::min(lo_y, py), hi_y = std::max(hi_y, py);
  }
  if (!(lo_x <= hi_x)) return;
  auto clampTo = [](double v, int hi) {
    return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(hi)));
  };
  *x0 = clampTo(std::floor(lo_x) - 1, cam.width), *x1 = clampTo(std::ceil(hi_x) + 1, cam.width);
  *y0 = clampTo(std::floor(lo_y) - 1, cam.height), *y1 = clampTo(std::ceil(hi_y) + 1, cam.height);
  if (*x0 >= *x1 || *y0 >= *y1) *x0 = *x1 = *y0 = *y1 = 0;  // nothing projects into the image
}

}  // namespace

void EmbreeErrorSink::report(RTCError code, const char* text) {
  std::lock_guard lock(mutex);
  if (failed) return;  // keep the first error
  failed = true;
  message = "embree error " + std::to_string(static_cast<int>(code)) + ": " + (text ? text : "");
}

namespace {

void onEmbreeError(void* user, RTCError code, const char* text) {
  static_cast<EmbreeErrorSink*>(user)->report(code, text);
}

Error embreeError(const EmbreeErrorSink& sink, const char* where) {
  return makeError(ErrorCode::kInternal, "internal rendering error",
                   std::string("RayScene: ") + where + ": " + sink.text());
}

RTCRay toEmbree(const Ray& r) {
  RTCRay ray;
  ray.org_x = r.origin.x;
  ray.org_y = r.origin.y;
  ray.org_z = r.origin.z;
  ray.dir_x = r.direction.x;
  ray.dir_y = r.direction.y;
  ray.dir_z = r.direction.z;
  ray.tnear = r.t_near;
  ray.tfar = r.t_far;
  ray.time = 0.0f;
  ray.mask = 0xFFFFFFFFu;
  ray.id = 0;
  ray.flags = 0;
  return ray;
}

// The hit's geometric normal from the model's own corners (independent of Embree's convention).
Vec3f cornerNormal(const Model& model, uint32_t triangle) {
  const auto& t = model.triangles[triangle];
  const Vec3 p0 = model.vertices[t[0]].toDouble(), p1 = model.vertices[t[1]].toDouble(),
             p2 = model.vertices[t[2]].toDouble();
  return Vec3f::from(cross(p1 - p0, p2 - p0));
}

// Deterministic, roughly uniform directions (spherical Fibonacci), slightly irrational so that
// none is parallel to an axis-aligned face or edge of a synthetic model.
std::array<Vec3f, RayScene::kInsideRays> insideDirections() {
  std::array<Vec3f, RayScene::kInsideRays> dirs{};
  const double golden = 2.399963229728653;  // pi * (3 - sqrt(5))
  for (int i = 0; i < RayScene::kInsideRays; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / RayScene::kInsideRays;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden * i + 0.1234;
    dirs[i] = Vec3f::from(Vec3{r * std::cos(phi), r * std::sin(phi), z});
  }
  return dirs;
}

}  // namespace

RayScene::Impl::~Impl() {
  if (scene) rtcReleaseScene(scene);
  if (device) rtcReleaseDevice(device);
}

BuildQuality resolveBuildQuality(BuildQuality requested, size_t rays, size_t triangles) {
  if (requested != BuildQuality::kAuto) return requested;
  return static_cast<double>(rays) >= kAutoMediumRaysPerTriangle * static_cast<double>(triangles)
             ? BuildQuality::kMedium
             : BuildQuality::kLow;
}

Result<RayScene> RayScene::build(const Model& model, const RaySceneOptions& options,
                                 const Deadline& deadline) {
  if (model.triangles.empty() || model.vertices.empty())
    return makeError(ErrorCode::kEmptyScene, "the model has no geometry", "RayScene: no triangles");
  // Embree does not check indices: refuse a Model that would make it read out of bounds.
  const auto vertex_count = static_cast<uint32_t>(model.vertices.size());
  bool consistent = model.triangle_component.size() == model.triangles.size() &&
                    model.vertices.size() < std::numeric_limits<uint32_t>::max();
  for (const auto& tri : model.triangles)
    consistent =
        consistent && tri[0] < vertex_count && tri[1] < vertex_count && tri[2] < vertex_count;
  if (!consistent)
    return makeError(ErrorCode::kInternal, "internal rendering error",
                     "RayScene: inconsistent model arrays");
  if (deadline.expired())
    return makeError(ErrorCode::kDeadlineExceeded, "the job took too long",
                     "RayScene: deadline passed before the build");

  const auto t_build = SteadyClock::now();
  auto impl = std::make_shared<Impl>();
  impl->model = &model;
  impl->quality =
      resolveBuildQuality(options.quality, options.expected_rays, model.triangles.size());
  try {
    impl->vertices.resize(model.vertices.size() * 3 + 4, 0.0f);
  } catch (const std::bad_alloc&) {
    return makeError(ErrorCode::kInternal, "internal rendering error",
                     "RayScene: out of memory allocating vertices");
  }
  for (size_t v = 0; v < model.vertices.size(); ++v) {
    impl->vertices[3 * v] = model.vertices[v].x;
    impl->vertices[3 * v + 1] = model.vertices[v].y;
    impl->vertices[3 * v + 2] = model.vertices[v].z;
  }

  // Default device configuration on purpose: Embree's "threads=N" sets a process-wide TBB
  // global_control, so per-call thread limits are applied with a task_arena around the build.
  impl->device = rtcNewDevice(nullptr);
  if (!impl->device)
    return makeError(ErrorCode::kInternal, "internal rendering error",
                     "RayScene: rtcNewDevice failed with error " +
                         std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))));
  rtcSetDeviceErrorFunction(impl->device, onEmbreeError, &impl->sink);
  impl->scene = rtcNewScene(impl->device);
  if (!impl->scene || impl->sink.hasFailed()) return embreeError(impl->sink, "rtcNewScene");
  // Robust traversal: watertight edges, so no pixel leaks between triangles sharing an edge. Large
  // models also get the compact BVH layout (RaySceneOptions::compact_bvh_min_triangles).
  const bool compact = model.triangles.size() >= options.compact_bvh_min_triangles;
  rtcSetSceneFlags(impl->scene, compact ? RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_COMPACT
                                        : RTC_SCENE_FLAG_ROBUST);
  const RTCBuildQuality quality = toEmbree(impl->quality);
  rtcSetSceneBuildQuality(impl->scene, quality);
  RTCGeometry geometry = rtcNewGeometry(impl->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  if (!geometry || impl->sink.hasFailed()) return embreeError(impl->sink, "rtcNewGeometry");
  rtcSetGeometryBuildQuality(geometry, quality);
  rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                             impl->vertices.data(), 0, 3 * sizeof(float), model.vertices.size());
  rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                             model.triangles.data(), 0, sizeof(model.triangles[0]),
                             model.triangles.size());
  rtcCommitGeometry(geometry);
  const unsigned geom_id = rtcAttachGeometry(impl->scene, geometry);
  rtcReleaseGeometry(geometry);  // the scene holds it
  if (impl->sink.hasFailed() || geom_id != 0) return embreeError(impl->sink, "geometry setup");

  const unsigned threads = resolveThreads(options.threads);
  // More arena slots than TBB's default concurrency only makes TBB print a warning.
  tbb::task_arena arena(std::min(static_cast<int>(threads), tbb::info::default_concurrency()));
  arena.execute([&] { rtcCommitScene(impl->scene); });
  if (impl->sink.hasFailed()) return embreeError(impl->sink, "rtcCommitScene");
  impl->packets = rtcGetDeviceProperty(impl->device, RTC_DEVICE_PROPERTY_RAY_STREAM_SUPPORTED) != 0;
  impl->build_seconds = secondsSince(t_build);
  if (deadline.expired())
    return makeError(ErrorCode::kDeadlineExceeded, "the job took too long",
                     "RayScene: deadline passed during the build");
  RayScene out;
  out.impl_ = std::move(impl);
  return out;
}

const Model* RayScene::model() const {
  return impl_ ? impl_->model : nullptr;
}
BuildQuality RayScene::quality() const {
  return impl_ ? impl_->quality : BuildQuality::kLow;
}
double RayScene::buildSeconds() const {
  return impl_ ? impl_->build_seconds : 0.0;
}

RayHit RayScene::intersect(const Ray& r) const {
  RayHit out;
  if (!impl_) return out;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray = toEmbree(r);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return out;
  out.t = rh.ray.tfar;
  out.triangle = rh.hit.primID;
  out.u = rh.hit.u;
  out.v = rh.hit.v;
  out.normal = cornerNormal(*impl_->model, out.triangle);
  return out;
}

bool RayScene::occluded(const Ray& r) const {
  if (!impl_) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray = toEmbree(r);
  rtcOccluded1(impl_->scene, &context, &ray);
  return ray.tfar == -std::numeric_limits<float>::infinity();  // Embree marks a hit so
}

void RayScene::intersect(std::span<const Ray> rays, std::span<RayHit> hits) const {
  assert(rays.size() == hits.size());
  if (!impl_) {
    for (auto& h : hits) h = RayHit{};
    return;
  }
  if (!impl_->packets) {
    for (size_t i = 0; i < rays.size(); ++i) hits[i] = intersect(rays[i]);
    return;
  }
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  alignas(32) RTCRayHit8 rh;
  alignas(32) int valid[8];
  for (size_t base = 0; base < rays.size(); base += 8) {
    for (int lane = 0; lane < 8; ++lane) {
      const size_t i = base + lane;
      valid[lane] = i < rays.size() ? -1 : 0;
      const Ray& r = i < rays.size() ? rays[i] : rays[base];
      rh.ray.org_x[lane] = r.origin.x;
      rh.ray.org_y[lane] = r.origin.y;
      rh.ray.org_z[lane] = r.origin.z;
      rh.ray.dir_x[lane] = r.direction.x;
      rh.ray.dir_y[lane] = r.direction.y;
      rh.ray.dir_z[lane] = r.direction.z;
      rh.ray.tnear[lane] = r.t_near;
      rh.ray.tfar[lane] = r.t_far;
      rh.ray.time[lane] = 0.0f;
      rh.ray.mask[lane] = 0xFFFFFFFFu;
      rh.ray.id[lane] = 0;
      rh.ray.flags[lane] = 0;
      rh.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.primID[lane] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect8(valid, impl_->scene, &context, &rh);
    for (int lane = 0; lane < 8 && base + lane < rays.size(); ++lane) {
      RayHit& h = hits[base + lane];
      h = RayHit{};
      if (rh.hit.geomID[lane] == RTC_INVALID_GEOMETRY_ID) continue;
      h.t = rh.ray.tfar[lane];
      h.triangle = rh.hit.primID[lane];
      h.u = rh.hit.u[lane];
      h.v = rh.hit.v[lane];
      h.normal = cornerNormal(*impl_->model, h.triangle);
    }
  }
}

bool RayScene::inside(const Vec3& point) const {
  if (!impl_) return false;
  static const auto kDirs = insideDirections();  // constant table, computed once
  int votes = 0;
  for (const Vec3f& d : kDirs) {
    const RayHit h = intersect(Ray{Vec3f::from(point), d});
    if (h.hit() && dot(h.normal.toDouble(), d.toDouble()) > 0) ++votes;
  }
  return 2 * votes > kInsideRays;
}

namespace {

// The camera's image size: positive and at most kMaxRenderSide per side.
Status checkRenderSize(const Camera& camera) {
  if (camera.width <= 0 || camera.height <= 0)
    return makeError(ErrorCode::kInvalidParameter, "render size must be positive",
                     "renderBuffers: camera size not positive");
  if (camera.width > kMaxRenderSide || camera.height > kMaxRenderSide)
    return makeError(
        ErrorCode::kTooManyPixels, "render resolution too large",
        "renderBuffers: " + std::to_string(camera.width) + "x" + std::to_string(camera.height));
  return Ok{};
}

}  // namespace

Result<RenderBuffers> renderBuffers(const Model& model, const Camera& camera,
                                    const RenderOptions& options, const Deadline& deadline) {
  if (auto ok = checkRenderSize(camera); !ok) return std::move(ok).error();
  RaySceneOptions so;
  so.threads = options.threads;
  so.quality = options.build_quality;
  so.expected_rays = static_cast<size_t>(camera.width) * camera.height;
  so.compact_bvh_min_triangles = options.compact_bvh_min_triangles;
  auto scene = RayScene::build(model, so, deadline);
  if (!scene) return std::move(scene).error();
  auto out = renderBuffers(*scene, camera, options, deadline);
  if (out) out->build_seconds = scene->buildSeconds();
  return out;
}

Result<RenderBuffers> renderBuffers(const RayScene& scene, const Camera& camera,
                                    const RenderOptions& options, const Deadline& deadline) {
  if (auto ok = checkRenderSize(camera); !ok) return std::move(ok).error();
  const RayScene::Impl* impl = RaySceneAccess::impl(scene);
  if (!impl)
    return makeError(ErrorCode::kEmptyScene, "the model has no geometry",
                     "renderBuffers: empty ray scene");
  const Model& model = *impl->model;
  if (deadline.expired())
    return makeError(ErrorCode::kDeadlineExceeded, "the job took too long",
                     "renderBuffers: deadline passed after the build");

  const unsigned threads = resolveThreads(options.threads);
  RenderBuffers out;
  try {
    const size_t pixels = static_cast<size_t>(camera.width) * camera.height;
    out.width = camera.width;
    out.height = camera.height;
    out.triangle.assign(pixels, kNoHit);
    out.component.assign(pixels, kNoHit);
    out.depth.assign(pixels, std::numeric_limits<float>::infinity());
    if (options.normals) out.normal.assign(pixels, Vec3f{});
  } catch (const std::bad_alloc&) {
    return makeError(ErrorCode::kInternal, "internal rendering error",
                     "renderBuffers: out of memory allocating buffers");
  }

  const auto t_trace = SteadyClock::now();
  TraceJob job{&model, &camera, impl->scene, &out, &deadline};
  job.normals = options.normals;
  job.packets = impl->packets;
  projectedBounds(model, camera, &job.x0, &job.x1, &job.y0, &job.y1);
  const int bands = std::max(1, (job.y1 - job.y0 + kBandRows - 1) / kBandRows);
  const unsigned workers = std::min<unsigned>(threads, static_cast<unsigned>(bands));
  try {
    std::vector<std::jthread> pool;
    pool.reserve(workers - 1);
    for (unsigned k = 1; k < workers; ++k) pool.emplace_back([&job] { traceBands(job); });
    traceBands(job);
  } catch (const std::system_error& e) {
    // Thread creation failed: the threads that started have been joined by ~jthread.
    return makeError(ErrorCode::kInternal, "internal rendering error",
                     std::string("renderBuffers: cannot start threads: ") + e.what());
  }
  if (impl->sink.hasFailed()) return embreeError(impl->sink, "rtcIntersect8");
  if (job.expired.load())
    return makeError(ErrorCode::kDeadlineExceeded, "the job took too long",
                     "renderBuffers: deadline passed while casting rays");
  out.hit_pixels = job.hits.load();
  out.trace_seconds = secondsSince(t_trace);
  return out;
}

}  // namespace bwthumb::engine
