// SPDX-License-Identifier: GPL-3.0-or-later
// The engine facade: the whole pipeline written out once as named stages with deadline checks.
//
//   bytes --loadGltf--> MeshSoup --buildModel--> Model --findCongruentComponents/findSharpEdges-->
//   ShapeGraph --makeCamera/renderBuffers--> RenderBuffers --buildPatchGraph--> PatchGraph
//   (= Analysis, shared by every output of one request)
//   --optimizeLayout--> Labels --traceFeatureLines/realiseLayout--> LayoutImage --encode*--> bytes
//
// Thread safety: all functions are reentrant; an Analysis is immutable once built and may be read
// by several threads producing outputs concurrently.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "bwthumb/styles/bw/encode.h"
#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/styles/bw/layout.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/styles/bw/patches.h"
#include "bwthumb/styles/bw/realise.h"
#include "bwthumb/core/render.h"
#include "bwthumb/core/result.h"
#include "bwthumb/core/shape_analysis.h"

namespace bwthumb::engine {

// Wall time of one named stage, milliseconds.
struct StageTime {
  std::string name;
  double ms = 0;
};

struct AnalysisOptions {
  LoadOptions load;
  ModelOptions model;
  CongruenceOptions congruence;
  SharpEdgeOptions sharp_edges;
  ViewParams view;
  RenderOptions render{.normals = false};  // set normals for debug images
  PatchOptions patches;
  // Analysis resolution: long side in pixels (§5.2 uses 1600) and the aspect (width / height) of
  // the output box; the short side is derived.
  uint32_t internal_long_side = 1600;
  double aspect = 1.0;
};

struct Analysis {
  LoadReport report;
  Model model;
  ShapeGraph shapes;
  std::vector<SharpEdge> sharp_edges;
  Camera camera;
  RenderBuffers buffers;
  PatchGraph graph;
  std::vector<StageTime> timings;
  // The job's thread count (AnalysisOptions::render.threads resolved); renderAll's feature-line
  // rasterisation uses as many.
  unsigned threads = 1;
};

// The minimum recognisable width (§6.3). Width is in analysis pixels; min_feature in output pixels.
//  - from a scale s in [0,1]: Width = (35 - 30 s) at 1600 px for min_feature 5; Width scales with
//    min_feature / 5 and with internal_long_side / 1600 (so the output size does not depend on the
//    analysis resolution).
//  - from an output long side N: Width = min_feature * internal_long_side / N (may exceed 35).
double widthForScale(double scale, double min_feature, uint32_t internal_long_side = 1600);
double widthForSize(uint32_t output_long_side, uint32_t internal_long_side, double min_feature);
// The output long side that a Width maps to: round(min_feature * internal_long_side / Width).
uint32_t sizeForWidth(double width_px, uint32_t internal_long_side, double min_feature);

struct OutputRequest {
  Format format = Format::kPng;
  int width = 256, height = 256;   // output box, pixels
  double width_px = 5.0;           // Width at the analysis resolution (widthFor*)
  double outline_px = 0;           // closed black outline, analysis px (RealiseOptions; 0: paper)
  // D-quality-5: bases (findBases) are constrained white (§6.4), unless `fixed` names them.
  bool separate_bases = false;
  Background background = Background::kWhite;
  bool invert = false;
  std::map<uint32_t, Color> fixed; // §6.4 colour constraints by component index
  LayoutOptions layout;            // energies/solver; width_px and fixed are taken from above
  FeatureLineOptions feature_lines;
};

struct Output {
  OutputRequest request;
  std::vector<uint8_t> bytes;      // empty for Format::kJson (api/ serialises the structures)
  std::string media_type;          // image/png, image/svg+xml, application/json
  Labels labels;
  std::vector<FeatureLine> feature_lines;
  uint32_t halos_drawn = 0, lines_drawn = 0;
  std::vector<StageTime> timings;
};

class Engine {
 public:
  // Stages 1-5. Fails with the loader's and stages' codes, or kDeadlineExceeded.
  static Result<Analysis> analyse(const ModelInput& input, const AnalysisOptions& options,
                                  const Limits& limits, const Deadline& deadline);
  // Stages 6-8 for one output. Outputs that share Width and constraints share one labelling when
  // produced through renderAll.
  static Result<Output> renderOutput(const Analysis& analysis, const OutputRequest& request,
                                     const Limits& limits, const Deadline& deadline);
  // Every output of one request over one analysis; labelling and realisation computed once per
  // distinct (Width, constraints), feature lines traced once (only which are kept depends on
  // Width).
  static Result<std::vector<Output>> renderAll(const Analysis& analysis,
                                               const std::vector<OutputRequest>& requests,
                                               const Limits& limits, const Deadline& deadline);
};

}  // namespace bwthumb::engine
