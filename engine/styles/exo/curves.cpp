// SPDX-License-Identifier: GPL-3.0-or-later
// The curve network (§5.2): patch and part boundary edges chained between junctions, each chain
// fitted with cubic Béziers in the least-squares sense.
#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "curves_internal.h"

namespace bwthumb::engine::exo {
namespace {

// D-exo-23: coplanar means normals within 2° and the point within 1e-6 normalised units of the
// plane; strictly inside means every barycentric coordinate above 1e-4.
constexpr double kCoplanarCos = 0.99939;
constexpr double kCoplanarDistance = 1e-6;
constexpr double kInsideMargin = 1e-4;

struct Fit {
  Bezier curve;
  double error = 0;
  size_t worst = 0;
};

Vec3 bernsteinPoint(const Bezier& b, double t) { return b.at(t); }
Vec3 derivative(const Bezier& b, double t) {
  const double u = 1 - t;
  return (b.p[1] - b.p[0]) * (3 * u * u) + (b.p[2] - b.p[1]) * (6 * u * t) + (b.p[3] - b.p[2]) * (3 * t * t);
}
Vec3 second(const Bezier& b, double t) {
  return (b.p[2] - b.p[1] * 2 + b.p[0]) * (6 * (1 - t)) + (b.p[3] - b.p[2] * 2 + b.p[1]) * (6 * t);
}

Fit fitOne(const std::vector<Vec3>& pts, size_t a, size_t b) {
  Fit fit;
  const Vec3 p0 = pts[a], p3 = pts[b];
  fit.curve.p = {p0, p0 + (p3 - p0) / 3.0, p0 + (p3 - p0) * (2.0 / 3.0), p3};
  if (b - a < 2) return fit;
  std::vector<double> u(b - a + 1, 0.0);
  for (size_t i = a + 1; i <= b; ++i) u[i - a] = u[i - a - 1] + length(pts[i] - pts[i - 1]);
  const double total = u.back();
  if (total <= 0) return fit;
  for (double& x : u) x /= total;
  for (int round = 0; round < 4; ++round) {
    double c11 = 0, c12 = 0, c22 = 0;
    Vec3 r1, r2;
    for (size_t i = 0; i < u.size(); ++i) {
      const double t = u[i], s = 1 - t;
      const double b0 = s * s * s, b1 = 3 * s * s * t, b2 = 3 * s * t * t, b3 = t * t * t;
      const Vec3 r = pts[a + i] - p0 * b0 - p3 * b3;
      c11 += b1 * b1;
      c12 += b1 * b2;
      c22 += b2 * b2;
      r1 += r * b1;
      r2 += r * b2;
    }
    const double det = c11 * c22 - c12 * c12;
    if (std::abs(det) > 1e-12 * std::max(1.0, c11 * c22)) {
      fit.curve.p[1] = (r1 * c22 - r2 * c12) / det;
      fit.curve.p[2] = (r2 * c11 - r1 * c12) / det;
    }
    // Newton reparameterisation (interior samples only; the ends are fixed at 0 and 1).
    for (size_t i = 1; i + 1 < u.size(); ++i) {
      const Vec3 d = fit.curve.at(u[i]) - pts[a + i];
      const Vec3 d1 = derivative(fit.curve, u[i]), d2 = second(fit.curve, u[i]);
      const double den = dot(d1, d1) + dot(d, d2);
      if (std::abs(den) > 1e-300) u[i] = std::clamp(u[i] - dot(d, d1) / den, 0.0, 1.0);
    }
  }
  // Guard against ill-conditioned fits: inner control points farther from the samples' box than
  // its diagonal fall back to the chord thirds.
  Aabb box;
  for (size_t i = a; i <= b; ++i) box.extend(pts[i]);
  const double reach = std::max(box.diagonal(), 1e-12);
  for (int k = 1; k <= 2; ++k) {
    const Vec3 q = fit.curve.p[static_cast<size_t>(k)];
    const Vec3 c{std::clamp(q.x, box.lo.x, box.hi.x), std::clamp(q.y, box.lo.y, box.hi.y), std::clamp(q.z, box.lo.z, box.hi.z)};
    if (!isFinite(q) || length(q - c) > reach) fit.curve.p = {p0, p0 + (p3 - p0) / 3.0, p0 + (p3 - p0) * (2.0 / 3.0), p3};
  }
  // Error at the samples and between them (the curve must not swing out between two samples).
  for (size_t i = 0; i < u.size(); ++i) {
    double e = length(fit.curve.at(u[i]) - pts[a + i]);
    if (i + 1 < u.size()) {
      const Vec3 mid = (pts[a + i] + pts[a + i + 1]) * 0.5;
      const Vec3 seg = pts[a + i + 1] - pts[a + i];
      const Vec3 q = fit.curve.at(0.5 * (u[i] + u[i + 1]));
      // distance from q to the segment
      const double l2 = dot(seg, seg);
      const double s = l2 > 0 ? std::clamp(dot(q - pts[a + i], seg) / l2, 0.0, 1.0) : 0.0;
      e = std::max(e, length(q - (pts[a + i] + seg * s)));
      (void)mid;
    }
    if (e > fit.error) {
      fit.error = e;
      fit.worst = a + i;
    }
  }
  return fit;
}

void fitRange(const std::vector<Vec3>& pts, size_t a, size_t b, double tol,
              std::vector<BezierPiece>* out) {
  Fit fit = fitOne(pts, a, b);
  if (fit.error <= tol || b - a < 2) {
    out->push_back(BezierPiece{fit.curve, static_cast<uint32_t>(a), static_cast<uint32_t>(b), fit.error});
    return;
  }
  const size_t split = std::clamp(fit.worst == a ? (a + b) / 2 : fit.worst, a + 1, b - 1);
  fitRange(pts, a, split, tol, out);
  fitRange(pts, split, b, tol, out);
}

}  // namespace

Vec3 Bezier::at(double t) const {
  const double s = 1 - t;
  return p[0] * (s * s * s) + p[1] * (3 * s * s * t) + p[2] * (3 * s * t * t) + p[3] * (t * t * t);
}

std::vector<BezierPiece> fitBeziers(const std::vector<Vec3>& points, double tolerance) {
  std::vector<BezierPiece> out;
  if (points.size() < 2) return out;
  const size_t last = points.size() - 1;
  if (points.front() == points.back() && points.size() >= 4) {
    fitRange(points, 0, last / 2, tolerance, &out);
    fitRange(points, last / 2, last, tolerance, &out);
  } else {
    fitRange(points, 0, last, tolerance, &out);
  }
  (void)bernsteinPoint;
  return out;
}

std::vector<NetEdge> networkEdges(const Model& model, const MeshTopology& topo,
                                  const std::vector<uint32_t>& triangle_part,
                                  const std::vector<uint32_t>& triangle_patch) {
  std::map<std::pair<uint32_t, uint32_t>, NetEdge> edges;
  // D-exo-23: two coplanar triangles with the same normal on the same side of their shared edge
  // fold over each other there (overlapping triangles of one surface); the surface ends at the edge
  // unless a third triangle continues across it (the coverage test below).
  auto folded = [&](uint32_t t, int k) {
    const uint32_t nb = topo.neighbour[t][k];
    if (nb == kNone || dot(topo.normal[t], topo.normal[nb]) < kCoplanarCos) return false;
    const auto& tri = model.triangles[t];
    const uint32_t a = tri[k], b = tri[(k + 1) % 3], c = tri[(k + 2) % 3];
    uint32_t d = kNone;
    for (uint32_t v : model.triangles[nb])
      if (v != a && v != b) d = v;
    if (d == kNone) return false;
    const Vec3 pa = model.vertices[a].toDouble(), e = model.vertices[b].toDouble() - pa;
    return dot(cross(e, model.vertices[c].toDouble() - pa), cross(e, model.vertices[d].toDouble() - pa)) > 0;
  };
  for (uint32_t t = 0; t < model.triangles.size(); ++t) {
    const auto& tri = model.triangles[t];
    for (int k = 0; k < 3; ++k) {
      uint32_t a = tri[k], b = tri[(k + 1) % 3];
      if (a == b) continue;
      if (a > b) std::swap(a, b);
      const uint32_t nb = topo.neighbour[t][k];
      NetEdge e{a, b, triangle_patch[t], kNone, triangle_part[t], kNone, CurveType::kPerceptual, 0.0,
                model.triangle_component[t]};
      if (nb != kNone && folded(t, k)) {
        if (nb < t) continue;
        e.p0 = triangle_patch[t];  // a fold: the surface's boundary, like an open edge
      } else if (nb != kNone) {
        if (nb < t || triangle_patch[nb] == triangle_patch[t]) continue;
        e.p0 = std::min(triangle_patch[t], triangle_patch[nb]);
        e.p1 = std::max(triangle_patch[t], triangle_patch[nb]);
        e.part0 = triangle_patch[t] < triangle_patch[nb] ? triangle_part[t] : triangle_part[nb];
        e.part1 = triangle_patch[t] < triangle_patch[nb] ? triangle_part[nb] : triangle_part[t];
        e.type = triangle_part[t] == triangle_part[nb] ? CurveType::kNormalBased : CurveType::kPerceptual;
        e.angle = std::acos(std::clamp(dot(topo.normal[t], topo.normal[nb]), -1.0, 1.0));
      }
      edges.emplace(std::make_pair(a, b), e);  // a non-manifold edge: the first triangle's view
    }
  }
  // D-exo-8: an open edge whose twin by position is an open edge of another piece (unwelded
  // primitives, split exports) with a face normal within kSeamAngle is a seam, not a boundary.
  constexpr double kSeamCos = 0.866;  // 30°
  {
    struct Open {
      std::array<int64_t, 6> key;  // end positions quantised to 1e-5 normalised units
      uint32_t a, b;
      Vec3 normal;
    };
    std::vector<Open> open;
    for (uint32_t t = 0; t < model.triangles.size(); ++t) {
      const auto& tri = model.triangles[t];
      for (int k = 0; k < 3; ++k) {
        if (topo.neighbour[t][k] != kNone) continue;
        uint32_t a = tri[k], b = tri[(k + 1) % 3];
        if (a == b) continue;
        auto q = [](float x) { return static_cast<int64_t>(std::llround(static_cast<double>(x) * 1e5)); };
        std::array<int64_t, 3> qa{q(model.vertices[a].x), q(model.vertices[a].y), q(model.vertices[a].z)};
        std::array<int64_t, 3> qb{q(model.vertices[b].x), q(model.vertices[b].y), q(model.vertices[b].z)};
        if (qb < qa) std::swap(qa, qb);
        open.push_back({{qa[0], qa[1], qa[2], qb[0], qb[1], qb[2]}, std::min(a, b), std::max(a, b), topo.normal[t]});
      }
    }
    std::sort(open.begin(), open.end(), [](const Open& x, const Open& y) { return x.key < y.key; });
    for (size_t i = 0; i < open.size();) {
      size_t j = i + 1;
      while (j < open.size() && open[j].key == open[i].key) ++j;
      if (j - i == 2 && (open[i].a != open[i + 1].a || open[i].b != open[i + 1].b) &&
          std::abs(dot(open[i].normal, open[i + 1].normal)) >= kSeamCos) {
        edges.erase({open[i].a, open[i].b});
        edges.erase({open[i + 1].a, open[i + 1].b});
      }
      i = j;
    }
  }
  // D-exo-23: an open edge over which a coplanar triangle of its component continues (overlapping
  // triangles of one surface: strips stored as lists, doubled fans) is inside the surface, not its
  // boundary: at a quarter and three quarters of its length the surface lies on both sides.
  {
    std::map<uint32_t, std::vector<uint32_t>> around;  // open-edge vertex -> incident triangles
    std::vector<std::tuple<uint32_t, uint32_t, uint32_t>> open_edges;  // (a, b, triangle)
    for (uint32_t t = 0; t < model.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = model.triangles[t][k], b = model.triangles[t][(k + 1) % 3];
        if ((topo.neighbour[t][k] != kNone && !folded(t, k)) || a == b) continue;
        open_edges.emplace_back(a, b, t);
        around[a];
        around[b];
      }
    if (!open_edges.empty()) {
      for (uint32_t t = 0; t < model.triangles.size(); ++t)
        for (uint32_t v : model.triangles[t])
          if (auto it = around.find(v); it != around.end()) it->second.push_back(t);
      auto pos = [&](uint32_t v) { return model.vertices[v].toDouble(); };
      // p strictly inside triangle u (in its plane within plane_eps, barycentrics above bary_eps).
      auto inside = [&](const Vec3& p, uint32_t u) {
        const auto& tri = model.triangles[u];
        const Vec3 a = pos(tri[0]), b = pos(tri[1]), c = pos(tri[2]);
        const Vec3 n = cross(b - a, c - a);
        const double n2 = dot(n, n);
        if (n2 <= 0) return false;
        if (std::abs(dot(p - a, n)) > kCoplanarDistance * std::sqrt(n2)) return false;
        const double w0 = dot(cross(c - b, p - b), n) / n2, w1 = dot(cross(a - c, p - c), n) / n2,
                     w2 = dot(cross(b - a, p - a), n) / n2;
        return w0 > kInsideMargin && w1 > kInsideMargin && w2 > kInsideMargin;
      };
      for (const auto& open_edge : open_edges) {
        // Plain copies: clang before 16 cannot capture structured bindings in a lambda.
        const auto a = std::get<0>(open_edge), b = std::get<1>(open_edge);
        const auto t = std::get<2>(open_edge);
        auto covered = [&](double f) {
          const Vec3 p = pos(a) + (pos(b) - pos(a)) * f;
          for (uint32_t v : {a, b})
            for (uint32_t u : around[v])
              if (u != t && model.triangle_component[u] == model.triangle_component[t] &&
                  dot(topo.normal[u], topo.normal[t]) >= kCoplanarCos && inside(p, u))
                return true;
          return false;
        };
        if (covered(0.25) && covered(0.75)) edges.erase({std::min(a, b), std::max(a, b)});
      }
    }
  }
  std::vector<NetEdge> list;
  list.reserve(edges.size());
  for (auto& [key, e] : edges) list.push_back(e);
  return list;
}

std::vector<NetEdge> mergedEdges(const std::vector<NetEdge>& edges, const std::vector<uint32_t>& patch_root,
                                 const std::vector<uint32_t>& part_root) {
  std::vector<NetEdge> out;
  out.reserve(edges.size());
  for (NetEdge e : edges) {
    e.p0 = patch_root[e.p0];
    e.part0 = part_root[e.part0];
    if (e.p1 != kNone) {
      e.p1 = patch_root[e.p1];
      e.part1 = part_root[e.part1];
      if (e.p0 == e.p1) continue;
      if (e.p0 > e.p1) {
        std::swap(e.p0, e.p1);
        std::swap(e.part0, e.part1);
      }
      e.type = e.part0 == e.part1 ? CurveType::kNormalBased : CurveType::kPerceptual;
    }
    out.push_back(e);
  }
  return out;
}

std::vector<Curve> chainEdges(const Model& model, const std::vector<NetEdge>& list, double tolerance, bool fit) {
  // Vertex -> incident network edges.
  std::map<uint32_t, std::vector<uint32_t>> incident;
  for (uint32_t i = 0; i < list.size(); ++i) {
    incident[list[i].a].push_back(i);
    incident[list[i].b].push_back(i);
  }
  auto sameCurve = [&](uint32_t i, uint32_t j) {
    return list[i].p0 == list[j].p0 && list[i].p1 == list[j].p1 && list[i].type == list[j].type;
  };
  auto isJunction = [&](uint32_t v) {
    const auto& inc = incident[v];
    return inc.size() != 2 || !sameCurve(inc[0], inc[1]);
  };
  std::vector<uint8_t> used(list.size(), 0);
  std::vector<Curve> curves;
  auto walk = [&](uint32_t start_vertex, uint32_t first_edge) {
    Curve c;
    c.type = list[first_edge].type;
    c.patches = {list[first_edge].p0, list[first_edge].p1};
    c.component = list[first_edge].component;
    c.vertices.push_back(start_vertex);
    uint32_t v = start_vertex, e = first_edge;
    double angle_sum = 0;
    for (;;) {
      used[e] = 1;
      angle_sum += list[e].angle;
      const uint32_t w = list[e].a == v ? list[e].b : list[e].a;
      c.length += length(model.vertices[w].toDouble() - model.vertices[v].toDouble());
      c.vertices.push_back(w);
      v = w;
      if (v == start_vertex) {
        c.closed = true;
        break;
      }
      if (isJunction(v)) break;
      const auto& inc = incident[v];
      const uint32_t nxt = inc[0] == e ? inc[1] : inc[0];
      if (used[nxt]) break;
      e = nxt;
    }
    c.sharpness = angle_sum / static_cast<double>(c.vertices.size() - 1);
    c.spans.push_back(CurveSpan{0, static_cast<uint32_t>(c.vertices.size() - 1), c.patches});
    if (fit) {
      std::vector<Vec3> pts;
      pts.reserve(c.vertices.size());
      for (uint32_t vv : c.vertices) pts.push_back(model.vertices[vv].toDouble());
      c.beziers = fitBeziers(pts, tolerance);
    }
    curves.push_back(std::move(c));
  };
  for (const auto& [v, inc] : incident) {
    if (!isJunction(v)) continue;
    for (uint32_t e : inc)
      if (!used[e]) walk(v, e);
  }
  for (uint32_t i = 0; i < list.size(); ++i)  // loops without a junction
    if (!used[i]) walk(std::min(list[i].a, list[i].b), i);
  return curves;
}

std::vector<Curve> extractCurves(const Model& model, const MeshTopology& topo,
                                 const std::vector<uint32_t>& triangle_part,
                                 const std::vector<uint32_t>& triangle_patch, double tolerance,
                                 bool fit) {
  return chainEdges(model, networkEdges(model, topo, triangle_part, triangle_patch), tolerance, fit);
}

namespace {

// Unit tangent of a fitted chain at one end, pointing into the chain: the first non-degenerate
// control polygon leg of its end piece, the chord when the fit is missing.
Vec3 endTangent(const Model& model, const Curve& c, int end) {
  if (!c.beziers.empty()) {
    const Bezier& b = end == 0 ? c.beziers.front().curve : c.beziers.back().curve;
    const Vec3 p0 = end == 0 ? b.p[0] : b.p[3];
    for (int k = 1; k <= 3; ++k) {
      const Vec3 d = (end == 0 ? b.p[static_cast<size_t>(k)] : b.p[static_cast<size_t>(3 - k)]) - p0;
      if (length(d) > 1e-12) return normalize(d);
    }
  }
  const size_t n = c.vertices.size();
  const Vec3 a = model.vertices[end == 0 ? c.vertices[0] : c.vertices[n - 1]].toDouble();
  const Vec3 b = model.vertices[end == 0 ? c.vertices[1] : c.vertices[n - 2]].toDouble();
  return normalize(b - a);
}

// The chain reversed: vertices, Bézier pieces (control points and sample ranges) and spans.
void reverseChain(Curve* c) {
  const auto last = static_cast<uint32_t>(c->vertices.size() - 1);
  std::reverse(c->vertices.begin(), c->vertices.end());
  std::reverse(c->beziers.begin(), c->beziers.end());
  for (BezierPiece& b : c->beziers) {
    std::reverse(b.curve.p.begin(), b.curve.p.end());
    const uint32_t f = b.first_sample;
    b.first_sample = last - b.last_sample;
    b.last_sample = last - f;
  }
  std::reverse(c->spans.begin(), c->spans.end());
  for (CurveSpan& s : c->spans) {
    const uint32_t f = s.first_vertex;
    s.first_vertex = last - s.last_vertex;
    s.last_vertex = last - f;
  }
}

}  // namespace

std::vector<Curve> linkStrokes(const Model& model, std::vector<Curve> chains, double turn_deg) {
  if (turn_deg <= 0 || chains.empty()) return chains;
  const double min_cos = std::cos(std::min(turn_deg, 90.0) * 3.14159265358979323846 / 180.0);
  const auto nc = static_cast<uint32_t>(chains.size());
  // Ends of open chains per vertex: end id = 2 * chain + (0 front, 1 back).
  std::map<uint32_t, std::vector<uint32_t>> at;
  for (uint32_t i = 0; i < nc; ++i) {
    const Curve& c = chains[i];
    if (c.closed || c.vertices.size() < 2) continue;
    at[c.vertices.front()].push_back(2 * i);
    at[c.vertices.back()].push_back(2 * i + 1);
  }
  std::vector<uint32_t> mate(2 * size_t{nc}, kNone);
  for (const auto& [v, ends] : at) {
    if (ends.size() < 2) continue;
    std::vector<std::tuple<double, uint32_t, uint32_t>> pairs;  // (cos of the tangents, end, end)
    for (size_t a = 0; a < ends.size(); ++a)
      for (size_t b = a + 1; b < ends.size(); ++b) {
        const Curve &ca = chains[ends[a] / 2], &cb = chains[ends[b] / 2];
        if (ca.type != cb.type || ca.component != cb.component) continue;
        const double d = dot(endTangent(model, ca, static_cast<int>(ends[a] % 2)),
                             endTangent(model, cb, static_cast<int>(ends[b] % 2)));
        if (-d >= min_cos) pairs.emplace_back(d, ends[a], ends[b]);
      }
    std::sort(pairs.begin(), pairs.end());
    for (const auto& [d, ea, eb] : pairs)
      if (mate[ea] == kNone && mate[eb] == kNone) {
        mate[ea] = eb;
        mate[eb] = ea;
      }
  }
  std::vector<uint8_t> used(nc, 0);
  std::vector<Curve> strokes;
  // Appends chain i entered at end `entry` (oriented to start there) to `s`.
  auto append = [&](Curve* s, uint32_t i, uint32_t entry) {
    Curve c = std::move(chains[i]);
    used[i] = 1;
    if (entry == 1) reverseChain(&c);
    if (s->vertices.empty()) {
      *s = std::move(c);
      return;
    }
    const auto offset = static_cast<uint32_t>(s->vertices.size() - 1);
    const double edges_s = static_cast<double>(s->vertices.size() - 1), edges_c = static_cast<double>(c.vertices.size() - 1);
    s->sharpness = (s->sharpness * edges_s + c.sharpness * edges_c) / (edges_s + edges_c);
    s->length += c.length;
    s->vertices.insert(s->vertices.end(), c.vertices.begin() + 1, c.vertices.end());
    for (BezierPiece b : c.beziers) {
      b.first_sample += offset;
      b.last_sample += offset;
      s->beziers.push_back(b);
    }
    for (CurveSpan sp : c.spans) {
      sp.first_vertex += offset;
      sp.last_vertex += offset;
      s->spans.push_back(sp);
    }
  };
  auto walk = [&](uint32_t i, uint32_t entry) {
    Curve s;
    const uint32_t start = 2 * i + entry;
    for (;;) {
      append(&s, i, entry);
      const uint32_t next = mate[2 * i + (1 - entry)];
      if (next == kNone || used[next / 2]) {
        if (next == start) s.closed = true;  // a cycle of joined chains
        break;
      }
      i = next / 2;
      entry = next % 2;
    }
    // The stroke's patches: those of its longest span.
    size_t best = 0;
    for (size_t k = 1; k < s.spans.size(); ++k)
      if (s.spans[k].last_vertex - s.spans[k].first_vertex > s.spans[best].last_vertex - s.spans[best].first_vertex) best = k;
    s.patches = s.spans[best].patches;
    strokes.push_back(std::move(s));
  };
  // Open strokes from their free ends first, then the cycles of joined chains.
  for (uint32_t i = 0; i < nc; ++i) {
    if (used[i]) continue;
    if (chains[i].closed || mate[2 * i] == kNone) walk(i, 0);
    else if (mate[2 * i + 1] == kNone) walk(i, 1);
  }
  for (uint32_t i = 0; i < nc; ++i)
    if (!used[i]) walk(i, 0);
  return strokes;
}

}  // namespace bwthumb::engine::exo
