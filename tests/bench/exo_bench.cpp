// SPDX-License-Identifier: GPL-3.0-or-later
// The exoskeleton style's speed (issue #16 budget: whole render <= 1 s for 100k triangles at
// 256 px on one core): network (parts, fields, S-VSA, curves) and one 256 px PNG drawing, on the
// cylinder field of render_bench (~100k triangles, 400 components) and on one smooth ~100k
// triangle blob (a subdivided box projected onto an ellipsoid: one component, SDF and S-VSA on
// large regions).
//
//   bwthumb_bench --benchmark_filter=Exo
#include <benchmark/benchmark.h>

#include <cmath>
#include <map>
#include <string>

#include "bwthumb/core/model.h"
#include "bwthumb/core/ray_scene.h"
#include "bwthumb/core/camera.h"
#include "bwthumb/core/render.h"
#include "bwthumb/styles/exo/draw.h"
#include "bwthumb/styles/exo/network.h"
#include "scenes.h"

namespace bwthumb::engine::exo {
namespace {

const Model& cylinders() {
  static const Model model = [] {
    test::SceneDesc scene;
    scene.meshes.push_back(test::cylinderMesh("c", 0.4, 1.5, 64));
    for (int i = 0; i < 20; ++i)
      for (int j = 0; j < 20; ++j)
        scene.nodes.push_back({"c", 0, test::translation({double(i), 0.3 * ((i + j) % 3), double(j)}) *
                                           test::rotationZ(((i * 7 + j * 3) % 5) * 9.0)});
    return *buildModel(test::toSoup(scene), {});
  }();
  return model;
}

const Model& blob() {
  static const Model model = [] {
    const int n = 91;  // 6 * 91^2 * 2 = 99,372 triangles
    test::SceneMesh m;
    m.name = "blob";
    for (int axis = 0; axis < 3; ++axis)
      for (int side = 0; side < 2; ++side) {
        const int u = (axis + 1) % 3, v = (axis + 2) % 3;
        const auto base = static_cast<uint32_t>(m.positions.size());
        for (int i = 0; i <= n; ++i)
          for (int j = 0; j <= n; ++j) {
            Vec3 p;
            p[axis] = side ? 1 : -1;
            p[u] = -1 + 2.0 * i / n;
            p[v] = -1 + 2.0 * j / n;
            p = normalize(p);
            p.x *= 2.0;  // an ellipsoid with a bump: anisotropic, several SDF levels
            p.y *= 0.8 + 0.3 * std::exp(-4 * (p.x - 1.2) * (p.x - 1.2));
            m.positions.push_back(p);
          }
        for (int i = 0; i < n; ++i)
          for (int j = 0; j < n; ++j) {
            const uint32_t a = base + static_cast<uint32_t>(i * (n + 1) + j), b = a + static_cast<uint32_t>(n + 1);
            if (side) {
              m.triangles.push_back({a, b, b + 1});
              m.triangles.push_back({a, b + 1, a + 1});
            } else {
              m.triangles.push_back({a, b + 1, b});
              m.triangles.push_back({a, a + 1, b + 1});
            }
          }
      }
    test::SceneDesc scene;
    scene.meshes.push_back(m);
    scene.nodes.push_back({"blob", 0, Mat4::identity()});
    return *buildModel(test::toSoup(scene), {});
  }();
  return model;
}

void run(benchmark::State& state, const Model& model, const NetworkOptions& options = {}) {
  auto scene = RayScene::build(model, {}, Deadline::never());
  if (!scene.ok()) std::abort();
  auto camera = makeCamera(ViewParams{}, model, 256, 256);
  const auto sharp = findSharpEdges(model, {});
  double net_ms = 0, draw_ms = 0, curves = 0, iterations = 0;
  std::map<std::string, double> stages;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    auto net = buildNetwork(model, ShapeGraph{}, sharp, *scene, options, Deadline::never());
    const auto t1 = std::chrono::steady_clock::now();
    auto drawing = drawNetwork(*net, model, *scene, *camera, {}, Deadline::never());
    const auto t2 = std::chrono::steady_clock::now();
    if (!net.ok() || !drawing.ok()) std::abort();
    net_ms += std::chrono::duration<double, std::milli>(t1 - t0).count();
    draw_ms += std::chrono::duration<double, std::milli>(t2 - t1).count();
    curves += static_cast<double>(net->curves.size());
    iterations += net->svsa_iterations;
    for (const auto& t : net->timings) stages[t.name] += t.ms;
    benchmark::DoNotOptimize(drawing->bytes.data());
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["network_ms"] = net_ms / n;
  state.counters["draw256_ms"] = draw_ms / n;
  state.counters["curves"] = curves / n;
  state.counters["svsa_iterations"] = iterations / n;
  for (const auto& [name, ms] : stages) state.counters[name + "_ms"] = ms / n;
  state.counters["tris"] = static_cast<double>(model.triangles.size());
}

void BM_ExoCylinders100k(benchmark::State& state) { run(state, cylinders()); }
void BM_ExoBlob100k(benchmark::State& state) { run(state, blob()); }
// The peer of D-exo-16: S-VSA on the triangles alone.
void BM_ExoBlob100kTrianglesOnly(benchmark::State& state) {
  NetworkOptions options;
  options.svsa.coarse_triangles = 0;
  run(state, blob(), options);
}
BENCHMARK(BM_ExoCylinders100k)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_ExoBlob100k)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_ExoBlob100kTrianglesOnly)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
}  // namespace bwthumb::engine::exo
