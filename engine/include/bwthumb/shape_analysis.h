// SPDX-License-Identifier: GPL-3.0-or-later
// Stage 4 (paper §5.1, §6.1): congruent components (the shape graph) and sharp edges.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "bwthumb/limits.h"
#include "bwthumb/model.h"
#include "bwthumb/result.h"

namespace bwthumb::engine {

struct CongruenceOptions {
  // Relative OBB extent mismatch allowed before the shape test is even tried.
  double extent_tolerance = 0.05;
  // Shape test: after aligning OBB frames (all 4 proper axis flips, plus the 4 mirrored ones),
  // the RMS/maximum nearest-point distance, relative to the component's OBB diagonal, must be below
  // this.
  double shape_tolerance = 0.02;
  uint32_t max_sample_points = 256;   // points sampled per component for the shape test
};

// Undirected shape graph G_s of §5.1, stored as equivalence classes (congruence is treated as
// transitive: connected components of the pairwise-congruent graph).
struct ShapeGraph {
  std::vector<uint32_t> component_class;               // class id per component
  std::vector<std::vector<uint32_t>> classes;          // components per class, sorted
  std::vector<std::array<uint32_t, 2>> edges;          // pairwise congruent components (i < j)
  uint64_t shape_tests = 0;                            // geometric tests performed (statistics)
};

ShapeGraph findCongruentComponents(const Model& model, const CongruenceOptions& options,
                                   const Deadline& deadline);

// §6.1 calls an edge sharp when its two faces meet at an "acute dihedral angle (< 80°)". Read
// literally (interior angle) that excludes right angles, the commonest feature of man-made shapes,
// which the paper's figures do draw. We therefore apply the 80° to the angle between the two face
// normals: an edge is sharp when the normals differ by more than 80° (interior angle below 100°).
// Decision D5 in docs/decisions.md.
struct SharpEdgeOptions {
  double min_normal_angle_deg = 80.0;
};

// A sharp edge of the welded mesh: two vertices and the component it belongs to.
struct SharpEdge {
  uint32_t v0 = 0, v1 = 0;
  uint32_t component = 0;
};

// Sharp edges of every component: manifold edges (exactly two faces) meeting at a sharp angle.
// Boundary and non-manifold edges are not sharp. Sorted by (component, v0, v1), v0 < v1.
std::vector<SharpEdge> findSharpEdges(const Model& model, const SharpEdgeOptions& options);

}  // namespace bwthumb::engine
