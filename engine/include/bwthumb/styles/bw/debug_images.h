// SPDX-License-Identifier: GPL-3.0-or-later Debug visualisations of the render buffers (stage
// `render`), encoded as PNG for the gallery and tests. Every function returns the PNG file bytes,
// or an empty vector when encoding fails. Background pixels are white. Thread-safe (pure functions
// of their arguments).
#pragma once

#include <cstdint>
#include <vector>

#include "bwthumb/styles/bw/patches.h"
#include "bwthumb/core/render.h"

namespace bwthumb::engine {

// Triangle ids, each hashed to a stable saturated colour (never white).
std::vector<uint8_t> triangleIdPng(const RenderBuffers& buffers);
// Component ids, hashed to colours the same way (neighbouring ids get unrelated colours).
std::vector<uint8_t> componentIdPng(const RenderBuffers& buffers);
// Linear depth, grey from dark (nearest hit) to light (farthest hit), normalised per image.
std::vector<uint8_t> depthPng(const RenderBuffers& buffers);
// Geometric normals in model space as RGB = 0.5 + 0.5 n. This and shadedPng need buffers rendered
// with RenderOptions::normals; without them they return an empty vector.
std::vector<uint8_t> normalPng(const RenderBuffers& buffers);
// Grey Lambert shading with a head light (light along each pixel's view ray) plus a little
// ambient: intensity 0.15 + 0.85 |n . v|, mapped into [30, 225] so that no hit is pure white.
std::vector<uint8_t> shadedPng(const RenderBuffers& buffers, const Camera& camera);
// Patches (§5.2) each in its hashed colour, patch boundaries in black, background white.
std::vector<uint8_t> patchPng(const PatchGraph& graph);

}  // namespace bwthumb::engine
