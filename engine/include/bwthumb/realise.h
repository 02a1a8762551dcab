// SPDX-License-Identifier: GPL-3.0-or-later
// Stage 7 (paper §6.1, §6.2): feature lines and the realised black-and-white raster.
#pragma once

#include <cstdint>
#include <vector>

#include "bwthumb/layout.h"
#include "bwthumb/patches.h"
#include "bwthumb/render.h"
#include "bwthumb/shape_analysis.h"

namespace bwthumb::engine {

struct FeatureLineOptions {
  double w_f = 10.0;  // §6.1: keep a line when Length > W_F * Width
};

// A traced 2D feature line: a connected run of projected sharp-edge pixels inside one patch.
struct FeatureLine {
  uint32_t patch = 0;
  double length_px = 0;                 // traced length in analysis pixels
  std::vector<uint32_t> pixels;         // pixel indices (y * width + x) on the line
  bool kept = false;                    // passed Length > W_F*Width and D(P_L) > Width
};

// Projects the visible sharp edges into the patch image (depth-tested against the buffers), traces
// them into lines per patch, and decides which are kept at `width_px`.
std::vector<FeatureLine> traceFeatureLines(const Model& model, const Camera& camera,
                                           const RenderBuffers& buffers, const PatchGraph& graph,
                                           const std::vector<SharpEdge>& edges, double width_px,
                                           const FeatureLineOptions& options);

// The realised layout at the analysis resolution.
enum Pixel : uint8_t { kPixBlack = 0, kPixWhite = 1, kPixBackground = 2 };

struct LayoutImage {
  int width = 0, height = 0;
  std::vector<uint8_t> pixels;   // Pixel per analysis pixel
  uint32_t halos_drawn = 0;
  uint32_t lines_drawn = 0;
};

// Colours patches by their labels, sculpts halos (disk of radius Width on the occluded patch along
// each enabled boundary) and feature lines (disk of radius Width/2), each in the colour opposite to
// the patch they cut (§6.2).
LayoutImage realiseLayout(const PatchGraph& graph, const Labels& labels,
                          const std::vector<FeatureLine>& lines, double width_px);

}  // namespace bwthumb::engine
