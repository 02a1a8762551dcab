// SPDX-License-Identifier: GPL-3.0-or-later
// Stage 6 (paper §6, Eq. 1-13): labelling of patch colours and halos by max-product belief
// propagation, with an exact solver for small graphs; user colour constraints (§6.4).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "bwthumb/patches.h"
#include "bwthumb/shape_analysis.h"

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
  std::map<uint32_t, Color> fixed;  // component index -> colour (§6.4)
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
  double energy = 0;           // f of Eq. 1
  double energy_neighbor = 0, energy_consistency = 0, energy_background = 0;
  SolverStats stats;
};

TripletScores tripletScores(const PatchGraph& graph, uint32_t boundary, const LayoutOptions& options);

// f of Eq. 1 for a complete labelling (halos as given).
double layoutEnergy(const PatchGraph& graph, const ShapeGraph& shapes, const Labels& labels,
                    const LayoutOptions& options, double* neighbor = nullptr,
                    double* consistency = nullptr, double* background = nullptr);

// Maximises Eq. 1. Exact when small (or never when force_bp), otherwise max-product BP in the log
// domain on the pairwise graph (halo labels maximised out per triplet, then read back).
Labels optimizeLayout(const PatchGraph& graph, const ShapeGraph& shapes, const LayoutOptions& options);

// Exact maximiser (branch and bound). Precondition: free variables <= 40.
Labels solveExact(const PatchGraph& graph, const ShapeGraph& shapes, const LayoutOptions& options);

}  // namespace bwthumb::engine
