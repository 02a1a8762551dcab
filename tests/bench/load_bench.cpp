// SPDX-License-Identifier: GPL-3.0-or-later
// glTF loading speed: a synthetic 100k-triangle model as plain GLB, Draco and meshopt.
#include <benchmark/benchmark.h>

#include "bwthumb/core/gltf_loader.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace {

using bwthumb::test::GltfEncoding;

// One closed cylinder with 25,000 sides: 4 triangles per side = 100,000 triangles.
const bwthumb::test::SceneDesc& bigScene() {
  static const bwthumb::test::SceneDesc scene = [] {
    bwthumb::test::SceneDesc s;
    s.meshes.push_back(bwthumb::test::cylinderMesh("big", 1.0, 2.0, 25'000));
    s.nodes.push_back({"big", 0, bwthumb::engine::Mat4::identity()});
    return s;
  }();
  return scene;
}

void loadBench(benchmark::State& state, GltfEncoding encoding) {
  const bwthumb::test::GltfFile file = bwthumb::test::writeGltf(bigScene(), {encoding});
  const bwthumb::engine::ModelInput input = file.input();
  uint64_t triangles = 0;
  for (auto _ : state) {
    auto soup = bwthumb::engine::loadGltf(input, {}, {});
    if (!soup.ok()) {
      state.SkipWithError(soup.error().public_message.c_str());
      break;
    }
    triangles = soup->triangleCount();
    benchmark::DoNotOptimize(soup->positions.data());
  }
  state.counters["triangles"] = static_cast<double>(triangles);
  state.counters["file_bytes"] = static_cast<double>(
      file.model.size() + (file.resources.empty() ? 0 : file.resources.begin()->second.size()));
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * triangles));
}

BENCHMARK_CAPTURE(loadBench, glb, GltfEncoding::kGlb)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(loadBench, draco, GltfEncoding::kDraco)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(loadBench, meshopt, GltfEncoding::kMeshopt)->Unit(benchmark::kMillisecond);

}  // namespace
