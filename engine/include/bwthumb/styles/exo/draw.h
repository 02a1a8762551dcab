// SPDX-License-Identifier: GPL-3.0-or-later
// The exoskeleton style, view-dependent half: a scale-aware line drawing of a Network for one
// camera (issue #16 items 5-6). Visibility of every curve sample by an Embree occlusion ray, the
// silhouette outline from a primary-ray mask, hidden curves omitted or dashed, the number of curves
// and the line widths following the output size so that a 64 px thumbnail is never a hairball.
//
//   Network + Model + RayScene + Camera --drawNetwork--> Drawing (bytes for png/gray/svg, and the
//   2D structures api/ serialises for json)
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/camera.h"
#include "bwthumb/core/render.h"
#include "bwthumb/core/result.h"
#include "bwthumb/output.h"
#include "bwthumb/styles/exo/network.h"
#include "bwthumb/styles/exo/simplify.h"

namespace bwthumb::engine::exo {

enum class Hidden {
  kOmit,    // hidden curve pieces are not drawn
  kDashed,  // drawn dashed and thinner (and listed in the Drawing either way)
};

struct DrawOptions {
  Format format = Format::kPng;  // kPng (8-bit anti-aliased lines), kGray (lines over a light
                                 // grey silhouette), kSvg, kJson (structures only, no bytes)
  Hidden hidden = Hidden::kOmit;
  bool silhouette = true;        // the outline of the model's image
  // Curves whose visible projection is shorter than this many output pixels are dropped
  // (D-exo-9; the B&W style's minimum recognisable width plays the same role). 0: 4 px.
  double min_feature = 0;
  // At most this many curves, the most important first (perceptual before normal-based, longer
  // and sharper first). 0: by the output size, max(12, short side / 3).
  uint32_t max_curves = 0;
  // Diminishing returns per part when the budget cuts (D-exo-9): each curve already kept on a
  // candidate's part multiplies its importance by this factor, so that one large part (a cloth,
  // a base) does not take the whole budget. 1: plain ranking.
  double part_decay = 0.6;
  // Line widths in output pixels are line_scale times the size policy of D-exo-9
  // (perceptual 1.8, normal-based 1.2, silhouette 2.6 at 256 px, growing with sqrt(size/256),
  // never below 1.2 / 0.9 / 1.6).
  double line_scale = 1.0;
};

// A cubic Bézier in output pixel coordinates (x right, y down).
struct Cubic2 {
  std::array<std::array<double, 2>, 4> p;
};

struct DrawnPiece {
  std::vector<Cubic2> cubics;  // consecutive, continuous
  bool visible = true;
};

struct DrawnCurve {
  uint32_t curve = 0;           // index into Network::curves
  CurveType type = CurveType::kPerceptual;
  double width_px = 1;          // stroke width of its visible pieces
  double visible_share = 0;     // fraction of its samples that are visible
  std::vector<DrawnPiece> pieces;
};

struct Drawing {
  Format format = Format::kPng;
  int width = 0, height = 0;
  std::vector<uint8_t> bytes;  // empty for kJson
  std::vector<DrawnCurve> curves;                              // the curves drawn, in order
  std::vector<std::vector<std::array<double, 2>>> silhouette;  // closed outlines, output pixels
  double silhouette_width_px = 0;
  uint32_t curves_considered = 0;  // curves with a visible piece before the budget
  std::vector<StageTiming> timings;
};

// Fails with kInvalidParameter for a camera without pixels or a format this style does not make
// (kGlb), kTooManyPixels beyond kMaxRenderSide, kDeadlineExceeded. Thread-safe over const inputs.
Result<Drawing> drawNetwork(const Network& network, const Model& model, const RayScene& scene,
                            const Camera& camera, const DrawOptions& options,
                            const Deadline& deadline);

// One output of the style.
struct OutputRequest {
  Format format = Format::kPng;
  int width = 256, height = 256;  // output box, pixels
  ViewParams view;
  DrawOptions draw;               // draw.format is overridden by `format`
};

// The style's alternative of the facade's StyleRequest: one network (view-independent, built once)
// and its drawings.
// An output of format kGlb is the coarse mesh of the patches (simplify.h, §5.3), built once per
// request whatever the number of glb outputs.
struct Request {
  NetworkOptions network;
  SimplifyOptions simplify;
  std::vector<OutputRequest> outputs;
};

struct Output {
  OutputRequest request;
  std::vector<uint8_t> bytes;  // moved out of drawing.bytes; empty for kJson
  Drawing drawing;
};

// The style's alternative of StyleResult.
struct Rendered {
  std::shared_ptr<const Network> network;
  std::vector<Output> outputs;
  // With a glb output: the coarse mesh and (SimplifyOptions::compare) its comparison.
  std::shared_ptr<const SimplifiedMesh> simplified;
  std::shared_ptr<const SimplifyReport> simplify_report;
};

// One output over a built network: makeCamera(request.view, model, width, height), then
// drawNetwork with request.draw and request.format. Fails like makeCamera and drawNetwork.
Result<Drawing> drawRequest(const Network& network, const Model& model, const RayScene& scene,
                            const OutputRequest& request, const Deadline& deadline);

// The whole style over a model: buildNetwork once, drawRequest per output (simplifyNetwork and
// writeSimplifiedGlb for kGlb). Fails like those.
Result<Rendered> renderRequest(const Model& model, const ShapeGraph& shapes,
                               const std::vector<SharpEdge>& sharp_edges, const RayScene& scene,
                               const Request& request, const Deadline& deadline);

}  // namespace bwthumb::engine::exo
