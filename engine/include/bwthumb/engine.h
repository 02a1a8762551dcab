// SPDX-License-Identifier: GPL-3.0-or-later
// The engine facade: prepare a model once, render it in any style (docs/architecture.md).
//
//   prepare: bytes --loadGltf--> MeshSoup --buildModel--> Model --findCongruentComponents ||
//            findSharpEdges--> ShapeAnalysis      (view- and style-independent: Prepared)
//            + RayScene, one Embree BVH per build quality, built on first use
//   render, style bw (styles/bw/): --makeCamera/renderBuffers--> RenderBuffers --buildPatchGraph-->
//            PatchGraph (= Analysis, shared by every output of one request) --optimizeLayout-->
//            Labels --traceFeatureLines/realiseLayout--> LayoutImage --encode*--> bytes
//
// A style is one alternative of StyleRequest / StyleResult: std::visit over them names every place
// a new style must be handled.
//
// Thread safety: all functions are reentrant; a Prepared and an Analysis are immutable once built
// (a Prepared's lazily built members are guarded) and may be read by several threads at once.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/render.h"
#include "bwthumb/core/result.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"
#include "bwthumb/core/view_choice.h"
#include "bwthumb/output.h"
#include "bwthumb/styles/bw/encode.h"
#include "bwthumb/styles/bw/layout.h"
#include "bwthumb/styles/bw/patches.h"
#include "bwthumb/styles/bw/realise.h"
#include "bwthumb/styles/exo/draw.h"
#include "bwthumb/styles/fill/fill.h"

namespace bwthumb::engine {

// Wall time of one named stage, milliseconds.
struct StageTime {
  std::string name;
  double ms = 0;
};

// ---------------------------------------------------------------------------------------------
// Prepare: everything that depends neither on the view nor on the style.

struct PrepareOptions {
  LoadOptions load;
  ModelOptions model;  // threads is taken from below
  CongruenceOptions congruence;
  SharpEdgeOptions sharp_edges;
  unsigned threads = 1;  // the job's threads (weld, shape analysis beside the caller); 0: all
};

// Congruence classes (§4) and sharp edges of a Prepared model.
struct ShapeAnalysis {
  ShapeGraph shapes;
  std::vector<SharpEdge> sharp_edges;
  std::vector<SharpEdge> bevel_edges;  // D-sharp-3 (findBevelEdges); used by the size policy only
  double congruence_ms = 0, sharp_edges_ms = 0;
};

// A loaded, welded and analysed model. Created by Engine::prepare only, held by shared_ptr and
// never moved (its RayScenes point into `model`). Public fields are immutable once prepare returns.
// The shape analysis may still run on a helper thread when prepare returns (so a style's view
// work overlaps it, as the B&W render does); shapeAnalysis() waits for it. Thread-safe.
class Prepared {
 public:
  LoadReport report;
  Model model;
  std::vector<StageTime> timings;  // load, weld
  unsigned threads = 1;            // PrepareOptions::threads resolved

  // Waits for the shape analysis. Fails with kDeadlineExceeded when it was abandoned at the
  // deadline of the prepare call (then this Prepared must not be reused: see complete()).
  Result<const ShapeAnalysis*> shapeAnalysis() const;
  // True once the shape analysis finished successfully (never blocks): a Prepared worth caching.
  bool complete() const;
  // The ray scene of `model` at `quality` (kLow, kMedium or kHigh), built on first use with
  // `threads` threads and kept for later calls; concurrent callers of one quality wait for one
  // build. Fails like RayScene::build (an error is not kept: a later call retries).
  Result<RayScene> rayScene(BuildQuality quality, const Deadline& deadline) const;
  // Bytes held (model arrays, shape analysis, ray scenes built so far), for cache accounting.
  size_t memoryBytes() const;

  Prepared();
  ~Prepared();  // joins the shape analysis
  Prepared(const Prepared&) = delete;
  Prepared& operator=(const Prepared&) = delete;

 private:
  friend class Engine;
  struct State;
  std::unique_ptr<State> state_;
};

// ---------------------------------------------------------------------------------------------
// The B&W style (styles/bw/, paper "Scale-aware Black-and-White Abstraction of 3D Shapes").

// The view analysis of the B&W style over one Prepared model (camera, face-ID render, patch graph),
// shared by every output of one request.
struct Analysis {
  std::shared_ptr<const Prepared> prepared;
  const ShapeAnalysis* shape = nullptr;  // into *prepared
  ViewParams view;  // the request's view, resolved (resolveView)
  Camera camera;
  RenderBuffers buffers;
  PatchGraph graph;
  std::vector<StageTime> timings;  // the prepared model's, then this analysis's
  unsigned threads = 1;            // renderAll's feature-line rasterisation uses as many

  const LoadReport& report() const { return prepared->report; }
  const Model& model() const { return prepared->model; }
  const ShapeGraph& shapes() const { return shape->shapes; }
  const std::vector<SharpEdge>& sharpEdges() const { return shape->sharp_edges; }
  const std::vector<SharpEdge>& bevelEdges() const { return shape->bevel_edges; }
};

// Every option of prepare and of the B&W view analysis, as one struct (CLI and tools).
struct AnalysisOptions {
  LoadOptions load;
  ModelOptions model;
  CongruenceOptions congruence;
  SharpEdgeOptions sharp_edges;
  ViewParams view;
  RenderOptions render{.normals = false};  // set normals for debug images; threads: the job's
  PatchOptions patches;
  // Analysis resolution: long side in pixels (§5.2 uses 1600) and the aspect (width / height) of
  // the output box; the short side is derived.
  uint32_t internal_long_side = 1600;
  double aspect = 1.0;

  PrepareOptions prepareOptions() const;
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
  // D-quality-10: congruent components lose alike shares to halos (sideCongruentHalos with this
  // tolerance; 0: the paper, every halo in the occluded patch).
  double alike_halo_tolerance = 0;
  // D-quality-9: the 1-bit PNG's strokes made at least this many output px wide (EncodeOptions::
  // clean_stroke_px; 0: the paper's plain threshold).
  double clean_stroke_px = 0;
  // D-quality-12: the cleaning keeps parts (EncodeOptions::clean_keep_parts).
  bool clean_keep_parts = false;
  // D-quality-13: congruent members' black shares in the 1-bit PNG brought within this tolerance
  // (EncodeOptions::alike_tolerance with equalise_classes; 0: off, the paper).
  double alike_pixels_tolerance = 0;
  // D-quality-20: clusters of sub-Width patches become one mass patch (formMasses) before the
  // layout. false: the paper's patch graph.
  bool masses = false;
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
  // The patch graph that labels and feature_lines refer to when it is not Analysis::graph (masses
  // formed, D-quality-20); null: Analysis::graph.
  std::shared_ptr<const PatchGraph> graph;
  const PatchGraph& layoutGraph(const Analysis& analysis) const {
    return graph ? *graph : analysis.graph;
  }
};

namespace bw {

// One B&W request: the view analysis options and the outputs drawn from that one analysis.
struct Request {
  ViewParams view;
  RenderOptions render{.normals = false};  // threads: 0 takes the Prepared's
  PatchOptions patches;                    // threads: 0 takes the Prepared's
  uint32_t internal_long_side = 1600;      // see AnalysisOptions
  double aspect = 1.0;
  std::vector<OutputRequest> outputs;

  static Request from(const AnalysisOptions& options, std::vector<OutputRequest> outputs = {});
};

// (Not named Result: that is the engine's Result<T>.)
struct Rendered {
  Analysis analysis;
  std::vector<Output> outputs;
};

}  // namespace bw

// ---------------------------------------------------------------------------------------------
// The fill style (styles/fill/, paper "Non-Realistic 3D Object Stylization"): a new 3D model made
// of fill patterns, view-independent (the Prepared model and its congruence classes), and its
// thumbnails.

namespace fill {

// One fill request: the stylized model is made once, then every output is drawn from it, in order:
// glb (writeGlb), json (the Stylized structures; api/ serialises), png/gray/svg (the stylized
// model, as a soup, welded and analysed like an input, then rendered through the B&W style with
// `view` and the output's box, Width and options).
struct Request {
  FillOptions options;
  GlbOptions glb;
  bw::Request view;                    // view and analysis resolution (its outputs are ignored)
  std::vector<OutputRequest> outputs;  // glb and json read only `format`
  // A stylized model made earlier from the same Prepared model and `options` (a cache, D-fill-17),
  // and its preparation for the thumbnails when that was made too; null: made here.
  std::shared_ptr<const Stylized> stylized;
  std::shared_ptr<const Prepared> thumbnail_model;
};

struct Output {
  OutputRequest request;
  std::vector<uint8_t> bytes;  // empty for json
  std::string media_type;
};

struct Rendered {
  std::shared_ptr<const Stylized> stylized;
  // The stylized model prepared for the thumbnails (null when no thumbnail was asked for).
  std::shared_ptr<const Prepared> thumbnail_model;
  std::vector<Output> outputs;
  // fill_<stage> (Stylized::timings, spaces as '_'), then fill_glb, then the thumbnails' stages as
  // thumb_<stage> (weld, render, ...).
  std::vector<StageTime> timings;
};

}  // namespace fill

// The closed set of styles. Adding a style adds an alternative to both; std::visit in the facade,
// api/ and the CLI then fails to compile until every place handles it.
using StyleRequest = std::variant<bw::Request, exo::Request, fill::Request>;
using StyleResult = std::variant<bw::Rendered, exo::Rendered, fill::Rendered>;

class Engine {
 public:
  // Load, weld, congruence and sharp edges. Fails with the loader's and stages' codes, or
  // kDeadlineExceeded. The shape analysis may finish after return (Prepared::shapeAnalysis).
  static Result<std::shared_ptr<const Prepared>> prepare(const ModelInput& input,
                                                         const PrepareOptions& options,
                                                         const Limits& limits,
                                                         const Deadline& deadline);
  // The same from a soup already in memory (no load step; the report is the soup's). The fill
  // style's thumbnails prepare the stylized model this way.
  static Result<std::shared_ptr<const Prepared>> prepareSoup(MeshSoup soup,
                                                             const PrepareOptions& options,
                                                             const Deadline& deadline);
  // One style over a prepared model. The fill style fails with kTooManyPixels when its grid
  // exceeds Limits::max_fill_voxels, kTooManyTriangles / kDecodedTooLarge when the stylized model
  // exceeds max_fill_triangles / its GLB max_fill_bytes, and like fill::stylize.
  static Result<StyleResult> render(std::shared_ptr<const Prepared> prepared,
                                    const StyleRequest& request, const Limits& limits,
                                    const Deadline& deadline);

  // The ray-scene quality the style of `request` renders with (bw: resolveBuildQuality of its
  // analysis size; exoskeleton: kMedium), so that view=auto casts through the same BVH.
  static BuildQuality sceneQuality(const Prepared& prepared, const StyleRequest& request);
  // view=auto / up=auto (view_choice.h) over the prepared model and its ray scene at `quality`
  // (built only when an angle is automatic). Fails like resolveView and Prepared::rayScene.
  static Result<ViewParams> resolveView(const Prepared& prepared, const ViewParams& view,
                                        BuildQuality quality, const Deadline& deadline,
                                        ViewChoice* choice = nullptr,
                                        const ViewChoiceOptions& options = {});

  // The B&W view analysis (camera, render, patches) over a prepared model; an unresolved view is
  // resolved first (resolveView). Fails with kEmptyScene when nothing is visible from the view.
  static Result<Analysis> analyseView(std::shared_ptr<const Prepared> prepared,
                                      const bw::Request& request, const Limits& limits,
                                      const Deadline& deadline);
  // prepare + analyseView, for tools and tests.
  static Result<Analysis> analyse(const ModelInput& input, const AnalysisOptions& options,
                                  const Limits& limits, const Deadline& deadline);
  // The B&W outputs of one analysis. Outputs that share Width and constraints share one
  // labelling; feature lines are traced once (only which are kept depends on Width).
  static Result<std::vector<Output>> renderAll(const Analysis& analysis,
                                               const std::vector<OutputRequest>& requests,
                                               const Limits& limits, const Deadline& deadline);
  static Result<Output> renderOutput(const Analysis& analysis, const OutputRequest& request,
                                     const Limits& limits, const Deadline& deadline);

 private:
  static Result<std::shared_ptr<const Prepared>> finishPrepare(std::shared_ptr<Prepared> prepared,
                                                               MeshSoup soup,
                                                               const PrepareOptions& options,
                                                               const Deadline& deadline);
};

}  // namespace bwthumb::engine
