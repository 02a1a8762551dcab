// SPDX-License-Identifier: GPL-3.0-or-later
// Realisation (§6.2) of a 1600^2 layout with ~50 halos and feature lines, and every encoder at
// 64 / 256 / 1024 px (§8). Seeded synthetic patch graph; no corpus needed.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "bwthumb/styles/bw/encode.h"
#include "bwthumb/styles/bw/realise.h"

namespace bwthumb::engine {
namespace {

struct Scene {
  PatchGraph graph;
  Labels labels;
  std::vector<FeatureLine> lines;
};

// A large back patch (0) inside a margin, with 50 front patches (disks and boxes, seeded) on it;
// every front/back boundary has its halo enabled. One long feature line per 5th front patch.
Scene makeScene(int side = 1600, int fronts = 50) {
  Scene s;
  PatchGraph& g = s.graph;
  g.width = g.height = side;
  g.labels.assign(static_cast<size_t>(side) * side, kBackground);
  const int m = side / 16;
  for (int y = m; y < side - m; ++y)
    for (int x = m; x < side - m; ++x) g.labels[static_cast<size_t>(y) * side + x] = 0;
  g.patches.resize(1 + fronts);
  std::mt19937 rng(1234);
  std::uniform_int_distribution<int> pos(2 * m, side - 2 * m), size(20, 90), shape(0, 1);
  for (int f = 1; f <= fronts; ++f) {
    const int cx = pos(rng), cy = pos(rng), r = size(rng);
    const bool disk = shape(rng) == 0;
    for (int y = std::max(m, cy - r); y < std::min(side - m, cy + r); ++y)
      for (int x = std::max(m, cx - r); x < std::min(side - m, cx + r); ++x) {
        const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
        if (!disk || dx * dx + dy * dy <= double(r) * r)
          g.labels[static_cast<size_t>(y) * side + x] = f;
      }
  }
  for (auto& p : g.patches) {
    p.max_dt_px = 100;
    p.bbox = {0, 0, side - 1, side - 1};
  }
  for (int f = 1; f <= fronts; ++f)
    g.boundaries.push_back(Boundary{static_cast<uint32_t>(f), 0, 100, 0.1, 0.2});
  s.labels.color.assign(g.patches.size(), kBlack);
  for (size_t i = 1; i < g.patches.size(); i += 2) s.labels.color[i] = kWhite;
  s.labels.halo.assign(g.boundaries.size(), 1);
  for (int k = 0; k < fronts / 5; ++k) {
    FeatureLine line;
    line.patch = 0;
    line.kept = true;
    const int y = m + 10 + k * (side - 2 * m - 20) / std::max(1, fronts / 5);
    for (int x = 2 * m; x < side - 2 * m; ++x) {
      const uint32_t i = static_cast<uint32_t>(y) * side + x;
      if (g.labels[i] == 0) line.pixels.push_back(i);
    }
    line.length_px = static_cast<double>(line.pixels.size());
    s.lines.push_back(std::move(line));
  }
  return s;
}

const Scene& scene() {
  static const Scene s = makeScene();
  return s;
}

void BM_RealiseLayout(benchmark::State& state) {
  const Scene& s = scene();
  const double width = static_cast<double>(state.range(0));
  LayoutImage img;
  for (auto _ : state) {
    img = realiseLayout(s.graph, s.labels, s.lines, width);
    benchmark::DoNotOptimize(img.pixels.data());
  }
  state.counters["halos"] = img.halos_drawn;
  state.counters["lines"] = img.lines_drawn;
}
BENCHMARK(BM_RealiseLayout)->Arg(5)->Arg(35)->Unit(benchmark::kMillisecond);

const LayoutImage& layout() {
  static const LayoutImage img = realiseLayout(scene().graph, scene().labels, scene().lines, 5.0);
  return img;
}

EncodeOptions options(int side, bool transparent) {
  EncodeOptions o;
  o.width = o.height = side;
  o.background = transparent ? Background::kTransparent : Background::kWhite;
  o.width_px = 5.0;
  return o;
}

void BM_Downsample(benchmark::State& state) {
  const int side = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(downsampleLayout(layout(), side, side).ink.data());
}
BENCHMARK(BM_Downsample)->Arg(64)->Arg(256)->Arg(1024)->Unit(benchmark::kMillisecond);

void BM_EncodePng(benchmark::State& state) {
  const EncodeOptions o = options(static_cast<int>(state.range(0)), state.range(1) != 0);
  size_t bytes = 0;
  for (auto _ : state) bytes = encodePng(layout(), o)->size();
  state.counters["bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_EncodePng)->ArgsProduct({{64, 256, 1024}, {0, 1}})->Unit(benchmark::kMillisecond);

void BM_EncodeGray(benchmark::State& state) {
  const EncodeOptions o = options(static_cast<int>(state.range(0)), state.range(1) != 0);
  size_t bytes = 0;
  for (auto _ : state) bytes = encodeGray(layout(), o)->size();
  state.counters["bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_EncodeGray)->ArgsProduct({{64, 256, 1024}, {0, 1}})->Unit(benchmark::kMillisecond);

void BM_EncodeSvg(benchmark::State& state) {
  const EncodeOptions o = options(static_cast<int>(state.range(0)), state.range(1) != 0);
  size_t bytes = 0;
  SvgStats stats;
  for (auto _ : state) bytes = encodeSvg(layout(), o, &stats)->size();
  state.counters["bytes"] = static_cast<double>(bytes);
  state.counters["anchors"] = static_cast<double>(stats.anchors);
}
BENCHMARK(BM_EncodeSvg)->ArgsProduct({{64, 256, 1024}, {0, 1}})->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace bwthumb::engine
