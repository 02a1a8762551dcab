// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `layout` (paper §6, Eq. 1-13): labelling of patch colours and halos by max-product belief
// propagation, with an exact solver for small graphs; user colour constraints (§6.4).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "bwthumb/core/model.h"
#include "bwthumb/styles/bw/patches.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"

namespace bwthumb::engine {

enum Color : uint8_t { kBlack = 0, kWhite = 1 };

struct LayoutOptions {
  double width_px = 5.0;     // Width: minimum recognisable patch width in analysis pixels (§6.3)
  double w_n = 1.0;          // Eq. 1 weights
  double w_c = 1.0;
  double w_b = 5.0;
  double w_inclusion = 1.5;  // W_I, Eq. 5
  double s_merge = 1e-8;     // Eq. 8
  double s_invalid = 0.0;    // Eq. 9
  uint32_t bp_max_iterations = 200;
  double bp_damping = 0.5;
  double bp_tolerance = 1e-9;
  // Use the exact solver when the number of free patch variables is at most this (branch and bound
  // over colours; halos are maximised out per boundary).
  uint32_t exact_max_variables = 22;
  bool force_bp = false;     // tests: run BP even where exact is cheap
  // Consistency (Eq. 12) is dense within a class. BP uses one pairwise factor per pair for classes
  // with at most this many free patches; larger classes link each free patch only to the
  // `consistency_partners` largest-area free patches of its class (decision D-layout-2). The energy
  // (layoutEnergy) and the final ICM pass always use every pair.
  uint32_t consistency_dense_max = 256;
  uint32_t consistency_partners = 32;
  std::map<uint32_t, Color> fixed;  // component index -> colour (§6.4)
  // D-quality-6 (size policy): after the solver, every congruence class whose visible members are
  // one free patch each gets one colour for all of them, the better of black and white by Eq. 1
  // (halos re-derived). false: the paper's optimum.
  bool tie_congruent = false;
};

// Scores of the four triplet types for one boundary, Eq. 2-9 (already multiplied by nothing: the
// caller applies w_n).
struct TripletScores {
  double contrast = 0, halo = 0, merge = 0, invalid = 0;
};

struct SolverStats {
  std::string solver;          // "exact", "bp", or "trivial"
  uint32_t variables = 0;      // free patch variables
  uint32_t iterations = 0;     // BP iterations
  bool converged = false;
  uint64_t nodes_explored = 0; // exact solver
};

struct Labels {
  std::vector<uint8_t> color;  // per patch: kBlack / kWhite
  std::vector<uint8_t> halo;   // per boundary: 1 = halo enabled (Table 1)
  // Per boundary: 1 = the halo is cut into the front patch (D-quality-10, sideCongruentHalos);
  // empty or 0: into the occluded (back) patch, as §6.2.
  std::vector<uint8_t> halo_side;
  double energy = 0;           // f of Eq. 1
  // Unweighted f_n, f_c, f_b (Eq. 10, 12, 13): energy = w_n*f_n + w_c*f_c + w_b*f_b.
  double energy_neighbor = 0, energy_consistency = 0, energy_background = 0;
  SolverStats stats;
};

// Eq. 2-9 for boundary `boundary` (front = P_i, back = P_j). Inclusion (Eq. 5) applies when the two
// patches are joined by an inclusion edge in either direction (decision D-layout-3).
// Precondition: boundary < graph.boundaries.size().
TripletScores tripletScores(const PatchGraph& graph, uint32_t boundary, const LayoutOptions& options);

// f of Eq. 1 for a complete labelling (halos as given). Optional outputs receive the unweighted
// f_n, f_c, f_b. Precondition: labels.color has one entry per patch, labels.halo one per boundary.
// Consistency is summed over all unordered pairs of distinct patches of one class (O(n log n)).
// Patches whose component has no entry in shapes.component_class are congruent only to patches
// of their own component.
double layoutEnergy(const PatchGraph& graph, const ShapeGraph& shapes, const Labels& labels,
                    const LayoutOptions& options, double* neighbor = nullptr,
                    double* consistency = nullptr, double* background = nullptr);

// Maximises Eq. 1. Exact when small (or never when force_bp), otherwise max-product BP in the log
// domain on the pairwise graph (halo labels maximised out per triplet, then read back), followed by
// a greedy single-flip (ICM) pass that only accepts energy increases. Without any interaction
// between free patches the "trivial" solver picks each colour from its unary terms. Patches of a
// component in options.fixed keep that colour (§6.4). Deterministic; ties prefer black.
// Thread safety: pure function of its arguments.
Labels optimizeLayout(const PatchGraph& graph, const ShapeGraph& shapes, const LayoutOptions& options);

// Exact maximiser (branch and bound over the free colours, halos maximised out, independent
// sub-graphs solved separately). Among equal optima, black is tried first at every branch.
// Precondition: free variables <= 40.
Labels solveExact(const PatchGraph& graph, const ShapeGraph& shapes, const LayoutOptions& options);

// D-quality-5: bases (a ground plate, a cloth, a stand) that other parts stand on, for the size
// policy's §6.4 constraint "base = white". A component is a base when it covers at least
// `min_share` of the foreground pixels and components covering at least `min_supported_share`
// together stand on it: each with its bottom (along `up`, normalised model space) above the middle
// of the base's height and the centre of its footprint inside the base's footprint; the base must
// be flat (height <= max_height_ratio of its wider horizontal side) and wider than what stands on it
// (the largest footprint box of one part <= max_parts_footprint of its own; parts of any size
// count, D-quality-11). Returns
// component indices, ascending. Pure function.
struct BaseOptions {
  double min_share = 0.15;            // base's share of the foreground pixels
  double min_supported_share = 0.01;  // summed share of the parts standing on it
  double min_part_share = 0.0;        // parts smaller than this are ignored
  double max_height_ratio = 0.5;      // base height / its wider horizontal side (flat)
  double max_parts_footprint = 0.8;   // one part's footprint box area / the base's footprint area
};
std::vector<uint32_t> findBases(const Model& model, const PatchGraph& graph, const Vec3& up,
                                const BaseOptions& options = {});

}  // namespace bwthumb::engine
