// SPDX-License-Identifier: GPL-3.0-or-later
#include "random_patch_graph.h"

#include <algorithm>
#include <random>
#include <set>
#include <utility>

namespace bwthumb::test {

RandomGraph makeRandomGraph(uint32_t seed, const RandomGraphOptions& options) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  RandomGraph out;
  engine::PatchGraph& g = out.graph;
  const uint32_t n = std::max<uint32_t>(options.patches, 1);
  out.components = std::max<uint32_t>(1, static_cast<uint32_t>(n * options.components_ratio));
  std::uniform_int_distribution<uint32_t> pick_component(0, out.components - 1);

  g.patches.resize(n);
  double area_sum = 0;
  for (engine::Patch& p : g.patches) {
    p.component = pick_component(rng);
    p.area = 0.02 + unit(rng) * unit(rng);  // skewed towards small patches
    area_sum += p.area;
    p.max_dt_px = 40.0 * unit(rng);
    p.perimeter_px = 50.0 + 400.0 * unit(rng);
    p.background_px = unit(rng) < options.background_probability ? p.perimeter_px * unit(rng) : 0.0;
  }
  for (engine::Patch& p : g.patches) p.area /= area_sum;

  std::set<std::pair<uint32_t, uint32_t>> used;
  auto addBoundary = [&](uint32_t a, uint32_t b) {
    if (a == b || !used.insert({std::min(a, b), std::max(a, b)}).second) return;
    engine::Boundary bd;
    const bool a_front = unit(rng) < 0.5;
    bd.front = a_front ? a : b;
    bd.back = a_front ? b : a;
    bd.length = 0.05 + 0.95 * unit(rng);
    bd.depth_diff = unit(rng) < 0.3 ? 0.0 : unit(rng);
    g.boundaries.push_back(bd);
    if (unit(rng) < options.inclusion_probability) g.inclusions.push_back({bd.front, bd.back});
  };
  for (uint32_t i = 1; i < n; ++i)
    addBoundary(i, std::uniform_int_distribution<uint32_t>(0, i - 1)(rng));
  const uint32_t extra = static_cast<uint32_t>(n * options.extra_edge_ratio);
  std::uniform_int_distribution<uint32_t> pick_patch(0, n - 1);
  for (uint32_t e = 0; e < extra; ++e) addBoundary(pick_patch(rng), pick_patch(rng));

  engine::ShapeGraph& s = out.shapes;
  const uint32_t classes =
      options.single_class
          ? 1
          : std::max<uint32_t>(1, static_cast<uint32_t>(out.components * options.classes_ratio));
  std::uniform_int_distribution<uint32_t> pick_class(0, classes - 1);
  s.component_class.resize(out.components);
  s.classes.assign(classes, {});
  for (uint32_t c = 0; c < out.components; ++c) {
    s.component_class[c] = pick_class(rng);
    s.classes[s.component_class[c]].push_back(c);
  }
  return out;
}

}  // namespace bwthumb::test
