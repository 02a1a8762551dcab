// SPDX-License-Identifier: GPL-3.0-or-later
// Patch graph stage (§5.2) on 1600 x 1600 buffers: a synthetic Voronoi scene (~500 patches with
// speckle) and a real render of the table scene.
#include <benchmark/benchmark.h>

#include "bwthumb/core/model.h"
#include "bwthumb/styles/bw/patches.h"
#include "bwthumb/core/render.h"
#include "canvas.h"
#include "scenes.h"

namespace bwthumb::engine {
namespace {

void BM_PatchGraphVoronoi1600(benchmark::State& state) {
  // 26 x 26 jittered cells, those inside the disc: about 500 patches.
  const test::Canvas canvas = test::voronoiCanvas(1600, 1600, 26, 11, 2000);
  size_t patches = 0, boundaries = 0;
  for (auto _ : state) {
    auto graph = buildPatchGraph(canvas.model(), canvas.buffers(), {}, Deadline::never());
    if (!graph.ok()) {
      state.SkipWithError("buildPatchGraph failed");
      return;
    }
    patches = graph->patches.size();
    boundaries = graph->boundaries.size();
    benchmark::DoNotOptimize(graph->patches.data());
  }
  state.counters["patches"] = static_cast<double>(patches);
  state.counters["boundaries"] = static_cast<double>(boundaries);
}
// Process CPU time: OpenCV may run the distance transform on its worker threads.
BENCHMARK(BM_PatchGraphVoronoi1600)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();

void BM_PatchGraphTable1600(benchmark::State& state) {
  auto model = buildModel(test::toSoup(test::table()), {});
  ViewParams view;
  auto camera = makeCamera(view, *model, 1600, 1600);
  auto buffers = renderBuffers(*model, *camera, {}, Deadline::never());
  if (!model.ok() || !camera.ok() || !buffers.ok()) {
    state.SkipWithError("render failed");
    return;
  }
  for (auto _ : state) {
    auto graph = buildPatchGraph(*model, *buffers, {}, Deadline::never());
    benchmark::DoNotOptimize(graph.ok());
  }
}
BENCHMARK(BM_PatchGraphTable1600)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();

}  // namespace
}  // namespace bwthumb::engine

