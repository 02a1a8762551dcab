// SPDX-License-Identifier: GPL-3.0-or-later
// Request parameters shared by the HTTP query string and the CLI options (same names, same
// meanings): parsing, validation, expansion into engine requests, and a canonical form for ETags.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "bwthumb/api/param_table.h"
#include "bwthumb/engine.h"

namespace bwthumb::api {

using KeyValues = std::vector<std::pair<std::string, std::string>>;

struct RenderParams {
  Style style = Style::kBw;           // style=bw (param_table.h)
  std::vector<int> sizes;             // size=N[,N...]: square boxes
  std::optional<int> width, height;   // width=W&height=H: one box
  std::optional<double> scale;        // §6.3 scale s in [0,1]
  double min_feature = 5.0;           // output pixels (§6.3's 5)
  bool min_feature_given = false;     // min_feature= was in the request (else the size policy)
  std::vector<engine::Format> formats;  // format=png[,svg...]; empty = let the caller choose
  // up=format by default: the input format's convention (resolveView).
  engine::ViewParams view = [] {
    engine::ViewParams v;
    v.up = engine::UpAxis::kFromFormat;
    return v;
  }();
  bool auto_view = false;                      // view=auto
  bool azimuth_given = false, elevation_given = false;  // explicit angles win over view=auto
  std::optional<int> scene;
  engine::Background background = engine::Background::kWhite;
  bool invert = false;
  std::map<uint32_t, engine::Color> fix;  // fix=COMPONENT=black|white (repeatable / comma list)
  std::optional<uint32_t> resolution;     // analysis long side override (default: policy)
  // style=exoskeleton only (D-exo-13): NetworkOptions / DrawOptions fields.
  struct Exo {
    engine::exo::Order order = engine::exo::Order::kExtremities;  // order=
    engine::exo::Hidden hidden = engine::exo::Hidden::kOmit;      // hidden=
    uint32_t part_patches = 6;                                    // SvsaOptions::max_patches
    uint32_t patch_budget = 0;                                    // NetworkOptions::patch_budget
    uint32_t max_curves = 0;                                      // DrawOptions::max_curves
    uint32_t network_curves = 0;                                  // NetworkOptions::max_curves
  } exo;
  engine::fill::FillOptions fill;         // style=fill: pattern, segment_pattern, seed, ...
};

// Every key must be known; repeated keys are allowed only for list parameters (size, format, fix).
// Errors are kInvalidParameter with a message naming the parameter and the accepted values.
engine::Result<RenderParams> parseRenderParams(const KeyValues& kv);

// Format names: png, gray, svg, json, and glb (only the fill style makes it: see the format row).
std::optional<engine::Format> parseFormat(const std::string& name);
std::string formatExtension(engine::Format f);  // .png, .gray.png, .svg, .json, .glb

// The names parseRenderParams accepts (documented in api/openapi.json; a test checks both agree).
const std::vector<std::string>& renderParamNames();

// The analysis resolution's long side for a request (docs/decisions/camera-render.md D-camera-5):
// `resolution` if given; 1600 (§5.2) when `scale` is given (Width = 35 - 30 s is defined at 1600
// px); otherwise defaultInternalLongSide of the largest requested output side (256 when no size is
// given).
uint32_t internalLongSide(const RenderParams& p);

// The resolution policy for an output long side in pixels: the lowest analysis long side (at least
// the output side, non-decreasing in it) whose layouts agreed with the 1600-px layouts on at least
// 99% of all output pixels of the corpus (scripts/bench.sh, agreement table): 320 up to 64 px, 640
// up to 512 px, 1024 up to 1024 px, 1600 above.
uint32_t defaultInternalLongSide(uint32_t output_long_side);
inline constexpr uint32_t kPaperInternalLongSide = 1600;

// The size policy (docs/decisions/quality.md D-quality-1) for `size=`/`width=`+`height=` requests
// without `scale` or `resolution`: the minimum feature width in output pixels for an output long
// side (used when min_feature is not given), and the closed black outline drawn along the
// silhouette (output pixels; D-quality-2). `scale=` and `resolution=` requests keep the paper's
// min_feature 5 and no outline.
double defaultMinFeature(uint32_t output_long_side);
double defaultOutlineWidth(double min_feature);

// Expands into engine requests: one per (box, format), box-major; with style=fill the
// size-independent formats (glb, json) once, with the first box. `formats` must be non-empty.
std::vector<engine::OutputRequest> outputRequests(const RenderParams& p, uint32_t internal_long_side);
engine::AnalysisOptions analysisOptions(const RenderParams& p);

// Canonical text of every parameter of the request's style, in table order with defaults filled,
// for ETags, cache keys and batch manifests: "p3;style=bw;size=64,;...". kParamsVersion changes
// whenever a parameter's meaning or default does (the server prefixes its engine version).
inline constexpr const char* kParamsVersion = "p3";
std::string canonicalParams(const RenderParams& p);

}  // namespace bwthumb::api
