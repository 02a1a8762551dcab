// SPDX-License-Identifier: GPL-3.0-or-later
// The exoskeleton style, view-independent half (de Goes, Goldenstein, Desbrun, Velho, "EXOSKELETON:
// Curve network abstraction for 3D shapes"): perceptual parts (§4.1), select and propagate (§4.2),
// structure-aware VSA (§4.3, Algorithm 1) and the curve network fitted with cubic Béziers (§5.2).
//
//   Model + sharp edges + RayScene --segmentParts--> Parts --buildNetwork (order, S-VSA per part,
//   priors passed on breadth first)--> patches --extractCurves--> Network (3D curves, cacheable)
//
// Everything here is in the Model's normalised space. Deterministic (no randomness, no threads).
// Decisions where the paper is silent: docs/decisions/exoskeleton.md (D-exo-N).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "bwthumb/core/geometry.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/result.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"

namespace bwthumb::engine::exo {

inline constexpr uint32_t kNone = 0xFFFFFFFFu;

// Edge adjacency of the welded mesh (D-exo-2): two triangles are neighbours across an edge used by
// exactly two triangles; an edge used by one triangle (open boundary) or by three or more
// (non-manifold fan) is a cut, so a non-manifold soup is split there instead of repaired.
struct MeshTopology {
  // Per triangle and local edge k (corners k, k+1 mod 3): the neighbour triangle or kNone.
  std::vector<std::array<uint32_t, 3>> neighbour;
  // Per triangle: unit normal (zero for a degenerate triangle) and area (normalised units²).
  std::vector<Vec3> normal;
  std::vector<double> area;
};
MeshTopology buildTopology(const Model& model);

// ---- §4.1 Parts -----------------------------------------------------------------------------

enum class PartMethod {
  kSharpAndSdf,  // crease-bounded regions, then shape-diameter clusters inside smooth ones (D-exo-1)
  kComponents,   // one part per connected region of the adjacency (glTF components, open pieces)
};

struct PartOptions {
  PartMethod method = PartMethod::kSharpAndSdf;
  // Edges whose face normals differ by more than this bound parts (the project's sharp-edge
  // threshold, D-sharp-1). Degrees.
  double crease_angle_deg = 80.0;
  // Shape diameter function (Shapira et al., as CGAL Surface_mesh_segmentation): rays per triangle
  // in a cone of cone_angle_deg around the inward normal, Embree rays through the RayScene.
  int sdf_rays = 25;
  double sdf_cone_deg = 120.0;
  // A smooth region is split into SDF clusters only when its SDF spread (p90 / p10) exceeds this.
  double sdf_split_ratio = 1.8;
  int sdf_clusters = 4;           // k of the 1D k-means on log SDF
  int sdf_smoothing_passes = 4;   // neighbour averaging passes before clustering
  // Parts with less than this share of their component's area are merged into the neighbour
  // sharing the longest boundary (paper/feasibility: segments under 1% of the area). Fraction.
  double min_part_share = 0.01;
  // Parts whose area is below this fraction of the whole model's area are merged too.
  double min_part_area = 2e-4;
};

struct Parts {
  std::vector<uint32_t> triangle_part;  // part per triangle
  uint32_t count = 0;
  std::vector<float> sdf;               // per triangle, normalised units (empty if not computed)
};

// Fails only with kDeadlineExceeded. The scene may be empty (then no SDF: crease regions only).
Result<Parts> segmentParts(const Model& model, const MeshTopology& topology,
                           const RayScene& scene, const PartOptions& options,
                           const Deadline& deadline);

// ---- §4.3 Harmonic fields ---------------------------------------------------------------------

// Sorted unique Model vertices of a set of triangles.
std::vector<uint32_t> regionVertices(const Model& model, const std::vector<uint32_t>& triangles);

// Solves Eq. 1 on the sub-mesh `triangles` (indices into model.triangles) whose vertices are
// `vertices` (regionVertices): Δh = 0 at the non-Dirichlet vertices with the cotangent Laplacian
// (weights (cot α + cot β) / 2, clamped below at 1e-6 so the system stays positive definite on
// obtuse meshes, D-exo-4); at the `dirichlet` vertices h = 1 for those in ones[i] and 0 otherwise.
// One factorisation (Eigen SimplicialLDLT) serves every field. Returns one field per entry of
// `ones`, each indexed like `vertices`. Free vertices not connected to a Dirichlet vertex get 0.
std::vector<std::vector<double>> harmonicFields(const Model& model,
                                                const std::vector<uint32_t>& triangles,
                                                const std::vector<uint32_t>& vertices,
                                                const std::vector<uint32_t>& dirichlet,
                                                const std::vector<std::vector<uint32_t>>& ones);

// max |(L h)_v| over the free vertices (not in `dirichlet`) divided by max |L_vv|, for tests.
double harmonicResidual(const Model& model, const std::vector<uint32_t>& triangles,
                        const std::vector<uint32_t>& vertices, const std::vector<double>& h,
                        const std::vector<uint32_t>& dirichlet);

// ---- §4.3 S-VSA -------------------------------------------------------------------------------

struct SvsaOptions {
  double alpha = 0.0;             // Eq. 3's α (0: Eq. 2 alone; the paper uses 10 for Fig. 4B)
  int max_iterations = 25;        // per Lloyd run (the paper converges in < 25)
  // A Lloyd run has converged when at most this share of the region's triangles changed patch in
  // the last flooding (0: only an unchanged partition). D-exo-5.
  double convergence_share = 0.002;
  // Insertion (farthest-point heuristic) while the region's mean distortion per area exceeds
  // insert_error and it has fewer than max_patches patches. Dimensionless (|ΔN|² is in [0, 4]).
  double insert_error = 0.03;
  int max_patches = 6;            // per region, including one per prior
  // Algorithm 1 line 13, "R is over-segmented" (D-exo-6): two adjacent patches of a region are
  // merged while their union's plain L2,1 error exceeds the sum of theirs by less than
  // merge_error times the union's area. Dimensionless.
  double merge_error = 0.004;
  // D-exo-16: a region of at least coarse_triangles triangles is partitioned on about
  // coarse_elements clusters of its triangles first, then refined on its triangles (0: never).
  uint32_t coarse_triangles = 16384;
  uint32_t coarse_elements = 4096;
};

// One prior arc A_i of a region: the region's boundary edges (vertex pairs) it consists of.
struct Prior {
  std::vector<std::array<uint32_t, 2>> edges;
};

struct SvsaPatch {
  Vec3 normal;                   // proxy normal N_P (area-weighted mean normal, the L2,1 optimum)
  uint32_t seed = kNone;         // seed triangle s_i of the last iteration
  int prior = -1;                // index into the region's priors, -1 for none
  double distortion = 0;         // Σ_t E(t, P) with Eq. 2/3
  double area = 0;
};

struct SvsaRegion {
  std::vector<uint32_t> triangles;  // the region R (Model triangle indices), ascending
  std::vector<uint32_t> vertices;   // regionVertices(triangles)
  std::vector<Prior> priors;
  std::vector<std::vector<double>> fields;  // h_i per prior, indexed like `vertices`
  // Vertices on ∂R (ascending): insertion never seeds a triangle touching one (§4.3).
  std::vector<uint32_t> boundary;
};

struct SvsaResult {
  std::vector<uint32_t> label;  // patch per region triangle (same order as region.triangles)
  std::vector<SvsaPatch> patches;
  int iterations = 0;           // Lloyd iterations over all runs
  int insertions = 0;
  std::vector<double> energy;   // total distortion after each iteration (for tests)
  // Triangles tagged by the attachment step in each iteration, with their tag: for the test that
  // the flooding never moves a tagged triangle.
  std::vector<std::vector<std::array<uint32_t, 2>>> tagged;  // (region index, patch)
  // Region-local labels before each flooding (parallel to `tagged`).
  std::vector<std::vector<uint32_t>> before;
};

// Algorithm 1 on one region. `initial_seeds` (region-local indices) adds one patch without prior
// per entry before the first iteration (tests: plain VSA from given seeds); when empty and the
// region has no prior, the first patch is seeded at region triangle 0. Insertion follows. Merging
// is global (mergePatches in network.cpp). `record_tags` fills SvsaResult::tagged.
SvsaResult runSvsa(const Model& model, const MeshTopology& topology, const SvsaRegion& region,
                   const SvsaOptions& options, const std::vector<uint32_t>& initial_seeds = {},
                   bool insert = true, bool record_tags = false);

// ---- §5.2 Curves ------------------------------------------------------------------------------

struct Bezier {
  std::array<Vec3, 4> p;  // cubic control points, normalised model space
  Vec3 at(double t) const;
};

// Least-squares cubic Bézier fit of a polyline with fixed end points (chord-length parameters,
// a few Newton reparameterisation steps), split at the worst sample while its distance exceeds
// `tolerance` (normalised units). A closed polyline (first == last) is split in two first.
// Each returned Bézier covers samples [first_sample, last_sample] of the input.
struct BezierPiece {
  Bezier curve;
  uint32_t first_sample = 0, last_sample = 0;
  double max_error = 0;  // largest distance of a covered sample to the curve at its parameter
};
std::vector<BezierPiece> fitBeziers(const std::vector<Vec3>& points, double tolerance);

enum class CurveType : uint8_t {
  kPerceptual,   // between two parts (§4.1), or an open / non-manifold mesh boundary (D-exo-8)
  kNormalBased,  // between two patches of one part (§4.2)
};

// A run of a curve between two junctions of the patch boundaries: vertices[first_vertex ..
// last_vertex] of its curve, with the patches on either side (kNone: none, an open edge).
struct CurveSpan {
  uint32_t first_vertex = 0, last_vertex = 0;
  std::array<uint32_t, 2> patches{kNone, kNone};
};

// A curve of the network is a stroke (D-exo-21): a maximal chain of patch-boundary edges of one
// type that continues through every junction where two of its chains meet tangent-continuously
// (G1: the fitted Béziers' end tangents within NetworkOptions::stroke_turn_deg of straight).
struct Curve {
  CurveType type = CurveType::kPerceptual;
  std::vector<uint32_t> vertices;  // Model vertex chain (closed: front == back)
  std::vector<BezierPiece> beziers;
  // The patches on either side of its longest span (kNone: none); every span: `spans`.
  std::array<uint32_t, 2> patches{kNone, kNone};
  std::vector<CurveSpan> spans;    // in vertex order, covering the chain; at least one
  uint32_t component = 0;
  double length = 0;               // polyline length, normalised units
  double sharpness = 0;            // mean |ΔN| angle across the chain's edges, radians
  bool closed = false;
};

// ---- The network ------------------------------------------------------------------------------

enum class Order {
  kExtremities,  // roots at extremity parts (degree <= 1 in the part graph), breadth first
  kCore,         // the reverse: roots at the most central part, towards the extremities
};

struct NetworkOptions {
  PartOptions parts;
  SvsaOptions svsa;
  Order order = Order::kExtremities;
  // Greedy merging to this many patches over the whole model (0: no merging). Patches containing
  // a prior are never merged with each other (D-exo-6).
  uint32_t patch_budget = 0;
  // D-exo-24: the network's scale, at most max_curves curves (strokes). Adjacent patches are merged
  // in §4.3's greedy order over the whole model, across parts, with the sharp length (normals more
  // than parts.crease_angle_deg apart) of the shared boundary as the first key: smooth boundaries
  // go first, by the rise of the L2,1 error; then sharp merges and dropped boundary strokes
  // compete by the feature length they lose. 0: no budget (the default, D-exo-20). The paper's
  // abstractions have 10–100 curves (§6).
  uint32_t max_curves = 0;
  // D-exo-18: a normal-based curve that ends away from every perceptual curve and from the mesh
  // boundary (a junction of three patches inside a part) is fragmentation (§4.3, Fig. 6B); the least important curve at such a
  // junction is removed by merging its two patches until none is left. false: keep S-VSA's junctions.
  bool join_fragments = true;
  // Prior arcs (§4.2) shorter than this share of the region's boundary length are dropped, and a
  // region keeps at most max_priors of the longest (D-exo-10).
  double min_prior_share = 0.08;
  uint32_t max_priors = 4;
  // Bézier tolerance, fraction of the model's bounding-box diagonal (§5.2: "least squares sense").
  // 1.2% smooths the staircase of patch boundaries on coarse meshes (§5.2: the fit "removes minor
  // artifacts (e.g., jagged edges)"; D-exo-7).
  double bezier_tolerance = 0.012;
  // D-exo-21: chains of one type meeting at a junction continue as one curve (stroke) when their
  // fitted end tangents turn by at most this angle (degrees; 0: every junction ends a curve).
  double stroke_turn_deg = 30.0;
  // D-exo-27: a boundary stroke (open, non-manifold or folded edges) lying for 80% of its vertices
  // within this distance (fraction of the bounding-box diagonal) of a longer boundary stroke is the
  // other side of a crack and is dropped (0: keep both sides).
  double crack_twin_distance = 0.002;
};

struct StageTiming {
  std::string name;
  double ms = 0;
};

struct PatchInfo {
  uint32_t part = 0;
  Vec3 normal;
  double area = 0;
  double distortion = 0;
  int prior = -1;  // -1: inserted or the first patch of a part without priors
};

struct PartInfo {
  uint32_t component = 0;
  double area = 0;
  uint32_t order = 0;               // processing rank (select and propagate)
  uint32_t priors = 0;              // prior arcs it received
  std::vector<uint32_t> neighbours; // adjacent parts, ascending
};

struct Network {
  std::vector<uint32_t> triangle_part;   // per Model triangle
  std::vector<uint32_t> triangle_patch;  // per Model triangle (global patch index)
  std::vector<PartInfo> parts;
  std::vector<PatchInfo> patches;
  std::vector<Curve> curves;
  std::vector<StageTiming> timings;
  double diagonal = 0;                  // model bounding-box diagonal (normalised units)
  int svsa_iterations = 0;
  uint32_t merges = 0;
  // The level of the network (D-exo-24): the curve budget it was cut to (NetworkOptions::max_curves,
  // 0: the full network) and the curve count of the full network.
  uint32_t curve_budget = 0;
  uint32_t full_curves = 0;
};

// The whole view-independent pipeline. Fails with kEmptyScene (no triangle), kDeadlineExceeded.
// `shapes` is read for the congruence classes (reserved: the network is built per component today),
// `sharp_edges` are not needed for the construction (the creases are recomputed with
// PartOptions::crease_angle_deg) and serve the measures.
Result<Network> buildNetwork(const Model& model, const ShapeGraph& shapes,
                             const std::vector<SharpEdge>& sharp_edges, const RayScene& scene,
                             const NetworkOptions& options, const Deadline& deadline);

// Measures of issue #16 over a network.
struct NetworkMeasures {
  uint32_t curves = 0, perceptual = 0, normal_based = 0;
  // Normal-based curve end points that are not on a perceptual curve (paper's fragmentation).
  uint32_t fragmented_ends = 0, normal_ends = 0;
  // Crossing angles (degrees, 0..90) where a normal-based curve ends on or passes through the
  // inside of a perceptual one, between the tangents of their fitted Béziers (D-exo-22), and the
  // same meetings measured on the mesh polylines over two edges (the measure of sessions 7-8).
  // Meetings at a vertex where perceptual curves only end (a corner: no crossing direction) are
  // counted in corner_meetings and have no angle.
  std::vector<double> crossing_deg;
  std::vector<double> crossing_polyline_deg;
  uint32_t corner_meetings = 0;
  // Chains between junctions (the curves before D-exo-21 joined them into strokes).
  uint32_t chains = 0;
  double sharp_length = 0, sharp_covered = 0;  // sharp-edge length, share within one edge of a curve
};
NetworkMeasures measureNetwork(const Network& network, const Model& model,
                               const std::vector<SharpEdge>& sharp_edges);

}  // namespace bwthumb::engine::exo
