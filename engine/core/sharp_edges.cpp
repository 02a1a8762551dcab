// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `sharp edges` (§6.1). Decisions: docs/decisions/sharp-edges.md (D-sharp-1).
#include "bwthumb/core/sharp_edges.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <tuple>
#include <vector>

namespace bwthumb::engine {

namespace {

struct EdgeUse {
  uint32_t v1, triangle;
  bool forward;  // the triangle traverses the edge v0 -> v1 (smaller to larger vertex)
};

// D-sharp-2: an edge with three or more faces is the §6.1 edge of a surface stored twice
// (duplicated faces, either winding) when its faces lie on exactly two distinct half-planes from
// the edge; it is sharp when those two meet at an interior angle below 180° -
// min_normal_angle_deg (the manifold rule, D-sharp-1, without winding). Each face is the
// half-plane from the edge towards its third vertex; faces whose half-planes are within
// coincident_deg are the same surface. Three or more distinct half-planes (fins, T-junctions of
// walls, whose crease may be hidden inside the part) are not sharp.
bool nonManifoldSharp(const Model& model, uint32_t v0, uint32_t v1,
                      std::vector<EdgeUse>::const_iterator first,
                      std::vector<EdgeUse>::const_iterator last, double cos_limit,
                      double cos_coincident) {
  const Vec3 a = model.vertices[v0].toDouble(), b = model.vertices[v1].toDouble();
  const Vec3 e = b - a;
  const double el = length(e);
  if (!(el > 0) || !isFinite(e)) return false;
  const Vec3 dir = e / el;
  std::vector<Vec3> sides;  // distinct half-plane directions
  for (auto it = first; it != last; ++it) {
    const auto& tri = model.triangles[it->triangle];
    uint32_t third = tri[0];
    for (uint32_t v : tri)
      if (v != v0 && v != v1) third = v;
    const Vec3 q = model.vertices[third].toDouble() - a;
    const Vec3 u = q - dir * dot(q, dir);
    const double ul = length(u);
    if (!(ul > 1e-10 * el) || !isFinite(u)) return false;  // a degenerate face: not sharp
    const Vec3 n = u / ul;
    if (std::none_of(sides.begin(), sides.end(),
                     [&](const Vec3& s) { return dot(s, n) >= cos_coincident; }))
      sides.push_back(n);
    if (sides.size() > 2) return false;
  }
  // Interior angle below 180° - limit: its cosine above cos(180° - limit) = -cos_limit.
  return sides.size() == 2 && dot(sides[0], sides[1]) > -cos_limit;
}

}  // namespace

// §6.1 sharp edges with the D-sharp-1 reading of the 80° threshold (angle between face normals).
std::vector<SharpEdge> findSharpEdges(const Model& model, const SharpEdgeOptions& options) {
  const double cos_limit = std::cos(options.min_normal_angle_deg * std::numbers::pi / 180);
  const double cos_coincident = std::cos(options.coincident_deg * std::numbers::pi / 180);
  auto componentOf = [&](uint32_t t) {
    return t < model.triangle_component.size() ? model.triangle_component[t] : 0u;
  };
  const size_t tri_count = model.triangles.size();
  std::vector<Vec3> normals(tri_count);
  std::vector<bool> valid(tri_count, false);
  for (size_t t = 0; t < tri_count; ++t) {
    const auto& tri = model.triangles[t];
    const Vec3 a = model.vertices[tri[0]].toDouble(), b = model.vertices[tri[1]].toDouble(),
               c = model.vertices[tri[2]].toDouble();
    const Vec3 e0 = b - a, e1 = c - a;
    const Vec3 nrm = cross(e0, e1);
    const double len = length(nrm);
    // Degenerate when the normal is tiny relative to the edge lengths (needle or sliver).
    const double scale = std::max(dot(e0, e0), dot(e1, e1));
    if (isFinite(nrm) && len > 1e-10 * scale && len > 0) {
      normals[t] = nrm / len;
      valid[t] = true;
    }
  }
  // Edge uses bucketed by their smaller vertex (counting sort, linear time); within a bucket a
  // short insertion sort by the larger vertex puts the faces of one edge next to each other. An
  // edge cannot be shared across components (components are edge-connected), so the component is
  // not part of the key.
  const size_t vertex_count = model.vertices.size();
  std::vector<uint32_t> start(vertex_count + 1, 0);
  for (const auto& tri : model.triangles)
    for (int k = 0; k < 3; ++k) ++start[std::min(tri[k], tri[(k + 1) % 3]) + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<EdgeUse> uses(start[vertex_count]);
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t t = 0; t < tri_count; ++t) {
      const auto& tri = model.triangles[t];
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = tri[k], b = tri[(k + 1) % 3];
        uses[fill[std::min(a, b)]++] = {std::max(a, b), static_cast<uint32_t>(t), a < b};
      }
    }
  }
  std::vector<SharpEdge> out;
  for (uint32_t v0 = 0; v0 < vertex_count; ++v0) {
    const auto first = uses.begin() + start[v0], last = uses.begin() + start[v0 + 1];
    for (auto it = first + (first != last); it < last; ++it)  // insertion sort by (v1, triangle)
      for (auto jt = it; jt > first && std::tie(jt->v1, jt->triangle) <
                                           std::tie((jt - 1)->v1, (jt - 1)->triangle);
           --jt)
        std::iter_swap(jt, jt - 1);
    for (auto it = first; it < last;) {
      auto end = it + 1;
      while (end < last && end->v1 == it->v1) ++end;
      if (end - it > 2 && options.non_manifold) {
        if (nonManifoldSharp(model, v0, it->v1, it, end, cos_limit, cos_coincident)) {
          out.push_back({v0, it->v1, componentOf(it->triangle), true});
        }
      } else if (end - it == 2 && valid[it->triangle] && valid[(it + 1)->triangle]) {
        const EdgeUse& e0 = *it;
        const EdgeUse& e1 = *(it + 1);
        Vec3 n0 = normals[e0.triangle], n1 = normals[e1.triangle];
        if (e0.forward == e1.forward) n1 = -n1;  // inconsistent winding
        if (dot(n0, n1) < cos_limit) {
          out.push_back({v0, e0.v1, componentOf(e0.triangle)});
        }
      }
      it = end;
    }
  }
  std::sort(out.begin(), out.end(), [](const SharpEdge& x, const SharpEdge& y) {
    return std::tie(x.component, x.v0, x.v1) < std::tie(y.component, y.v0, y.v1);
  });
  return out;
}

}  // namespace bwthumb::engine
