// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `patches` (paper §5.2): pixel flooding into 2D patches and the directed patch graph.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/render.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

struct PatchOptions {
  // Fragments smaller than this many pixels per (1600 px)^2 of analysis image are merged into the
  // neighbour they share the longest boundary with (never dropped). Scaled with resolution.
  double min_fragment_px_at_1600 = 12.0;
  // Slivers: fragments without a single interior pixel (every pixel has a 4-neighbour outside the
  // fragment, i.e. at most ~2 px thick: glancing faces, raster noise along a boundary) are merged
  // like tiny fragments while smaller than this many pixels per 1600 px of image side (scaled
  // linearly with the side, as a line's pixel count is). 0 disables sliver merging.
  double max_sliver_px_at_1600 = 48.0;
  // Two patches are adjacent when they touch along at least this many pixel edges.
  uint32_t min_boundary_px = 1;
  // Floor of the depth range that normalises d(B), in normalised model units (the model's longest
  // side spans 2). Keeps flat scenes seen face-on from turning tiny steps into d(B) ~ 1.
  // docs/decisions/patches.md D-patch-3.
  double min_depth_range = 0.5;
  // Threads for flooding and measuring (row bands; the result does not depend on the count);
  // 0: hardware concurrency. Front ends set it with RenderOptions::threads.
  unsigned threads = 0;
};

constexpr int32_t kBackground = -1;

struct Patch {
  uint32_t component = 0;       // Model component index
  uint64_t pixels = 0;          // area in analysis pixels
  double area = 0;              // a(P): pixels / foreground pixels (resolution independent)
  double max_dt_px = 0;         // D(P): largest Euclidean distance-transform value inside, in px
  double perimeter_px = 0;      // boundary length in pixel edges (incl. background contact)
  double background_px = 0;     // pixel edges shared with the background, image border included
  double border_px = 0;         // of those, pixel edges on the image border
  double mean_depth = 0;        // mean linear depth of its pixels
  std::array<int, 4> bbox{0, 0, 0, 0};  // x0, y0, x1, y1 (inclusive) in analysis pixels
  // D-quality-20: a mass of sub-Width parts (formMasses); `component` is then a number past the
  // model's components, one per mass.
  bool mass = false;
};

// Boundary node B_ij between two neighbouring patches. `front` occludes `back` (smaller depth on
// the shared boundary); the adjacency edges of §5.2 run front -> boundary -> back.
struct Boundary {
  uint32_t front = 0, back = 0;
  double length_px = 0;         // shared pixel edges
  double length = 0;            // b(P_i,P_j): length_px / min(perimeter_px of both)
  double depth_diff = 0;        // d(B): mean |depth jump| across the boundary / PatchGraph::
                                // depth_scale, clamped to [0, 1] (resolution independent)
};

struct PatchGraph {
  int width = 0, height = 0;
  std::vector<int32_t> labels;                     // patch index per pixel, kBackground elsewhere
  std::vector<Patch> patches;
  std::vector<Boundary> boundaries;
  // (encloser, enclosed), sorted: adjacent patches where `enclosed` lies in a hole of `encloser`,
  // i.e. every path of touching patches from `enclosed` to the background or the image border
  // passes through `encloser` (D-patch-5). Includes the direct case: every neighbour of `enclosed`
  // is `encloser` and `enclosed` has no background contact.
  std::vector<std::array<uint32_t, 2>> inclusions;
  double depth_min = 0, depth_max = 0;             // over foreground pixels
  double depth_scale = 0;                          // d(B) denominator: max(depth range,
                                                   // PatchOptions::min_depth_range)
  uint64_t foreground_px = 0;
  uint64_t fragments_merged = 0;
};

// Floods pixels: 4-neighbours join when their triangles are equal or share a welded vertex within
// one component. Then merges tiny fragments, measures patches and boundaries (OpenCV distance
// transform for D(P)), and builds inclusion edges. Patches are numbered in raster order of their
// first pixel; boundaries are sorted by (min, max) patch index. Fails with kEmptyScene when nothing
// was hit, kInvalidParameter when the buffers do not match the model (sizes, triangle or component
// ids, non-finite depth on a hit), kDeadlineExceeded between phases and at coarse intervals inside
// the long ones (every 64 rows, every 16384 merge steps). Thread-safe (no shared state). Cost on
// 1600 x 1600 buffers: ~20 ms for a handful of patches, ~60 ms for ~500 (tests/bench).
Result<PatchGraph> buildPatchGraph(const Model& model, const RenderBuffers& buffers,
                                   const PatchOptions& options, const Deadline& deadline);

// The graph of a new grouping of `graph`'s foreground pixels: `labels` holds a region id per pixel
// (kBackground exactly where graph.labels has it), region r belongs to component
// region_component[r] and may be merged into a neighbour as a tiny fragment or sliver (D-patch-2)
// only when region_mergeable[r]. Regions become patches numbered in raster order of their first
// pixel and are measured as buildPatchGraph measures them (same depth buffer, same options), so a
// region equal to a patch of `graph` gets that patch's measures. Fails with kInvalidParameter when
// sizes or ids do not match, kDeadlineExceeded as buildPatchGraph.
Result<PatchGraph> regroupPatchGraph(const PatchGraph& graph, const RenderBuffers& buffers,
                                     const std::vector<int32_t>& labels,
                                     const std::vector<uint32_t>& region_component,
                                     const std::vector<uint8_t>& region_mergeable,
                                     const PatchOptions& options, const Deadline& deadline);

}  // namespace bwthumb::engine
