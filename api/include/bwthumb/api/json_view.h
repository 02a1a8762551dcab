// SPDX-License-Identifier: GPL-3.0-or-later
// JSON views of engine results: `bwthumb inspect`, and the `json` output format (patches,
// boundaries, labels, energy terms, solver statistics) for debugging and research.
#pragma once

#include <nlohmann/json.hpp>

#include "bwthumb/engine.h"

namespace bwthumb::api {

// Load report + welded model summary; components with their node and mesh names.
nlohmann::json inspectJson(const engine::LoadReport& report, const engine::Model& model,
                           const engine::ShapeGraph* shapes = nullptr);

// The analysis and one output's labelling.
nlohmann::json layoutJson(const engine::Analysis& analysis, const engine::Output& output);

// The view a job used: angles, up axis, and for view=auto every candidate's score terms.
nlohmann::json viewChoiceJson(const engine::ViewChoice& choice);
// The X-Bwthumb-View header value: "azimuth=35; elevation=25; up=+y" (up=auto: "up=auto(x,y,z)"),
// then "; auto=view", "; auto=up" or "; auto=view,up" when chosen automatically.
std::string viewHeader(const engine::ViewChoice& choice);

nlohmann::json timingsJson(const std::vector<engine::StageTime>& timings);

}  // namespace bwthumb::api
