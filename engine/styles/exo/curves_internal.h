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

}  // namespace bwthumb::engine::exo
