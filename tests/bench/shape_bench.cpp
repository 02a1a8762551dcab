// SPDX-License-Identifier: GPL-3.0-or-later
// Stage 4 speed: congruence detection (§5.1) on many components, sharp edges (§6.1) on 1M
// triangles.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>

#include "bwthumb/core/model.h"
#include "bwthumb/core/congruence.h"
#include "bwthumb/core/sharp_edges.h"
#include "scenes.h"

namespace bwthumb::engine {
namespace {

Mat4 randomRotation(std::mt19937& rng) {
  // Uniform unit quaternion (Shoemake).
  std::uniform_real_distribution<double> u(0, 1);
  const double u1 = u(rng), u2 = 2 * std::numbers::pi * u(rng), u3 = 2 * std::numbers::pi * u(rng);
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  const double w = a * std::sin(u2), x = a * std::cos(u2), y = b * std::sin(u3),
               z = b * std::cos(u3);
  Mat4 m;
  m(0, 0) = 1 - 2 * (y * y + z * z);
  m(0, 1) = 2 * (x * y - w * z);
  m(0, 2) = 2 * (x * z + w * y);
  m(1, 0) = 2 * (x * y + w * z);
  m(1, 1) = 1 - 2 * (x * x + z * z);
  m(1, 2) = 2 * (y * z - w * x);
  m(2, 0) = 2 * (x * z - w * y);
  m(2, 1) = 2 * (y * z + w * x);
  m(2, 2) = 1 - 2 * (x * x + y * y);
  return m;
}

// n parts as separate meshes (no reuse, so every class needs geometric tests): boxes of 5 sizes
// and 24-sided cylinders of 2 sizes, randomly placed and rotated.
Model manyParts(int n) {
  const Vec3 sizes[5] = {{0.30, 0.20, 0.10},
                         {0.40, 0.20, 0.10},
                         {0.30, 0.25, 0.10},
                         {0.30, 0.20, 0.15},
                         {0.50, 0.35, 0.12}};
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> pos(-10, 10);
  test::SceneDesc s;
  for (int i = 0; i < n; ++i) {
    const int kind = static_cast<int>(rng() % 7);
    if (kind < 5)
      s.meshes.push_back(test::boxMesh("b", sizes[kind] * -0.5, sizes[kind] * 0.5));
    else
      s.meshes.push_back(test::cylinderMesh("c", kind == 5 ? 0.2 : 0.3, 0.1, 24));
    s.nodes.push_back(
        {"n", i, test::translation({pos(rng), pos(rng), pos(rng)}) * randomRotation(rng)});
  }
  return std::move(buildModel(test::toSoup(s), {})).value();
}

void BM_Congruence(benchmark::State& state) {
  const Model model = manyParts(static_cast<int>(state.range(0)));
  uint64_t tests = 0;
  size_t classes = 0;
  for (auto _ : state) {
    auto graph = findCongruentComponents(model, {}, Deadline::never());
    tests = graph.shape_tests;
    classes = graph.classes.size();
    benchmark::DoNotOptimize(graph);
  }
  const auto n = static_cast<double>(model.components.size());
  state.counters["components"] = n;
  state.counters["classes"] = static_cast<double>(classes);
  state.counters["shape_tests"] = static_cast<double>(tests);
  state.counters["all_pairs"] = n * (n - 1) / 2;
}
BENCHMARK(BM_Congruence)->Arg(200)->Arg(2000)->Unit(benchmark::kMillisecond);

// A 708 x 706 heightfield (999,696 triangles) with smooth waves and terraces (steps give sharp
// edges, waves do not); with `copies` > 1, that many separate meshes of it side by side (separate
// meshes, so that congruence has to fit their frames and test their shapes).
Model bigHeightfield(int copies = 1) {
  const int nx = 708, nz = 706;
  test::SceneMesh m;
  m.name = "field";
  for (int j = 0; j <= nz; ++j)
    for (int i = 0; i <= nx; ++i) {
      const double x = i / static_cast<double>(nx), z = j / static_cast<double>(nz);
      const double y = 0.02 * std::sin(12 * x) * std::cos(9 * z) + ((i / 50) % 2 ? 0.05 : 0.0);
      m.positions.push_back({x, y, z});
    }
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nx; ++i) {
      const auto a = static_cast<uint32_t>(j * (nx + 1) + i), b = a + 1, c = a + nx + 1, d = c + 1;
      m.triangles.push_back({a, c, d});
      m.triangles.push_back({a, d, b});
    }
  test::SceneDesc s;
  for (int k = 0; k < copies; ++k) {
    s.meshes.push_back(m);
    s.nodes.push_back({"field" + std::to_string(k), k, test::translation({1.5 * k, 0, 0})});
  }
  return std::move(buildModel(test::toSoup(s), {})).value();
}

void BM_SharpEdges1M(benchmark::State& state) {
  const Model model = bigHeightfield();
  size_t edges = 0;
  for (auto _ : state) {
    auto sharp = findSharpEdges(model, {});
    edges = sharp.size();
    benchmark::DoNotOptimize(sharp);
  }
  state.counters["triangles"] = static_cast<double>(model.triangles.size());
  state.counters["sharp_edges"] = static_cast<double>(edges);
}
BENCHMARK(BM_SharpEdges1M)->Unit(benchmark::kMillisecond);

// Congruence of two separate 1M-triangle components of the same shape: their congruence frames,
// sampling and shape test dominate. (A single such component has no partner and costs nothing,
// D-congruence-3.)
void BM_CongruenceWithOneMillionTriangleComponent(benchmark::State& state) {
  Model model = bigHeightfield(2);
  size_t classes = 0;
  for (auto _ : state) {
    auto graph = findCongruentComponents(model, {}, Deadline::never());
    classes = graph.classes.size();
    benchmark::DoNotOptimize(graph);
  }
  state.counters["triangles"] = static_cast<double>(model.triangles.size());
  state.counters["classes"] = static_cast<double>(classes);
}
BENCHMARK(BM_CongruenceWithOneMillionTriangleComponent)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace bwthumb::engine
