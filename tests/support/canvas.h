// SPDX-License-Identifier: GPL-3.0-or-later
// Hand-made face-ID render buffers for 2D-analysis tests and benchmarks: a Model whose triangles
// are only vertex-index triples (no geometry is needed to flood pixels) and RenderBuffers painted
// rectangle by rectangle, so every expectation about patches can be exact.
#pragma once

#include <array>
#include <cstdint>

#include "bwthumb/core/model.h"
#include "bwthumb/core/render.h"

namespace bwthumb::test {

class Canvas {
 public:
  Canvas(int width, int height);

  // A triangle of `component` over the given welded vertex ids; returns its index.
  uint32_t addTriangle(uint32_t component, std::array<uint32_t, 3> vertices);
  // A triangle of `component` with fresh vertices (it shares none with any other triangle).
  uint32_t addIsolatedTriangle(uint32_t component);

  // Paints pixels [x0, x1) x [y0, y1) with `triangle` at constant `depth`.
  void fill(int x0, int y0, int x1, int y1, uint32_t triangle, float depth);
  void set(int x, int y, uint32_t triangle, float depth);
  void clear(int x, int y);

  const engine::Model& model() const { return model_; }
  const engine::RenderBuffers& buffers() const { return buffers_; }
  engine::RenderBuffers& buffers() { return buffers_; }
  int width() const { return buffers_.width; }
  int height() const { return buffers_.height; }

 private:
  engine::Model model_;
  engine::RenderBuffers buffers_;
  uint32_t next_vertex_ = 0;
};

// Benchmark/stress scene: a disc of jittered-grid Voronoi cells (cells_per_side^2 seeds, those
// whose cell centre lies in the disc are foreground), one component per cell made of two triangles
// sharing a vertex, per-cell depth planes, and single-pixel speckle of an unconnected triangle at
// about one pixel in `speckle_every`. Seeded, deterministic.
Canvas voronoiCanvas(int width, int height, int cells_per_side, uint32_t seed,
                     int speckle_every = 2000);

}  // namespace bwthumb::test
