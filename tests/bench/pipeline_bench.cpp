// SPDX-License-Identifier: GPL-3.0-or-later
// Speed of the stages the other suites do not cover, and of the whole pipeline:
//   - load (glTF bytes -> MeshSoup) for glb, separate .gltf+.bin, Draco and meshopt encodings;
//   - weld and components (buildModel) on a soup of ~100k and ~1M triangles;
//   - the distance transform the patch stage and the realisation use (OpenCV L2 precise) at the
//     analysis sizes;
//   - end to end (Engine::analyse + renderAll, one 1-bit PNG) at several internal resolutions.
//
//   bwthumb_bench --benchmark_filter='Load|Weld|DistanceTransform|EndToEnd'
#include <benchmark/benchmark.h>

#include <map>
#include <opencv2/imgproc.hpp>

#include "bwthumb/engine.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace bwthumb::engine {
namespace {

// side x side tilted cylinders of `segments` sides (4 * segments triangles each); the mesh is
// reused by every node (so congruence is free) unless `distinct`.
test::SceneDesc cylinderScene(int side, int segments, bool distinct = false) {
  test::SceneDesc scene;
  scene.meshes.push_back(test::cylinderMesh("c", 0.4, 1.5, segments));
  for (int i = 0; i < side; ++i)
    for (int j = 0; j < side; ++j) {
      int mesh = 0;
      if (distinct) {
        scene.meshes.push_back(test::cylinderMesh("c", 0.3 + 0.01 * ((i + j) % 7), 1.5, segments));
        mesh = static_cast<int>(scene.meshes.size()) - 1;
      }
      scene.nodes.push_back({"c", mesh,
                             test::translation({double(i), 0.3 * ((i + j) % 3), double(j)}) *
                                 test::rotationZ(((i * 7 + j * 3) % 5) * 9.0)});
    }
  return scene;
}

const test::GltfFile& file(int encoding, int side) {
  static std::map<std::pair<int, int>, test::GltfFile> cache;
  auto key = std::pair{encoding, side};
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  test::GltfWriteOptions o;
  o.encoding = static_cast<test::GltfEncoding>(encoding);
  return cache.emplace(key, test::writeGltf(cylinderScene(side, 64), o)).first->second;
}

// Args: encoding (test::GltfEncoding: 0 separate, 2 glb, 4 draco, 5 meshopt), grid side.
void BM_Load(benchmark::State& state) {
  const auto& f = file(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  const Limits limits;
  size_t tris = 0;
  for (auto _ : state) {
    auto soup = loadGltf(f.input(), {}, limits);
    if (!soup.ok()) std::abort();
    tris = soup->triangles.size();
    benchmark::DoNotOptimize(soup->triangles.data());
  }
  state.counters["tris"] = static_cast<double>(tris);
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(tris));
}
BENCHMARK(BM_Load)
    ->ArgsProduct({{0, 2, 4, 5}, {20}})
    ->Args({2, 63})
    ->Unit(benchmark::kMillisecond);

// Weld + connected components + per-component OBB. Args: grid side (20: 102k, 63: 1.0M tris).
void BM_WeldComponents(benchmark::State& state) {
  const auto soup = test::toSoup(cylinderScene(static_cast<int>(state.range(0)), 64));
  size_t components = 0;
  for (auto _ : state) {
    auto model = buildModel(soup, {});
    if (!model.ok()) std::abort();
    components = model->components.size();
    benchmark::DoNotOptimize(model->triangles.data());
  }
  state.counters["tris"] = static_cast<double>(soup.triangles.size());
  state.counters["components"] = static_cast<double>(components);
}
BENCHMARK(BM_WeldComponents)->Arg(20)->Arg(63)->Unit(benchmark::kMillisecond);

// The exact L2 distance transform of a mask with a few hundred blobs. Arg: image side.
void BM_DistanceTransform(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  cv::Mat mask(n, n, CV_8U, cv::Scalar(255));
  for (int i = 0; i < 400; ++i)
    cv::circle(mask, {(i * 7919) % n, (i * 104729) % n}, 3 + (i % 17) * n / 800, cv::Scalar(0), -1);
  cv::Mat dist;
  for (auto _ : state) {
    cv::distanceTransform(mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    benchmark::DoNotOptimize(dist.data);
  }
  state.SetItemsProcessed(state.iterations() * int64_t(n) * n);
}
BENCHMARK(BM_DistanceTransform)->Arg(400)->Arg(800)->Arg(1600)->Unit(benchmark::kMillisecond);

// The whole pipeline for one 256-px PNG from glb bytes. Args: internal long side, grid side.
void BM_EndToEnd(benchmark::State& state) {
  const auto& f = file(2, static_cast<int>(state.range(1)));
  const Limits limits;
  AnalysisOptions ao;
  ao.internal_long_side = static_cast<uint32_t>(state.range(0));
  OutputRequest req;
  req.width = req.height = 256;
  req.width_px = widthForSize(256, ao.internal_long_side, 5.0);
  std::map<std::string, double> stage_ms;
  for (auto _ : state) {
    auto a = Engine::analyse(f.input(), ao, limits, Deadline::never());
    if (!a.ok()) std::abort();
    auto out = Engine::renderAll(*a, {req}, limits, Deadline::never());
    if (!out.ok()) std::abort();
    for (const auto& t : a->timings) stage_ms[t.name] += t.ms;
    for (const auto& t : out->front().timings) stage_ms[t.name] += t.ms;
    benchmark::DoNotOptimize(out->front().bytes.data());
  }
  for (const auto& [name, ms] : stage_ms)
    state.counters[name + "_ms"] = ms / static_cast<double>(state.iterations());
}
BENCHMARK(BM_EndToEnd)
    ->ArgsProduct({{400, 800, 1600}, {8, 20}})
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime();

}  // namespace
}  // namespace bwthumb::engine
