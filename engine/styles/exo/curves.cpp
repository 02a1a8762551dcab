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

std::vector<Curve> extractCurves(const Model& model, const MeshTopology& topo,
                                 const std::vector<uint32_t>& triangle_part,
                                 const std::vector<uint32_t>& triangle_patch, double tolerance,
                                 bool fit) {
  struct NetEdge {
    uint32_t a, b;
    uint32_t p0, p1;  // patches (p0 <= p1; kNone sorts last)
    CurveType type;
    double angle;
    uint32_t component;
  };
  std::map<std::pair<uint32_t, uint32_t>, NetEdge> edges;
  for (uint32_t t = 0; t < model.triangles.size(); ++t) {
    const auto& tri = model.triangles[t];
    for (int k = 0; k < 3; ++k) {
      uint32_t a = tri[k], b = tri[(k + 1) % 3];
      if (a == b) continue;
      if (a > b) std::swap(a, b);
      const uint32_t nb = topo.neighbour[t][k];
      NetEdge e{a, b, triangle_patch[t], kNone, CurveType::kPerceptual, 0.0, model.triangle_component[t]};
      if (nb != kNone) {
        if (nb < t || triangle_patch[nb] == triangle_patch[t]) continue;
        e.p0 = std::min(triangle_patch[t], triangle_patch[nb]);
        e.p1 = std::max(triangle_patch[t], triangle_patch[nb]);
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
  std::vector<NetEdge> list;
  list.reserve(edges.size());
  for (auto& [key, e] : edges) list.push_back(e);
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

}  // namespace bwthumb::engine::exo
