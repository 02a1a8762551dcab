// SPDX-License-Identifier: GPL-3.0-or-later
#include "canvas.h"

#include <cassert>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace bwthumb::test {

using engine::kNoHit;

Canvas::Canvas(int width, int height) {
  buffers_.width = width;
  buffers_.height = height;
  const size_t n = static_cast<size_t>(width) * height;
  buffers_.triangle.assign(n, kNoHit);
  buffers_.component.assign(n, kNoHit);
  buffers_.depth.assign(n, std::numeric_limits<float>::infinity());
  buffers_.normal.assign(n, engine::Vec3f{});
}

uint32_t Canvas::addTriangle(uint32_t component, std::array<uint32_t, 3> vertices) {
  if (model_.components.size() <= component) model_.components.resize(component + 1);
  for (uint32_t v : vertices) {
    next_vertex_ = std::max(next_vertex_, v + 1);
    if (model_.vertices.size() <= v) model_.vertices.resize(v + 1);
  }
  const auto id = static_cast<uint32_t>(model_.triangles.size());
  model_.triangles.push_back(vertices);
  model_.triangle_source.push_back(id);
  model_.triangle_component.push_back(component);
  model_.components[component].triangles.push_back(id);
  return id;
}

uint32_t Canvas::addIsolatedTriangle(uint32_t component) {
  const uint32_t v = next_vertex_;
  return addTriangle(component, {v, v + 1, v + 2});
}

void Canvas::set(int x, int y, uint32_t triangle, float depth) {
  assert(x >= 0 && y >= 0 && x < width() && y < height());
  const size_t i = static_cast<size_t>(y) * width() + x;
  if (buffers_.triangle[i] == kNoHit) ++buffers_.hit_pixels;
  buffers_.triangle[i] = triangle;
  buffers_.component[i] = model_.triangle_component[triangle];
  buffers_.depth[i] = depth;
  buffers_.normal[i] = {0, 0, 1};
}

void Canvas::clear(int x, int y) {
  const size_t i = static_cast<size_t>(y) * width() + x;
  if (buffers_.triangle[i] != kNoHit) --buffers_.hit_pixels;
  buffers_.triangle[i] = kNoHit;
  buffers_.component[i] = kNoHit;
  buffers_.depth[i] = std::numeric_limits<float>::infinity();
  buffers_.normal[i] = {};
}

void Canvas::fill(int x0, int y0, int x1, int y1, uint32_t triangle, float depth) {
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) set(x, y, triangle, depth);
}

Canvas voronoiCanvas(int width, int height, int cells_per_side, uint32_t seed, int speckle_every) {
  Canvas canvas(width, height);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const int n = cells_per_side;
  const double cw = double(width) / n, ch = double(height) / n;
  struct Cell {
    double sx, sy;         // seed
    bool on;               // cell centre inside the disc
    uint32_t left, right;  // two triangles sharing a vertex
    uint32_t speckle;      // unconnected triangle of the same component
    double depth, gx, gy;  // depth plane
  };
  std::vector<Cell> cells(static_cast<size_t>(n) * n);
  const double cx = width / 2.0, cy = height / 2.0, radius = 0.48 * std::min(width, height);
  uint32_t component = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      Cell& c = cells[static_cast<size_t>(j) * n + i];
      c.sx = (i + 0.2 + 0.6 * unit(rng)) * cw;
      c.sy = (j + 0.2 + 0.6 * unit(rng)) * ch;
      c.on = std::hypot((i + 0.5) * cw - cx, (j + 0.5) * ch - cy) < radius;
      c.depth = 3.0 + 2.0 * unit(rng);
      c.gx = 1e-3 * (unit(rng) - 0.5);
      c.gy = 1e-3 * (unit(rng) - 0.5);
      if (!c.on) continue;
      const uint32_t v = 4 * component;
      c.left = canvas.addTriangle(component, {v, v + 1, v + 2});
      c.right = canvas.addTriangle(component, {v + 1, v + 2, v + 3});
      c.speckle = canvas.addIsolatedTriangle(component);
      ++component;
    }
  std::uniform_int_distribution<int> speckle(0, speckle_every - 1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const int ci = std::min(n - 1, int(x / cw)), cj = std::min(n - 1, int(y / ch));
      const Cell* best = nullptr;
      double best_d = std::numeric_limits<double>::infinity();
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) {
          const int i = ci + di, j = cj + dj;
          if (i < 0 || j < 0 || i >= n || j >= n) continue;
          const Cell& c = cells[static_cast<size_t>(j) * n + i];
          const double d = std::hypot(x + 0.5 - c.sx, y + 0.5 - c.sy);
          if (d < best_d) best_d = d, best = &c;
        }
      if (!best->on) continue;
      const double depth = best->depth + best->gx * (x - best->sx) + best->gy * (y - best->sy);
      uint32_t t = x + 0.5 < best->sx ? best->left : best->right;
      if (speckle(rng) == 0) t = best->speckle;
      canvas.set(x, y, t, static_cast<float>(depth));
    }
  return canvas;
}

}  // namespace bwthumb::test
