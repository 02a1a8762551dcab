// SPDX-License-Identifier: GPL-3.0-or-later
// Stage 8: encoders of a realised layout into bytes.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bwthumb/realise.h"
#include "bwthumb/result.h"

namespace bwthumb::engine {

enum class Format { kPng, kGray, kSvg, kJson };
enum class Background { kWhite, kTransparent };

struct EncodeOptions {
  int width = 256, height = 256;   // output box in pixels; the layout is scaled to fit, centred
  Background background = Background::kWhite;
  bool invert = false;             // swap black and white (background stays as chosen)
  double width_px = 5.0;           // Width used for this layout (ties Potrace options, §6.3)
};

// Down-samples the layout to the output box. Returns 8-bit coverage of "ink" (black) per output
// pixel (0 = no ink, 255 = full ink) and 8-bit foreground coverage (for transparency).
struct Downsampled {
  int width = 0, height = 0;
  std::vector<uint8_t> ink;        // fraction of black in the footprint, 0..255
  std::vector<uint8_t> cover;      // fraction of non-background in the footprint, 0..255
};
Downsampled downsampleLayout(const LayoutImage& layout, int out_width, int out_height);

// png: 1-bit bilevel PNG (palette with transparency when background is transparent).
Result<std::vector<uint8_t>> encodePng(const LayoutImage& layout, const EncodeOptions& options);
// gray: 8-bit anti-aliased grayscale PNG at maximum compression (grey+alpha when transparent).
Result<std::vector<uint8_t>> encodeGray(const LayoutImage& layout, const EncodeOptions& options);
// svg: Potrace over the full-resolution layout, scaled to the output box; turdsize and alphamax
// derived from Width.
Result<std::string> encodeSvg(const LayoutImage& layout, const EncodeOptions& options);

}  // namespace bwthumb::engine
