// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `sharp edges` (paper §6.1): the welded mesh's edges whose faces meet at a sharp angle.
// Decisions: docs/decisions/sharp-edges.md.
#pragma once

#include <cstdint>
#include <vector>

#include "bwthumb/core/limits.h"
#include "bwthumb/core/model.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

// §6.1 calls an edge sharp when its two faces meet at an "acute dihedral angle (< 80°)". Read
// literally (interior angle) that excludes right angles, the commonest feature of man-made shapes,
// which the paper's figures do draw. We therefore apply the 80° to the angle between the two face
// normals: an edge is sharp when the normals differ by more than 80° (interior angle below 100°).
// Decision D-sharp-1 in docs/decisions/sharp-edges.md.
struct SharpEdgeOptions {
  double min_normal_angle_deg = 80.0;
  // D-sharp-2: edges with three or more faces on two distinct half-planes (a surface stored
  // twice) are tested too, and flagged SharpEdge::non_manifold.
  bool non_manifold = true;
  // D-sharp-2: two faces of a non-manifold edge whose half-planes are within this angle are the
  // same surface twice (duplicated faces).
  double coincident_deg = 1.0;
  // D-sharp-3: bevels (findBevelEdges). Edges whose faces turn by at least bevel_min_step_deg
  // (and less than min_normal_angle_deg) are followed across the surface, perpendicular to the
  // edge, on both sides, for at most bevel_max_width (normalised model units: the longest side
  // spans 2) and bevel_max_crossings faces per side. 0 width: no bevel search.
  double bevel_max_width = 0.1;
  double bevel_min_step_deg = 15.0;
  uint32_t bevel_max_crossings = 8;
};

// A sharp edge of the welded mesh: two vertices and the component it belongs to.
struct SharpEdge {
  uint32_t v0 = 0, v1 = 0;
  uint32_t component = 0;
  bool non_manifold = false;  // three or more faces (D-sharp-2); §6.1's edges have two
  // D-sharp-3 (findBevelEdges only): the bevel's width, normalised model units: the surface
  // distance from the edge's midpoint, perpendicular to it, at which the faces reached on its two
  // sides differ by min_normal_angle_deg. 0: a sharp edge of §6.1.
  double bevel_width = 0;
  // D-sharp-3: how far (normalised model units, up to the walk's end) the surfaces on both sides
  // go on beyond the bevel without a step of bevel_min_step_deg: the smaller of the two.
  double bevel_extent = 0;
};

// Sharp edges of every component: manifold edges (exactly two faces) meeting at a sharp angle,
// and (SharpEdgeOptions::non_manifold) edges with three or more faces that lie on exactly two
// distinct half-planes meeting at an interior angle below 180° - min_normal_angle_deg (a surface
// stored twice, D-sharp-2; flagged non_manifold, so that the paper's path can leave them out).
// Other non-manifold edges and boundary edges are not sharp. Sorted by (component, v0, v1),
// v0 < v1.
// An edge with a degenerate face (normal not computable) is not sharp; when the two faces traverse
// the edge in the same direction (inconsistent winding) one normal is flipped before comparing.
// Vertex indices are Model::vertices indices (the welded mesh). Thread-safe.
std::vector<SharpEdge> findSharpEdges(const Model& model, const SharpEdgeOptions& options);

// D-sharp-3: the edges of bevels, i.e. strips of faces that together turn the surface by
// min_normal_angle_deg (the §6.1 threshold) within bevel_max_width although no single edge does.
// For every edge on exactly two distinct half-planes (manifold, or faces stored twice as in
// D-sharp-2) whose faces turn by at least bevel_min_step_deg and less than min_normal_angle_deg,
// and of which one face at least is narrower than bevel_max_width across the edge, the surface is
// walked from the edge's midpoint, perpendicular to the edge, on both sides
// (straightest path: across each face, then unfolded over the next edge; a boundary edge or one
// with three or more half-planes ends the walk on that side); the edge is returned with
// bevel_width = the smallest distance w, walked on both sides, at which the faces reached differ
// by more than min_normal_angle_deg (normals oriented along the walk, so winding and duplicated
// faces play no part), and bevel_extent = how far the two surfaces it joins go on beyond w
// without a step of bevel_min_step_deg (the smaller side; around a tube thinner than w the walk keeps turning and
// the extent is small). Edges without such a w up to bevel_max_width are not returned. A bevel is
// a sharp edge only at scales where w is below a pixel and the extent is not
// (FeatureLineOptions::bevel_px); the paper's path does not use them. Sorted by (component, v0, v1), v0 < v1. Thread-safe.
std::vector<SharpEdge> findBevelEdges(const Model& model, const SharpEdgeOptions& options);

}  // namespace bwthumb::engine
