// SPDX-License-Identifier: GPL-3.0-or-later
// Camera placement and image-window fitting (paper §5.2: viewing distance 5.0, 60° field of view).
#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "bwthumb/core/camera.h"

namespace bwthumb::engine {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

// Maps a direction of the upright frame (+Y up) to model space. For UpAxis::kZ the upright frame is
// the model rotated by -90° about X ((x, y, z) -> (x, z, -y): +Z up, the Z-up front -Y becomes +Z),
// so its inverse (x, y, z) -> (x, -z, y) takes camera vectors back into model space.
// With an UprightFrame its axes are the images of the upright +X, +Y and +Z.
Vec3 uprightToModel(const Vec3& v, const ViewParams& view) {
  if (view.frame) return view.frame->right * v.x + view.frame->up * v.y + view.frame->front * v.z;
  return view.up == UpAxis::kZ ? Vec3{v.x, -v.z, v.y} : v;
}

// The camera's axes for the view's angles (roll included); eye, window and size left unset.
Camera orient(const ViewParams& view) {
  Camera cam;
  cam.projection = view.projection;
  // Upright frame: camera on the unit sphere at (azimuth, elevation), +Y up. `right` comes from the
  // azimuth alone so that elevations of ±90° (and beyond) stay well defined.
  const double az = view.azimuth_deg * kDegToRad, el = view.elevation_deg * kDegToRad;
  const Vec3 toward_eye{std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az)};
  const Vec3 forward = -toward_eye;
  const Vec3 right0{std::cos(az), 0, -std::sin(az)};
  const Vec3 up0 = cross(right0, forward);
  // Roll turns the image content clockwise: the rolled image +x leans towards the unrolled up.
  const double roll = view.roll_deg * kDegToRad, cr = std::cos(roll), sr = std::sin(roll);
  const Vec3 right = right0 * cr + up0 * sr;
  const Vec3 up = up0 * cr - right0 * sr;

  cam.forward = normalize(uprightToModel(forward, view));
  cam.right = normalize(uprightToModel(right, view));
  cam.up = normalize(uprightToModel(up, view));
  cam.world_up = normalize(uprightToModel(Vec3{0, 1, 0}, view));
  return cam;
}

Error invalid(const std::string& what) {
  return makeError(ErrorCode::kInvalidParameter, "invalid view parameter: " + what,
                   "makeCamera: " + what);
}

}  // namespace

void Camera::ray(double px, double py, Vec3* origin, Vec3* direction) const {
  const double x = x0 + px / width * (x1 - x0);
  const double y = y1 - py / height * (y1 - y0);
  if (projection == Projection::kPerspective) {
    *origin = eye;
    *direction = normalize(forward + right * x + up * y);
  } else {
    *origin = eye + right * x + up * y;
    *direction = forward;
  }
}

bool Camera::project(const Vec3& p, double* px, double* py) const {
  const Vec3 v = p - eye;
  const double z = dot(v, forward);
  double x = dot(v, right), y = dot(v, up);
  if (projection == Projection::kPerspective) {
    if (!(z > 0)) return false;
    x /= z;
    y /= z;
  } else if (z < 0) {
    return false;
  }
  *px = (x - x0) / (x1 - x0) * width;
  *py = (y1 - y) / (y1 - y0) * height;
  return true;
}

Result<Camera> makeCamera(const ViewParams& view, const Model& model, int width, int height) {
  if (!std::isfinite(view.azimuth_deg) || !std::isfinite(view.elevation_deg) ||
      !std::isfinite(view.roll_deg))
    return invalid("angles must be finite");
  if (width <= 0 || height <= 0) return invalid("image size must be positive");
  if (width > kMaxRenderSide || height > kMaxRenderSide)
    return makeError(ErrorCode::kTooManyPixels, "render resolution too large",
                     "makeCamera: " + std::to_string(width) + "x" + std::to_string(height));
  if (!std::isfinite(view.margin) || view.margin < 0 || view.margin > 0.45)
    return invalid("margin must be in [0, 0.45]");
  if (!std::isfinite(view.fov_deg) || view.fov_deg <= 0 || view.fov_deg > 170)
    return invalid("field of view must be in (0, 170] degrees");
  if (!std::isfinite(view.distance) || view.distance <= 0)
    return invalid("distance must be positive");
  if (model.vertices.empty())
    return makeError(ErrorCode::kEmptyScene, "the model has no geometry", "makeCamera: no vertices");

  if (!view.resolved())
    return invalid("the view's automatic angles or up axis are not resolved (resolveView)");
  if (view.frame && !(view.frame->scale > 0 && std::isfinite(view.frame->scale)))
    return invalid("the upright frame's scale must be positive");

  const Vec3 center = view.frame ? view.frame->center : Vec3{};
  const double unit = view.frame ? view.frame->scale : 1.0;
  double radius = 0;  // bounding sphere about the look-at point, in units of `unit`
  for (const Vec3f& v : model.vertices) radius = std::max(radius, length(v.toDouble() - center));
  radius /= unit;

  Camera cam = orient(view);
  cam.width = width;
  cam.height = height;

  double eye_distance = view.distance;
  if (view.projection == Projection::kPerspective) {
    if (!(view.distance > radius * 1.001))
      return invalid("distance must put the whole model in front of the eye");
  } else if (!(eye_distance > radius * 1.001)) {
    // An orthographic image does not depend on the distance; only keep the eye plane in front.
    eye_distance = radius * 1.001 + 1.0;
  }
  cam.eye = center - cam.forward * (eye_distance * unit);

  // Bounds of the projected vertices on the unit-distance plane (perspective) or the eye plane
  // (orthographic). All vertices, always: O(V) and far cheaper than the BVH build.
  double bx0 = INFINITY, bx1 = -INFINITY, by0 = INFINITY, by1 = -INFINITY;
  for (const Vec3f& vf : model.vertices) {
    const Vec3 v = vf.toDouble() - cam.eye;
    double x = dot(v, cam.right), y = dot(v, cam.up);
    if (view.projection == Projection::kPerspective) {
      const double z = dot(v, cam.forward);  // > 0: distance > radius
      x /= z;
      y /= z;
    }
    bx0 = std::min(bx0, x);
    bx1 = std::max(bx1, x);
    by0 = std::min(by0, y);
    by1 = std::max(by1, y);
  }

  // Window units per pixel so that the bounds fit inside the image minus the margin on each side.
  const double margin_px = view.margin * std::min(width, height);
  const double avail_w = width - 2 * margin_px, avail_h = height - 2 * margin_px;
  double scale = std::max((bx1 - bx0) / avail_w, (by1 - by0) / avail_h);
  if (!(scale > 0) || !std::isfinite(scale)) {
    // Everything projects to one point (not produced by buildModel); frame a tiny window.
    scale = 1e-9 * std::max(1.0, eye_distance * unit);
  }
  double cx = 0.5 * (bx0 + bx1), cy = 0.5 * (by0 + by1);

  if (view.projection == Projection::kPerspective) {
    // The window is an off-axis sub-rectangle of the frustum: clamp its size and position to it.
    const double half_h = std::tan(0.5 * view.fov_deg * kDegToRad);
    const double half_w = half_h * width / height;
    scale = std::min(scale, 2 * half_h / height);
    const double wx = 0.5 * scale * width, wy = 0.5 * scale * height;
    cx = std::clamp(cx, -half_w + wx, half_w - wx);
    cy = std::clamp(cy, -half_h + wy, half_h - wy);
  }
  cam.x0 = cx - 0.5 * scale * width;
  cam.x1 = cx + 0.5 * scale * width;
  cam.y0 = cy - 0.5 * scale * height;
  cam.y1 = cy + 0.5 * scale * height;
  return cam;
}

Camera sphereCamera(const ViewParams& view, double radius, int width, int height) {
  const Vec3 center = view.frame ? view.frame->center : Vec3{};
  const double unit = view.frame ? view.frame->scale : 1.0;
  Camera cam = orient(view);
  cam.width = width;
  cam.height = height;
  double half;  // half the window's shorter side
  if (view.projection == Projection::kPerspective) {
    const double d = view.distance * unit;
    cam.eye = center - cam.forward * d;
    half = std::tan(std::asin(std::min(radius / d, 0.999)));
  } else {
    cam.eye = center - cam.forward * (radius * 1.001 + unit);
    half = radius;
  }
  const double per_px = 2 * half / std::min(width, height);
  cam.x0 = -0.5 * per_px * width;
  cam.x1 = 0.5 * per_px * width;
  cam.y0 = -0.5 * per_px * height;
  cam.y1 = 0.5 * per_px * height;
  return cam;
}

}  // namespace bwthumb::engine
