// SPDX-License-Identifier: GPL-3.0-or-later
// D-quality-5: parts standing on a base (§6.4 constraints chosen by the size policy).
#include <algorithm>
#include <cmath>

#include "bwthumb/styles/bw/layout.h"

namespace bwthumb::engine {

std::vector<uint32_t> findBases(const Model& model, const PatchGraph& graph, const Vec3& up,
                                const BaseOptions& options) {
  const size_t nc = model.components.size();
  if (nc < 2 || graph.foreground_px == 0) return {};
  std::vector<double> share(nc, 0.0);
  for (const Patch& p : graph.patches)
    if (p.component < nc) share[p.component] += static_cast<double>(p.pixels) / static_cast<double>(graph.foreground_px);
  // Two horizontal axes orthogonal to `up`.
  const Vec3 helper = std::abs(up.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  const Vec3 h0 = normalize(cross(up, helper)), h1 = cross(up, h0);
  struct Extent {
    double lo[3], hi[3];  // along up, h0, h1
  };
  std::vector<Extent> ext(nc);
  for (size_t c = 0; c < nc; ++c) {
    const Aabb& b = model.components[c].bounds;
    Extent& e = ext[c];
    const Vec3 axes[3] = {up, h0, h1};
    for (int k = 0; k < 3; ++k) {
      e.lo[k] = std::numeric_limits<double>::infinity();
      e.hi[k] = -std::numeric_limits<double>::infinity();
      for (int corner = 0; corner < 8; ++corner) {
        const Vec3 p{corner & 1 ? b.hi.x : b.lo.x, corner & 2 ? b.hi.y : b.lo.y, corner & 4 ? b.hi.z : b.lo.z};
        const double v = dot(p, axes[k]);
        e.lo[k] = std::min(e.lo[k], v);
        e.hi[k] = std::max(e.hi[k], v);
      }
    }
  }
  std::vector<uint32_t> bases;
  for (uint32_t c = 0; c < nc; ++c) {
    if (share[c] < options.min_share || model.components[c].bounds.empty()) continue;
    const Extent& base = ext[c];
    // Flat: no taller than options.max_height_ratio of its wider horizontal side.
    const double height = base.hi[0] - base.lo[0];
    const double wide = std::max(base.hi[1] - base.lo[1], base.hi[2] - base.lo[2]);
    if (!(height <= options.max_height_ratio * wide)) continue;
    const double middle = 0.5 * (base.lo[0] + base.hi[0]);
    Aabb parts;  // footprint of what stands on it (h0, h1 in x, y)
    double largest_part = 0;  // largest footprint box area of one part standing on it
    double supported = 0;
    for (uint32_t o = 0; o < nc; ++o) {
      if (o == c || share[o] < options.min_part_share || model.components[o].bounds.empty()) continue;
      const Extent& part = ext[o];
      const double cx = 0.5 * (part.lo[1] + part.hi[1]), cy = 0.5 * (part.lo[2] + part.hi[2]);
      if (part.lo[0] >= middle && cx >= base.lo[1] && cx <= base.hi[1] && cy >= base.lo[2] && cy <= base.hi[2]) {
        supported += share[o];
        parts.extend({part.lo[1], part.lo[2], 0});
        parts.extend({part.hi[1], part.hi[2], 0});
        largest_part = std::max(largest_part, (part.hi[1] - part.lo[1]) * (part.hi[2] - part.lo[2]));
      }
    }
    // Wider than what stands on it (a plate, not a pedestal of equal size).
    const double base_area = (base.hi[1] - base.lo[1]) * (base.hi[2] - base.lo[2]);
    const bool wider = !parts.empty() && largest_part <= options.max_parts_footprint * base_area;
    if (supported >= options.min_supported_share && wider) bases.push_back(c);
  }
  return bases;
}

}  // namespace bwthumb::engine
