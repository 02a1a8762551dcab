// SPDX-License-Identifier: GPL-3.0-or-later
// The exoskeleton style's `json` output (issue #16 item 6): parts, patches, 3D curves as Bézier
// control points in model (world) coordinates with their type, and the 2D visible pieces of one
// drawing in output pixels.
#pragma once

#include <nlohmann/json.hpp>

#include "bwthumb/core/model.h"
#include "bwthumb/styles/exo/draw.h"
#include "bwthumb/styles/exo/network.h"

namespace bwthumb::api {

// `drawing` may be null (the network alone). Coordinates: curves in the model's world space
// (normalised coordinates mapped back with Model::world_center / world_scale), pieces in pixels.
nlohmann::json exoJson(const engine::Model& model, const engine::exo::Network& network,
                       const engine::exo::Drawing* drawing);

}  // namespace bwthumb::api
