// SPDX-License-Identifier: GPL-3.0-or-later
// Layout stage (paper §6): BP + ICM on seeded random patch graphs of 20, 200 and 2000 patches
// (one with a single congruence class, i.e. dense consistency), exact branch and bound on 20.
#include <benchmark/benchmark.h>

#include "bwthumb/styles/bw/layout.h"
#include "random_patch_graph.h"

namespace bwthumb::engine {
namespace {

test::RandomGraph benchGraph(uint32_t patches, bool single_class) {
  test::RandomGraphOptions ro;
  ro.patches = patches;
  ro.single_class = single_class;
  return test::makeRandomGraph(1234 + patches, ro);
}

void reportStats(benchmark::State& state, const Labels& l) {
  state.counters["iterations"] = l.stats.iterations;
  state.counters["converged"] = l.stats.converged ? 1 : 0;
  state.counters["nodes"] = static_cast<double>(l.stats.nodes_explored);
  state.counters["boundaries"] = static_cast<double>(l.halo.size());
}

void BM_LayoutBp(benchmark::State& state) {
  const test::RandomGraph rg =
      benchGraph(static_cast<uint32_t>(state.range(0)), state.range(1) != 0);
  LayoutOptions o;
  o.force_bp = true;
  Labels l;
  for (auto _ : state) {
    l = optimizeLayout(rg.graph, rg.shapes, o);
    benchmark::DoNotOptimize(l.energy);
  }
  reportStats(state, l);
}
BENCHMARK(BM_LayoutBp)
    ->ArgNames({"patches", "single_class"})
    ->Args({20, 0})
    ->Args({200, 0})
    ->Args({2000, 0})
    ->Args({2000, 1})
    ->Unit(benchmark::kMillisecond);

void BM_LayoutExact(benchmark::State& state) {
  const test::RandomGraph rg =
      benchGraph(static_cast<uint32_t>(state.range(0)), state.range(1) != 0);
  const LayoutOptions o;
  Labels l;
  for (auto _ : state) {
    l = solveExact(rg.graph, rg.shapes, o);
    benchmark::DoNotOptimize(l.energy);
  }
  reportStats(state, l);
}
BENCHMARK(BM_LayoutExact)
    ->ArgNames({"patches", "single_class"})
    ->Args({20, 0})
    ->Args({20, 1})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace bwthumb::engine
