// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `camera`: the view around the normalised model and the camera fitted to it (paper §5.2:
// viewing distance 5.0, 60° field of view). Decisions: docs/decisions/camera-render.md.
#pragma once

#include <optional>

#include "bwthumb/core/geometry.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

enum class Projection { kPerspective, kOrthographic };
// glTF is +Y up; kZ rotates Z-up exports so +Z is up. kFromFormat and kAuto are resolved by
// resolveView (view_choice.h) into kY/kZ (the format's convention, zUpByConvention) or an
// UprightFrame detected from the geometry; makeCamera rejects them unresolved.
enum class UpAxis { kY, kZ, kFromFormat, kAuto };

// An upright frame in normalised model space (resolveView for UpAxis::kAuto): orthonormal,
// right-handed axes (right x up = front), and the box of the model in those axes: its centre and
// half its longest side, so that the camera stands as it would before a model normalised in the
// upright frame (paper §5.1: longest side spans [-1, 1]) whatever the file's orientation.
struct UprightFrame {
  Vec3 right{1, 0, 0}, up{0, 1, 0}, front{0, 0, 1};
  Vec3 center;
  double scale = 1.0;
};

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
  // view=auto (resolveView): choose azimuth and/or elevation from the candidates of
  // ViewChoiceOptions; the angle not chosen automatically is taken from above.
  bool auto_azimuth = false, auto_elevation = false;
  // When set, the upright frame replaces `up` (resolveView sets it for UpAxis::kAuto).
  std::optional<UprightFrame> frame;

  bool resolved() const {
    return !auto_azimuth && !auto_elevation &&
           (frame || up == UpAxis::kY || up == UpAxis::kZ);
  }
};

// A pinhole or orthographic camera whose image window is fitted to the model so that it fills
// width x height pixels with the margin. Pixel (0,0) is the top-left; pixel centres at +0.5.
struct Camera {
  Projection projection = Projection::kPerspective;
  Vec3 eye;       // perspective: the centre of projection; orthographic: a point on the near plane
  Vec3 forward;   // unit view direction
  Vec3 right;     // unit, image +x
  Vec3 up;        // unit, image -y (rows grow downwards)
  Vec3 world_up{0, 1, 0};  // unit, the upright frame's up in model space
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

// Fits the camera to the model (docs/decisions/camera-render.md D-camera-2): the eye looks at the
// origin from `distance` (perspective) and the image window is the sub-rectangle of the fov_deg
// frustum (perspective) or the world-unit rectangle (orthographic) that holds the projection of
// every model vertex, centred, with `margin` free on each side, at the aspect ratio of width x
// height. Fails with kInvalidParameter for non-finite or out-of-range view values (fov_deg outside
// (0, 170], margin outside [0, 0.45], a perspective distance that does not put the whole model in
// front of the eye) or a non-positive size; kTooManyPixels when a side exceeds kMaxRenderSide;
// kEmptyScene for a model without vertices. With view.frame the eye looks at frame->center from
// distance * frame->scale. Fails with kInvalidParameter for an unresolved view (!view.resolved()).
Result<Camera> makeCamera(const ViewParams& view, const Model& model, int width, int height);

// The camera of `view` whose window holds the sphere of `radius` about the look-at point (the
// origin, or view.frame->center; radius in model units), square pixels, no margin: every candidate
// view of resolveView sees the model at one scale. view must be resolved and valid for makeCamera.
Camera sphereCamera(const ViewParams& view, double radius, int width, int height);

}  // namespace bwthumb::engine
