// SPDX-License-Identifier: GPL-3.0-or-later
// §6.3: the minimum recognisable width and its relation to the output size.
#include <algorithm>
#include <cmath>

#include "bwthumb/engine.h"

namespace bwthumb::engine {

double widthForScale(double scale, double min_feature, uint32_t internal_long_side) {
  // §6.3: s = 1 -> Width 5, s = 0 -> Width 35 at the paper's 1600 px, linear in between;
  // min_feature replaces the 5, and Width scales with the analysis resolution.
  return (35.0 - 30.0 * std::clamp(scale, 0.0, 1.0)) * (min_feature / 5.0) *
         (static_cast<double>(internal_long_side) / 1600.0);
}

double widthForSize(uint32_t output_long_side, uint32_t internal_long_side, double min_feature) {
  // §6.3: the layout is down-sampled so that Width becomes min_feature output pixels.
  return min_feature * static_cast<double>(internal_long_side) / std::max<uint32_t>(1, output_long_side);
}

uint32_t sizeForWidth(double width_px, uint32_t internal_long_side, double min_feature) {
  return static_cast<uint32_t>(
      std::max(1.0, std::round(min_feature * static_cast<double>(internal_long_side) / width_px)));
}

}  // namespace bwthumb::engine
