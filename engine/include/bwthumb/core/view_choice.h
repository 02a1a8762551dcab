// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `view_choice`: view=auto and up=auto (issue #14; docs/decisions/camera-render.md
// D-camera-7..9). Both work on the Prepared model and its one Embree scene; neither builds a second
// BVH nor reads the style.
//
//   up=auto    detectUpright: the most stable resting pose among the ± principal axes of the surface
//              and the normals of its largest planar faces (tipping angle of the centre of mass over
//              the convex hull of the support), then a horizontal frame from the same geometry, so
//              that a model rotated in its file gets the same frame.
//   view=auto  chooseView: every candidate (azimuth, elevation) on the upper hemisphere is cast at
//              low resolution through the scene and scored (ViewScore); the best wins, ties go to
//              the default three-quarter view.
#pragma once

#include <string>
#include <vector>

#include "bwthumb/core/camera.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/model_format.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

struct UprightOptions {
  // Vertices within this fraction of the model's longest side above the lowest one touch the
  // ground (the support whose convex hull the centre of mass must stay over).
  double support_band = 0.01;
  // Planar faces whose normals become candidate up directions: triangles whose normals agree
  // within planar_cos, at most max_planar clusters of at least planar_min_share of the area.
  double planar_cos = 0.9994;  // 2°
  unsigned max_planar = 6;
  double planar_min_share = 0.02;
  // Poses whose tipping angles differ by less than this (radians) tie; the earlier candidate wins
  // (the principal axes by increasing variance, then the planar faces by decreasing area).
  double tie_rad = 0.02;
  // Horizontal axes: the larger principal axis when the two horizontal variances differ by more
  // than this ratio, else the normal of the largest vertical planar face (if any).
  double distinct_variance = 1.15;
};

struct UprightReport {
  UprightFrame frame;
  double tipping_deg = 0;  // of the chosen pose
  int candidates = 0;
};

// Fails with kEmptyScene for a model without triangles of positive area.
Result<UprightReport> detectUpright(const Model& model, const UprightOptions& options = {});

// The frame of a fixed up axis (kY or kZ): what makeCamera does without a frame, as a frame.
UprightFrame fixedFrame(UpAxis up);

struct ViewChoiceOptions {
  // Candidates: every azimuth by every elevation (degrees, upright frame). The first of each
  // list is the default view (ViewParams' 35°, 25°) towards which ties go.
  std::vector<double> azimuths{35, 80, 125, 170, 215, 260, 305, 350};
  std::vector<double> elevations{25, 10, 40, 55};
  int side = 32;  // square low-resolution cast per candidate, pixels
  // A part is large when its surface area is at least this share of the model's (at most
  // max_parts parts, largest first); a large part is flat when its OBB's smallest side is under
  // flat_ratio times its largest and its middle side over twice flat_ratio times its largest.
  double large_part_share = 0.01;
  unsigned max_parts = 64;
  double flat_ratio = 0.12;
  // Score weights (ViewScore::total) and the tie tolerance on the total.
  double w_area = 1.0, w_parts = 1.0, w_complexity = 0.5;
  double w_grazing = 1.0, w_edge_on = 1.0, w_underside = 0.5;
  double tie = 0.1;
};

// One candidate's terms, each in [0, 1]; total = w_area area + w_parts parts + w_complexity
// complexity - w_grazing grazing - w_edge_on edge_on - w_underside underside.
struct ViewScore {
  double azimuth_deg = 0, elevation_deg = 0;
  double area = 0;        // hit pixels / the most of any candidate (projected area, one scale)
  double parts = 0;       // area-weighted mean over large parts of pixels / that part's most
  double complexity = 0;  // (silhouette + part-boundary pixel edges) / sqrt(hit pixels), / most
  double grazing = 0;     // share of hit pixels seen within 15° of edge-on
  double edge_on = 0;     // area share of large flat parts seen within 20° of edge-on (weighted)
  double underside = 0;   // share of hit pixels whose visible side faces down (normal.up < -0.3)
  double total = 0;
};

struct ViewChoice {
  double azimuth_deg = 0, elevation_deg = 0;
  bool auto_view = false, auto_up = false;
  Vec3 up;                  // the upright up direction in the file's axes
  std::string up_name;      // "+y", "-z", ...: the axis within 1° of `up`, else "auto"
  double tipping_deg = 0;   // up=auto: the resting pose's tipping angle
  std::vector<ViewScore> scores;  // view=auto: every candidate, in candidate order
  double ms = 0;
};

// Resolves view.up (kFromFormat: zUpByConvention(format) ? kZ : kY; kAuto: detectUpright) and the
// automatic angles (chooseView over `scene`), returning a view for which view.resolved() holds.
// An explicit angle (auto_* false) restricts its candidates to itself. Deterministic: the same
// model, scene quality and options give the same choice on every thread count. Fails like
// detectUpright, with kEmptyScene when no candidate sees the model, kDeadlineExceeded.
Result<ViewParams> resolveView(const Model& model, ModelFormat format, const RayScene& scene,
                               const ViewParams& view, const ViewChoiceOptions& options,
                               const Deadline& deadline, ViewChoice* choice = nullptr);

// "+x" .. "-z" for a unit direction within 1° of an axis, else "auto".
std::string axisName(const Vec3& direction);

}  // namespace bwthumb::engine
