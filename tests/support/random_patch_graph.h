// SPDX-License-Identifier: GPL-3.0-or-later
// Seeded random patch graphs for the layout stage's tests and benchmarks (only the fields the
// layout stage reads are filled).
#pragma once

#include <cstdint>

#include "bwthumb/styles/bw/patches.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"

namespace bwthumb::test {

struct RandomGraphOptions {
  uint32_t patches = 10;
  double extra_edge_ratio = 0.6;        // extra boundaries per patch beyond a spanning tree
  double components_ratio = 0.6;        // components per patch (several patches may share one)
  double classes_ratio = 0.5;           // congruence classes per component
  bool single_class = false;            // every component in one class (dense consistency)
  double inclusion_probability = 0.15;  // per boundary
  double background_probability = 0.5;  // per patch
};

struct RandomGraph {
  engine::PatchGraph graph;
  engine::ShapeGraph shapes;
  uint32_t components = 0;
};

// Deterministic for a given seed (std::mt19937).
RandomGraph makeRandomGraph(uint32_t seed, const RandomGraphOptions& options);

}  // namespace bwthumb::test
