// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `sharp edges` (§6.1). Decisions: docs/decisions/sharp-edges.md (D-sharp-1).
#include "bwthumb/core/sharp_edges.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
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

namespace {

// Faces of every edge, bucketed by the edge's smaller vertex (the index of findSharpEdges).
struct EdgeFaces {
  std::vector<uint32_t> start;  // per vertex: first use in `uses`
  std::vector<EdgeUse> uses;    // sorted by (v1, triangle) within a bucket

  explicit EdgeFaces(const Model& model) {
    const size_t vertex_count = model.vertices.size();
    start.assign(vertex_count + 1, 0);
    for (const auto& tri : model.triangles)
      for (int k = 0; k < 3; ++k) ++start[std::min(tri[k], tri[(k + 1) % 3]) + 1];
    std::partial_sum(start.begin(), start.end(), start.begin());
    uses.resize(start[vertex_count]);
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t t = 0; t < model.triangles.size(); ++t) {
      const auto& tri = model.triangles[t];
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = tri[k], b = tri[(k + 1) % 3];
        uses[fill[std::min(a, b)]++] = {std::max(a, b), static_cast<uint32_t>(t), a < b};
      }
    }
    for (size_t v = 0; v < vertex_count; ++v) {
      const auto first = uses.begin() + start[v], last = uses.begin() + start[v + 1];
      std::sort(first, last, [](const EdgeUse& x, const EdgeUse& y) {
        return std::tie(x.v1, x.triangle) < std::tie(y.v1, y.triangle);
      });
    }
  }
  // Faces of edge (a, b) as [first, last) in `uses`.
  std::pair<size_t, size_t> of(uint32_t a, uint32_t b) const {
    const uint32_t lo = std::min(a, b), hi = std::max(a, b);
    size_t i = start[lo], e = start[lo + 1];
    while (i < e && uses[i].v1 < hi) ++i;
    size_t j = i;
    while (j < e && uses[j].v1 == hi) ++j;
    return {i, j};
  }
};

uint32_t thirdVertex(const std::array<uint32_t, 3>& tri, uint32_t a, uint32_t b) {
  for (uint32_t v : tri)
    if (v != a && v != b) return v;
  return tri[0];
}

// Unit direction in the face's plane from edge (a, b) towards the face's third vertex; false for a
// degenerate face.
bool halfPlane(const Model& model, uint32_t triangle, uint32_t a, uint32_t b, Vec3* h) {
  const Vec3 pa = model.vertices[a].toDouble(), pb = model.vertices[b].toDouble();
  const Vec3 e = pb - pa;
  const double el = length(e);
  if (!(el > 0) || !isFinite(e)) return false;
  const Vec3 dir = e / el;
  const Vec3 q = model.vertices[thirdVertex(model.triangles[triangle], a, b)].toDouble() - pa;
  const Vec3 u = q - dir * dot(q, dir);
  const double ul = length(u);
  if (!(ul > 1e-10 * el) || !isFinite(u)) return false;
  *h = u / ul;
  return true;
}

// The faces across edge (a, b) from `from` (direction h_from into `from`): the one face on the
// only other distinct half-plane. False at a boundary, at three or more half-planes, or when
// nothing differs from `from` by more than the coincidence angle.
bool across(const Model& model, const EdgeFaces& index, uint32_t a, uint32_t b, const Vec3& h_from,
            double cos_coincident, uint32_t* to, Vec3* h_to) {
  const auto [i, j] = index.of(a, b);
  bool found = false;
  for (size_t k = i; k < j; ++k) {
    Vec3 h;
    if (!halfPlane(model, index.uses[k].triangle, a, b, &h)) return false;
    if (dot(h, h_from) >= cos_coincident) continue;  // `from` itself or a copy of it
    if (found) {
      if (dot(h, *h_to) < cos_coincident) return false;  // a third half-plane
      continue;
    }
    found = true;
    *to = index.uses[k].triangle;
    *h_to = h;
  }
  return found;
}

struct WalkEvent {
  double distance;
  Vec3 normal;
};

// Straightest walk over the surface from point p on edge (a, b) of face `face`, direction d (unit,
// in the face's plane), with the face's normal n oriented along the walk: the normal of every face
// entered and the distance at which it is entered, up to max_width or max_crossings.
// Returns the distance at which the walk ended (max_width, or where it met a boundary, a junction
// or the crossing limit).
double walk(const Model& model, const EdgeFaces& index, uint32_t face, uint32_t a, uint32_t b,
            Vec3 p, Vec3 d, Vec3 n, double max_width, uint32_t max_crossings,
            double cos_coincident, std::vector<WalkEvent>* events) {
  double travelled = 0;
  for (uint32_t crossing = 0; crossing < max_crossings; ++crossing) {
    const auto& tri = model.triangles[face];
    // Exit through one of the face's other edges.
    double best_t = std::numeric_limits<double>::infinity();
    uint32_t ea = 0, eb = 0;
    for (int k = 0; k < 3; ++k) {
      const uint32_t va = tri[k], vb = tri[(k + 1) % 3];
      if ((va == a && vb == b) || (va == b && vb == a)) continue;
      const Vec3 pa = model.vertices[va].toDouble(), pb = model.vertices[vb].toDouble();
      const Vec3 e = pb - pa;
      const double den = dot(cross(d, e), n);
      if (std::abs(den) < 1e-14 * length(e)) continue;
      const double t = dot(cross(pa - p, e), n) / den;
      const double s = dot(cross(pa - p, d), n) / den;
      if (t > 1e-12 && s >= -1e-9 && s <= 1 + 1e-9 && t < best_t) {
        best_t = t;
        ea = va;
        eb = vb;
      }
    }
    if (!std::isfinite(best_t)) return travelled;
    if (travelled + best_t >= max_width) return max_width;
    Vec3 h_from;
    if (!halfPlane(model, face, ea, eb, &h_from)) return travelled + best_t;
    uint32_t next;
    Vec3 h_to;
    if (!across(model, index, ea, eb, h_from, cos_coincident, &next, &h_to))
      return travelled + best_t;
    Vec3 e = normalize(model.vertices[eb].toDouble() - model.vertices[ea].toDouble());
    if (dot(cross(e, h_from), n) < 0) e = -e;  // n = e x h_from: the surface's side
    const Vec3 n_next = normalize(cross(e, -h_to));  // unfolded: a flat continuation keeps n
    p = p + d * best_t;
    const double along = dot(d, e);
    d = e * along + h_to * std::sqrt(std::max(0.0, 1 - along * along));
    travelled += best_t;
    events->push_back({travelled, n_next});
    face = next;
    a = ea;
    b = eb;
    n = n_next;
  }
  return travelled;
}

}  // namespace

std::vector<SharpEdge> findBevelEdges(const Model& model, const SharpEdgeOptions& options) {
  std::vector<SharpEdge> out;
  if (!(options.bevel_max_width > 0) || model.triangles.empty()) return out;
  const double cos_limit = std::cos(options.min_normal_angle_deg * std::numbers::pi / 180);
  const double cos_step = std::cos(options.bevel_min_step_deg * std::numbers::pi / 180);
  const double cos_coincident = std::cos(options.coincident_deg * std::numbers::pi / 180);
  const EdgeFaces index(model);
  // Unit face normals for the cheap pre-test of manifold edges (as findSharpEdges).
  std::vector<Vec3> normals(model.triangles.size());
  std::vector<uint8_t> valid(model.triangles.size(), 0);
  for (size_t t = 0; t < model.triangles.size(); ++t) {
    const auto& tri = model.triangles[t];
    const Vec3 a = model.vertices[tri[0]].toDouble(), b = model.vertices[tri[1]].toDouble(),
               c = model.vertices[tri[2]].toDouble();
    const Vec3 nrm = cross(b - a, c - a);
    const double len = length(nrm);
    const double scale = std::max(dot(b - a, b - a), dot(c - a, c - a));
    if (isFinite(nrm) && len > 1e-10 * scale && len > 0) {
      normals[t] = nrm / len;
      valid[t] = 1;
    }
  }
  std::vector<WalkEvent> side[2];
  double end[2];
  for (uint32_t v0 = 0; v0 + 1 < index.start.size(); ++v0) {
    for (size_t i = index.start[v0], e = index.start[v0 + 1]; i < e;) {
      const uint32_t v1 = index.uses[i].v1;
      size_t j = i;
      while (j < e && index.uses[j].v1 == v1) ++j;
      const size_t faces = j - i;
      const uint32_t first = index.uses[i].triangle;
      i = j;
      if (faces < 2) continue;
      if (faces == 2) {  // turn between the normals (winding-corrected) outside [step, limit)
        const EdgeUse& e0 = index.uses[j - 2];
        const EdgeUse& e1 = index.uses[j - 1];
        if (!valid[e0.triangle] || !valid[e1.triangle]) continue;
        const double c = dot(normals[e0.triangle], normals[e1.triangle]) *
                         (e0.forward == e1.forward ? -1.0 : 1.0);
        if (c > cos_step || c < cos_limit) continue;
      }
      // The two distinct half-planes of the edge.
      Vec3 h[2];
      uint32_t f[2] = {first, first};
      if (!halfPlane(model, first, v0, v1, &h[0])) continue;
      if (!across(model, index, v0, v1, h[0], cos_coincident, &f[1], &h[1])) continue;
      // Normal turn = 180° - interior angle: cos(turn) = -dot(h0, h1).
      const double cos_turn = -dot(h[0], h[1]);
      if (cos_turn > cos_step || cos_turn < cos_limit) continue;  // too flat, or sharp already
      const Vec3 pa = model.vertices[v0].toDouble(), pb = model.vertices[v1].toDouble();
      {  // a bevel has a face narrower than bevel_max_width across the edge on one side at least
        const Vec3 dir = normalize(pb - pa);
        auto height = [&](uint32_t t) {
          const Vec3 q = model.vertices[thirdVertex(model.triangles[t], v0, v1)].toDouble() - pa;
          return length(q - dir * dot(q, dir));
        };
        if (height(f[0]) >= options.bevel_max_width && height(f[1]) >= options.bevel_max_width)
          continue;
      }
      const Vec3 u = normalize(pb - pa);
      const Vec3 mid = (pa + pb) * 0.5;
      const Vec3 n0 = normalize(cross(u, h[0]));
      const Vec3 n1 = normalize(cross(u, -h[1]));
      for (int s = 0; s < 2; ++s) {
        side[s].clear();
        side[s].push_back({0.0, s == 0 ? n0 : n1});
        // Walking away from the edge on side s, the surface's normal oriented as n0 / n1.
        end[s] = walk(model, index, f[s], v0, v1, mid, h[s], s == 0 ? n0 : n1,
                      options.bevel_max_width, options.bevel_max_crossings, cos_coincident,
                      &side[s]);
      }
      // Smallest distance at which the faces reached on the two sides turn by the §6.1 angle.
      size_t a = 0, b = 0;
      double width = -1, extent = 0;
      while (true) {
        if (dot(side[0][a].normal, side[1][b].normal) < cos_limit) {
          width = std::max(side[0][a].distance, side[1][b].distance);
          // How far the two surfaces the bevel joins go on beyond it without a further step.
          extent = std::numeric_limits<double>::infinity();
          for (int s = 0; s < 2; ++s) {
            const size_t k = s == 0 ? a : b;
            double flat_end = end[s];
            for (size_t q = k + 1; q < side[s].size(); ++q)
              if (dot(side[s][q].normal, side[s][k].normal) < cos_step) {
                flat_end = side[s][q].distance;
                break;
              }
            extent = std::min(extent, flat_end - width);
          }
          break;
        }
        const bool more_a = a + 1 < side[0].size(), more_b = b + 1 < side[1].size();
        if (!more_a && !more_b) break;
        if (more_a && (!more_b || side[0][a + 1].distance <= side[1][b + 1].distance))
          ++a;
        else
          ++b;
      }
      if (width > 0 && width <= options.bevel_max_width) {
        const uint32_t c =
            first < model.triangle_component.size() ? model.triangle_component[first] : 0u;
        out.push_back({v0, v1, c, faces > 2, width, std::max(0.0, extent)});
      }
    }
  }
  std::sort(out.begin(), out.end(), [](const SharpEdge& x, const SharpEdge& y) {
    return std::tie(x.component, x.v0, x.v1) < std::tie(y.component, y.v0, y.v1);
  });
  return out;
}

}  // namespace bwthumb::engine
