// SPDX-License-Identifier: GPL-3.0-or-later
// Engine-internal entry points of the exoskeleton's curve stage.
#pragma once

#include <vector>

#include "bwthumb/styles/exo/network.h"

namespace bwthumb::engine::exo {

// An edge of the network: between two patches, or on the surface's boundary (open, non-manifold or
// folded edges, D-exo-8, D-exo-23; p1 = part1 = kNone). p0 < p1; part0 / part1 are the parts of the
// triangles of p0 / p1; angle is the angle between the two face normals (0 on the boundary).
struct NetEdge {
  uint32_t a, b;
  uint32_t p0, p1;
  uint32_t part0, part1;
  CurveType type;
  double angle;
  uint32_t component;
};

// The network edges of a labelled mesh (seams and covered edges removed, D-exo-8, D-exo-23), in
// ascending (a, b) order.
std::vector<NetEdge> networkEdges(const Model& model, const MeshTopology& topo,
                                  const std::vector<uint32_t>& triangle_part,
                                  const std::vector<uint32_t>& triangle_patch);

// `edges` after unions of patches and parts (patch_root / part_root: the representative of every
// patch / part): edges inside one patch disappear, the rest take their roots and their type
// (perceptual when the two parts differ). Order kept.
std::vector<NetEdge> mergedEdges(const std::vector<NetEdge>& edges, const std::vector<uint32_t>& patch_root,
                                 const std::vector<uint32_t>& part_root);

// Chains of network edges between junctions (a vertex where the edge count is not 2 or the pair of
// patches changes), each fitted with fitBeziers(tolerance) when `fit`. Deterministic order.
std::vector<Curve> chainEdges(const Model& model, const std::vector<NetEdge>& edges, double tolerance, bool fit);

// Curves of a labelled mesh: every edge between two patches or on an open / non-manifold
// boundary, chained between junctions (a vertex where the edge count is not 2 or the pair of
// patches changes), each chain fitted with fitBeziers(tolerance) when `fit` (otherwise the
// chains only, for counting: `beziers` stays empty). Deterministic order.
std::vector<Curve> extractCurves(const Model& model, const MeshTopology& topo,
                                 const std::vector<uint32_t>& triangle_part,
                                 const std::vector<uint32_t>& triangle_patch, double tolerance,
                                 bool fit = true);

// D-exo-21: joins the fitted chains of extractCurves into strokes. At every vertex where chain ends
// meet, pairs of ends of one type and one component whose Bézier end tangents are within
// turn_deg of straight continuation are joined, the straightest pair first, each end at most once;
// a vertex where an end stays unpaired is a junction. Each chain becomes one span of its stroke.
// turn_deg <= 0 returns the chains unchanged. Deterministic.
std::vector<Curve> linkStrokes(const Model& model, std::vector<Curve> chains, double turn_deg);

}  // namespace bwthumb::engine::exo
