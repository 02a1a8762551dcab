// SPDX-License-Identifier: GPL-3.0-or-later
// The fill style's `json` output (issue #17 item 5): per segment its components, congruence class,
// the evidence of §5.1 (PCA axes and eigenvalues, RANSAC primitives, shape class), the ranking of
// §5.3 with its reasons, the chosen pattern and the parameters it was generated with; then the
// whole model's pieces, connectors, voxel size, timings and warnings.
#pragma once

#include <nlohmann/json.hpp>

#include "bwthumb/core/model.h"
#include "bwthumb/styles/fill/fill.h"

namespace bwthumb::api {

// Points (centroids, primitive points, pattern origins) in the model's world coordinates; lengths
// (radii, spacing, thickness, epsilon) in world units; eigenvalues in world units squared; axes
// are unit directions (the normalisation is a uniform scale). `voxel` is in world units too.
nlohmann::json fillJson(const engine::Model& model, const engine::fill::Stylized& stylized);

}  // namespace bwthumb::api
