// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `realise` (paper §6.1, §6.2): feature lines and the realised black-and-white raster.
// All functions are pure (no shared state) and safe to call concurrently.
#pragma once

#include <cstdint>
#include <vector>

#include "bwthumb/styles/bw/layout.h"
#include "bwthumb/styles/bw/patches.h"
#include "bwthumb/core/render.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"

namespace bwthumb::engine {

struct FeatureLineOptions {
  double w_f = 10.0;  // §6.1: keep a line when Length > W_F * Width
  // Visibility: an edge pixel is visible when |interpolated edge depth - RenderBuffers::depth| is
  // at most this many pixel footprints (world size of one pixel at that depth). Covers the
  // sub-pixel offset of the crease from the pixel centre on surfaces up to ~70° from frontal.
  double depth_tolerance_px = 3.0;
  // An edge pixel with another label (or the background) within this Chebyshev distance lies on a
  // patch boundary or the silhouette, which is drawn already; it is not a feature-line pixel
  // (decision D-realise-1).
  int boundary_clearance_px = 1;
  // Chaining (D-quality-4): traced runs of one component whose pixels come within this Chebyshev
  // distance (analysis px) of each other, also across patches, form one chain, and the length
  // test of §6.1 uses the chain's length (the sum of its runs' lengths). 0: off (the paper: every
  // run on its own). The size policy sets it; it is independent of Width.
  int chain_gap_px = 0;
  // Congruent components keep lines alike (D-quality-8): with a ShapeGraph given to
  // keepFeatureLines, the chains of each member of a congruence class are ranked by length, and
  // the k-th chain of every member passes the length test when the k-th chain of some member does
  // (D(P_L) > Width stays per run). False: every chain on its own (the paper).
  bool alike_congruent = false;
  // D-sharp-2: also trace sharp edges with three or more faces (SharpEdge::non_manifold). False:
  // only the manifold edges of §6.1 (the paper).
  bool non_manifold_edges = false;
  // D-sharp-3: a bevel edge (SharpEdge::bevel_width > 0) is traced when its width is at most this
  // many analysis-pixel footprints at its midpoint's depth and the surfaces it joins go on for at
  // least as many (SharpEdge::bevel_extent); the size policy sets one output pixel.
  // 0: bevel edges are not traced (the paper).
  double bevel_px = 0;
  // Threads that rasterise the projected edges (0: hardware concurrency); the lines do not depend
  // on it. Engine::renderAll uses the analysis's thread count (AnalysisOptions::render.threads).
  unsigned threads = 1;
};

// A traced 2D feature line: a connected run of projected sharp-edge pixels inside one patch.
struct FeatureLine {
  uint32_t patch = 0;
  double length_px = 0;                 // traced length in analysis pixels
  double chain_length_px = 0;           // length of the chain it belongs to (>= length_px)
  uint32_t chain = 0;                   // chain id: the smallest pixel index of the chain
  std::vector<uint32_t> pixels;         // pixel indices (y * width + x) on the line
  bool kept = false;                    // passed Length > W_F*Width (Length: the chain's) and
                                        // D(P_L) > Width
};

// A sharp edge already projected into the analysis image (the part of traceFeatureLines that does
// not need a Camera). Endpoints in continuous pixel coordinates (pixel centres at +0.5), depths as
// Camera::depth of the 3D endpoints.
struct ProjectedEdge {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  double depth0 = 0, depth1 = 0;
  uint32_t component = 0;
};

// How depth varies along a projected edge and how large a pixel is in world units.
struct ProjectionInfo {
  bool perspective = true;  // perspective: 1/depth is affine along the image segment
  double pixel_size = 0;    // perspective: pixel footprint at unit depth; orthographic: world
                            // size of one pixel
};

// Rasterises the edges (8-connected DDA), keeps visible pixels (depth test against `buffers` and
// pixel component == edge component), assigns them to the patch they lie in (dropping boundary
// pixels, see FeatureLineOptions), and traces 8-connected runs per patch into lines. Length is
// the minimum spanning tree of the run's pixel graph (axis steps 1, diagonal steps sqrt 2), i.e.
// the traced length of a 1-pixel-wide run. Lines are returned sorted by (patch, first pixel), and
// `kept` applies §6.1: Length > W_F * Width and D(P_L) = Patch::max_dt_px > Width.
// Edges whose endpoints are not finite are skipped; segments are clipped to the image.
std::vector<FeatureLine> traceProjectedFeatureLines(const std::vector<ProjectedEdge>& edges,
                                                    const ProjectionInfo& projection,
                                                    const RenderBuffers& buffers,
                                                    const PatchGraph& graph, double width_px,
                                                    const FeatureLineOptions& options);

// Sets FeatureLine::kept for `width_px` (§6.1: Length > W_F * Width and D(P_L) > Width). Everything
// else about the lines does not depend on Width, so lines traced once serve every Width.
// With `shapes` and FeatureLineOptions::alike_congruent, the length test is made per class and
// chain rank (D-quality-8).
void keepFeatureLines(const PatchGraph& graph, double width_px, const FeatureLineOptions& options,
                      std::vector<FeatureLine>* lines, const ShapeGraph* shapes = nullptr);

// Projects the visible sharp edges into the patch image (depth-tested against the buffers), traces
// them into lines per patch, and decides which are kept at `width_px` (§6.1). Edges with an
// endpoint behind the eye are skipped. See traceProjectedFeatureLines for the rules.
std::vector<FeatureLine> traceFeatureLines(const Model& model, const Camera& camera,
                                           const RenderBuffers& buffers, const PatchGraph& graph,
                                           const std::vector<SharpEdge>& edges, double width_px,
                                           const FeatureLineOptions& options);

// The realised layout at the analysis resolution.
enum Pixel : uint8_t { kPixBlack = 0, kPixWhite = 1, kPixBackground = 2 };

struct LayoutImage {
  int width = 0, height = 0;
  std::vector<uint8_t> pixels;   // Pixel per analysis pixel
  uint32_t halos_drawn = 0;
  uint32_t lines_drawn = 0;
};

// D-quality-10: sets labels->halo_side so that congruent components lose alike shares of their
// colour to halos. For every congruence class with >= 2 visible members whose members' shares of
// their own pixels outside halo bands differ by more than `tolerance`, the halos cut into the
// member that lost most are moved, largest band first, to the occluding patch, when the occluder
// keeps at least half of its patch and its own class stays within `tolerance` (or, in the same
// class, the spread shrinks). Bands are measured as realiseLayout draws them (radius width_px).
void sideCongruentHalos(const PatchGraph& graph, const ShapeGraph& shapes, double width_px,
                        double tolerance, Labels* labels);

// Colours patches by their labels, sculpts halos (disk of radius Width on the occluded patch along
// each enabled boundary; on the front patch where Labels::halo_side says so, D-quality-10) and
// feature lines (disk of radius Width/2), each in the colour opposite to the patch they cut (§6.2).
// Halo: the union of closed disks of radius Width centred at the `front` pixels 4-adjacent to the
// `back` patch, restricted to the back patch; across a straight boundary the band is floor(Width)
// pixels wide. Feature line: closed disks of radius Width/2 at the kept line's pixels, restricted
// to its patch (2*floor(Width/2)+1 pixels wide). Work is done per source bounding box (cost scales
// with boundary/line length, plus one pass over the image for the base colours). halos_drawn /
// lines_drawn count enabled halos / kept lines that painted at least one pixel.
// Preconditions (asserted): labels.color.size() == patches.size(), labels.halo.size() ==
// boundaries.size(), graph.labels.size() == width * height, width_px > 0.
LayoutImage realiseLayout(const PatchGraph& graph, const Labels& labels,
                          const std::vector<FeatureLine>& lines, double width_px);

// Realisation choices beyond the paper's §6.2 (docs/decisions/quality.md D-quality-2). The defaults
// are the paper's realisation.
struct RealiseOptions {
  double width_px = 5.0;    // Width, analysis pixels (halo band Width, line band Width)
  // Closed outline: every foreground pixel whose Euclidean distance to the background (or the
  // image border) is at most this many analysis pixels is black, after halos and lines, so that
  // no white patch or halo opens the silhouette. 0: off (the paper).
  double outline_px = 0;
};
// As above, then the outline of RealiseOptions::outline_px.
LayoutImage realiseLayout(const PatchGraph& graph, const Labels& labels,
                          const std::vector<FeatureLine>& lines, const RealiseOptions& options);

}  // namespace bwthumb::engine
