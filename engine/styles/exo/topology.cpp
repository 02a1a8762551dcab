// SPDX-License-Identifier: GPL-3.0-or-later
// Edge adjacency of the welded mesh for the exoskeleton style (D-exo-2: boundary and non-manifold
// edges are cuts).
#include <algorithm>
#include <tuple>

#include "bwthumb/styles/exo/network.h"

namespace bwthumb::engine::exo {

MeshTopology buildTopology(const Model& model) {
  const size_t n = model.triangles.size();
  MeshTopology topo;
  topo.neighbour.assign(n, {kNone, kNone, kNone});
  topo.normal.resize(n);
  topo.area.resize(n);
  struct HalfEdge {
    uint32_t a, b, tri;
    uint8_t k;
  };
  std::vector<HalfEdge> edges;
  edges.reserve(3 * n);
  for (uint32_t t = 0; t < n; ++t) {
    const auto& tri = model.triangles[t];
    const Vec3 p0 = model.vertices[tri[0]].toDouble(), p1 = model.vertices[tri[1]].toDouble(),
               p2 = model.vertices[tri[2]].toDouble();
    const Vec3 c = cross(p1 - p0, p2 - p0);
    const double len = length(c);
    topo.area[t] = 0.5 * len;
    topo.normal[t] = len > 0 ? c / len : Vec3{0, 0, 0};
    for (uint8_t k = 0; k < 3; ++k) {
      uint32_t a = tri[k], b = tri[(k + 1) % 3];
      if (a == b) continue;
      if (a > b) std::swap(a, b);
      edges.push_back({a, b, t, k});
    }
  }
  std::sort(edges.begin(), edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return std::tie(x.a, x.b, x.tri) < std::tie(y.a, y.b, y.tri);
  });
  for (size_t i = 0; i < edges.size();) {
    size_t j = i + 1;
    while (j < edges.size() && edges[j].a == edges[i].a && edges[j].b == edges[i].b) ++j;
    if (j - i == 2 && edges[i].tri != edges[i + 1].tri) {
      topo.neighbour[edges[i].tri][edges[i].k] = edges[i + 1].tri;
      topo.neighbour[edges[i + 1].tri][edges[i + 1].k] = edges[i].tri;
    }
    i = j;
  }
  return topo;
}

}  // namespace bwthumb::engine::exo
