// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `congruence` (paper §5.1, after Yang et al. 2015): congruent components, the shape graph.
// Decisions: docs/decisions/congruence.md.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

struct CongruenceOptions {
  // Relative OBB extent mismatch allowed before the shape test is even tried: half-extent k of two
  // components may differ by extent_tolerance * max(a_k, b_k, 0.05 * longest half-extent).
  double extent_tolerance = 0.05;
  // Shape test (D-congruence-2): after aligning OBB frames by the 4 proper axis flips (and the
  // axis permutations / in-plane rotations among near-equal extents, then ICP), the RMS
  // point-to-surface distance, both directions, relative to the larger OBB diagonal, must be below
  // shape_tolerance, and the maximum below 3 * shape_tolerance. Reflective symmetry does not make
  // parts congruent (§5.1, Fig. 12; D-congruence-1): a pass is accepted only for a proper rigid
  // motion (determinant +1). When no proper alignment fits directly, the same alignments with one
  // axis reflected are tried before ICP; one that fits marks a mirror image, not congruent, and
  // skips ICP (D-congruence-7, ShapeGraph::mirror_images).
  double shape_tolerance = 0.02;
  uint32_t max_sample_points =
      256;  // points per component for the shape test (clamped to 8..65536)
  // Loose pre-filter (D-congruence-3): vertex and triangle counts may differ by this factor
  // (tessellations of the same shape differ), surface areas by area_tolerance (relative).
  double max_count_ratio = 2.0;
  double area_tolerance = 0.1;
  // When exactly two extents are near-equal, also try rotations about the third axis in steps of
  // this many degrees (0 disables; D-congruence-2).
  double sweep_step_deg = 15.0;
  uint32_t icp_iterations = 8;  // refinement steps when no OBB alignment passes directly
  // Threads for the congruence frames (0: hardware concurrency); the result does not depend on it.
  unsigned threads = 1;
  // Shortcuts that reach the same verdicts at less cost: a shape test between rigid copies that
  // their frames certify is skipped (D-congruence-8); distance queries stop at the first surface
  // point within the RMS threshold where that decides the test, and the frame fit drops points
  // deep inside the hull (D-congruence-9). False runs the full computation everywhere; the graph
  // is the same either way (tests compare the two).
  bool shortcuts = true;
};

// Undirected shape graph G_s of §5.1, stored as equivalence classes (congruence is treated as
// transitive: connected components of the pairwise-congruent graph).
struct ShapeGraph {
  std::vector<uint32_t> component_class;       // class id per component
  std::vector<std::vector<uint32_t>> classes;  // components per class, sorted
  std::vector<std::array<uint32_t, 2>> edges;  // pairwise congruent components (i < j)
  uint64_t shape_tests = 0;                    // geometric tests performed (statistics)
  uint64_t candidate_pairs = 0;  // pairs that passed the OBB/count pre-filter (statistics)
  uint64_t instanced = 0;        // components joined by the reused-mesh rule (statistics)
  uint64_t mirror_images = 0;    // shape tests that found a mirror image (D-congruence-7)
  uint64_t without_partner = 0;  // components no other passes the count/area pre-filter with
  uint64_t certified_copies = 0;  // shape tests decided by the rigid-copy certificate (D-congruence-8)
  // False when the deadline expired during the stage: then component_class, classes and edges are
  // empty (never a partial answer) and the caller must abandon the job (D-congruence-5).
  bool complete = true;
};

// Congruence classes of the model's components (§5.1, following Yang et al. 2015):
//  - components that are the same local component of the same glTF mesh, placed by transforms
//    that differ by a rigid motion (no mirroring, no scaling), are congruent without a test; the
//    class lists them as a chain of edges (D-congruence-4);
//  - other components are compared by OBB extents, counts and area, then by the shape test above
//    (decided by a certificate instead between rigid copies found through their index structure,
//    with the same verdict; D-congruence-8),
//    against one representative per existing class (greedy leader clustering over components
//    sorted by extent; D-congruence-3), so the number of shape tests grows with n times the number
//    of classes of similar size, not with n^2.
// When `deadline` expires (checked every few tests) returns a graph with complete == false and no
// classes; a partial graph is never returned. Deterministic (seeded sampling). Thread-safe (no
// shared state).
ShapeGraph findCongruentComponents(const Model& model, const CongruenceOptions& options,
                                   const Deadline& deadline);

}  // namespace bwthumb::engine
