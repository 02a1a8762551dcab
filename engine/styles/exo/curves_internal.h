// SPDX-License-Identifier: GPL-3.0-or-later
// Engine-internal entry points of the exoskeleton's curve stage.
#pragma once

#include <vector>

#include "bwthumb/styles/exo/network.h"

namespace bwthumb::engine::exo {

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
