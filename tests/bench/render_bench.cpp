// SPDX-License-Identifier: GPL-3.0-or-later
// Stage 3 speed: Embree BVH build alone, and build + one primary ray per pixel, on a synthetic
// field of closed cylinders (~100k or ~1M triangles), one thread and all threads, LOW vs MEDIUM.
//
//   bwthumb_bench --benchmark_filter=Render
//
// Counters: build_ms / trace_ms are the stage's own timings (RenderBuffers::build_seconds,
// trace_seconds) averaged over the iterations.
#include <benchmark/benchmark.h>

#include <map>

#include "bwthumb/core/model.h"
#include "bwthumb/core/render.h"
#include "scenes.h"

namespace bwthumb::engine {
namespace {

// side x side cylinders of `segments` sides (4 * segments triangles each) on a grid, alternately
// tilted so that the BVH is not trivially axis aligned.
const Model& cylinderField(int side, int segments) {
  static std::map<std::pair<int, int>, Model> cache;
  auto key = std::pair{side, segments};
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  test::SceneDesc scene;
  scene.meshes.push_back(test::cylinderMesh("c", 0.4, 1.5, segments));
  for (int i = 0; i < side; ++i)
    for (int j = 0; j < side; ++j)
      scene.nodes.push_back({"c", 0,
                             test::translation({double(i), 0.3 * ((i + j) % 3), double(j)}) *
                                 test::rotationZ(((i * 7 + j * 3) % 5) * 9.0)});
  auto model = buildModel(test::toSoup(scene), {});
  if (!model.ok()) std::abort();
  return cache.emplace(key, std::move(model).value()).first->second;
}

const Model& model100k() { return cylinderField(20, 64); }   // 102,400 triangles
const Model& model1M() { return cylinderField(50, 100); }    // 1,000,000 triangles

void run(benchmark::State& state, const Model& model, int side, BuildQuality quality,
         unsigned threads) {
  auto camera = makeCamera(ViewParams{}, model, side, side);
  if (!camera.ok()) std::abort();
  RenderOptions options;
  options.threads = threads;
  options.build_quality = quality;
  double build = 0, trace = 0;
  for (auto _ : state) {
    auto buffers = renderBuffers(model, *camera, options, Deadline::never());
    if (!buffers.ok()) std::abort();
    build += buffers->build_seconds;
    trace += buffers->trace_seconds;
    benchmark::DoNotOptimize(buffers->hit_pixels);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["build_ms"] = 1e3 * build / n;
  state.counters["trace_ms"] = 1e3 * trace / n;
  state.counters["tris"] = static_cast<double>(model.triangles.size());
  state.SetItemsProcessed(state.iterations() * int64_t(side) * side);
}

BuildQuality qualityArg(int64_t q) {
  return q == 0 ? BuildQuality::kLow : q == 1 ? BuildQuality::kMedium : BuildQuality::kAuto;
}

// Args: model (0: 100k, 1: 1M), image side, quality (0 low, 1 medium, 2 auto), threads (0 = all).
void BM_Render(benchmark::State& state) {
  const Model& model = state.range(0) == 0 ? model100k() : model1M();
  run(state, model, static_cast<int>(state.range(1)),
      qualityArg(state.range(2)), static_cast<unsigned>(state.range(3)));
}

// BVH build alone: a 1x1 image (one ray) so the call is the device, scene and BVH build.
void BM_RenderBuildOnly(benchmark::State& state) {
  const Model& model = state.range(0) == 0 ? model100k() : model1M();
  run(state, model, 1, qualityArg(state.range(1)), static_cast<unsigned>(state.range(2)));
}

BENCHMARK(BM_RenderBuildOnly)
    ->ArgNames({"model", "quality", "threads"})
    ->ArgsProduct({{0, 1}, {0, 1}, {1, 0}})
    ->Unit(benchmark::kMillisecond);

BENCHMARK(BM_Render)
    ->ArgNames({"model", "side", "quality", "threads"})
    ->ArgsProduct({{0}, {256, 1024, 1600}, {0, 1, 2}, {1, 0}})
    ->Unit(benchmark::kMillisecond);

BENCHMARK(BM_Render)
    ->ArgNames({"model", "side", "quality", "threads"})
    ->ArgsProduct({{1}, {1600}, {0, 1, 2}, {1, 0}})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace bwthumb::engine

