// SPDX-License-Identifier: GPL-3.0-or-later
// Pattern generation (§3 Fig. 3, §5.1, §6): clipping patterns as analytic fields intersected with
// the segment's signed distance (max of the two fields, §6 "clipped"), growth patterns grown inside
// the segment under its distance field (§6.1 splines with parallel-transport frames and spirals,
// §6.2 Voronoi walls and space-colonisation branches), and the printable connectors (D-fill-6).
#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <numbers>
#include <random>

#include "styles/fill/fill_internal.h"

namespace bwthumb::engine::fill::detail {
namespace {

constexpr float kFar = 1e30f;

// Seeded generator with platform-independent conversions.
struct Rng {
  explicit Rng(uint64_t seed) : g(seed) {}
  double uniform() { return static_cast<double>(g() >> 11) * 0x1.0p-53; }
  size_t below(size_t n) { return n == 0 ? 0 : static_cast<size_t>(g() % n); }
  std::mt19937_64 g;
};

// Signed distance to the nearest of the slabs centred at (k + 1/2)·spacing from the segment's
// centroid (D-fill-13: half a spacing off the centroid, so that on a segment of a whole number of
// spacings, such as a box seen along its faces, no slab lies on a face and paints it solid).
double slab(double u, double spacing, double thickness) {
  return std::abs(u - spacing * (std::floor(u / spacing) + 0.5)) - 0.5 * thickness;
}

// Voxels of the segment with depth (-sdf) in [lo, hi], as lattice coordinates.
std::vector<std::array<int, 3>> voxelsAtDepth(const Field& sdf, double lo, double hi) {
  std::vector<std::array<int, 3>> out;
  const Box3i& b = sdf.box;
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i) {
        const double depth = -sdf.v[sdf.index(i, j, k)];
        if (depth >= lo && depth <= hi) out.push_back({i, j, k});
      }
  return out;
}

Vec3 centreOf(const Field& f, const std::array<int, 3>& c) { return f.centre(c[0], c[1], c[2]); }

// min(field, distance to the capsule a-b minus radius) over the capsule's neighbourhood.
void stampCapsule(Field* field, const Vec3& a, const Vec3& b, double radius) {
  const double h = field->h, reach = radius + 2.0 * h;
  Box3i r;
  for (int c = 0; c < 3; ++c) {
    r.lo[c] = std::max(field->box.lo[c], static_cast<int>(std::floor((std::min(a[c], b[c]) - reach) / h)));
    r.hi[c] = std::min(field->box.hi[c], static_cast<int>(std::ceil((std::max(a[c], b[c]) + reach) / h)) + 1);
    if (r.lo[c] >= r.hi[c]) return;
  }
  const Vec3 ab = b - a;
  const double len2 = dot(ab, ab);
  for (int k = r.lo[2]; k < r.hi[2]; ++k)
    for (int j = r.lo[1]; j < r.hi[1]; ++j)
      for (int i = r.lo[0]; i < r.hi[0]; ++i) {
        const Vec3 p = field->centre(i, j, k);
        const double t = len2 > 0 ? std::clamp(dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
        const double d = length(p - (a + ab * t)) - radius;
        float& v = field->v[field->index(i, j, k)];
        v = std::min(v, static_cast<float>(d));
      }
}

// Catmull-Rom through the control points, `steps` samples per span.
std::vector<Vec3> catmullRom(const std::vector<Vec3>& c, int steps) {
  std::vector<Vec3> out;
  if (c.size() < 2) return c;
  for (size_t i = 0; i + 1 < c.size(); ++i) {
    const Vec3 p0 = c[i == 0 ? 0 : i - 1], p1 = c[i], p2 = c[i + 1],
               p3 = c[std::min(c.size() - 1, i + 2)];
    for (int s = 0; s < steps; ++s) {
      const double t = static_cast<double>(s) / steps, t2 = t * t, t3 = t2 * t;
      out.push_back((p1 * 2.0 + (p2 - p0) * t + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * t2 +
                     (p1 * 3.0 - p0 - p2 * 3.0 + p3) * t3) *
                    0.5);
    }
  }
  out.push_back(c.back());
  return out;
}

// §6.1: a generalized cylinder around the polyline with parallel-transport frames (Hanson and Ma):
// the normal is carried from sample to sample by the minimal rotation taking one tangent to the
// next, so the tube does not twist. Closed (capped), outward winding, appended to `mesh`.
void sweepTube(const std::vector<Vec3>& path, double radius, int sides, RawMesh* mesh) {
  if (path.size() < 2) return;
  const size_t n = path.size();
  std::vector<Vec3> tangent(n);
  for (size_t i = 0; i < n; ++i) {
    const Vec3 d = path[std::min(n - 1, i + 1)] - path[i == 0 ? 0 : i - 1];
    tangent[i] = normalize(d);
  }
  for (size_t i = 0; i < n; ++i)
    if (length(tangent[i]) == 0) tangent[i] = i > 0 ? tangent[i - 1] : Vec3{0, 0, 1};
  Vec3 normal = std::abs(tangent[0].x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  normal = normalize(normal - tangent[0] * dot(normal, tangent[0]));
  const uint32_t base = static_cast<uint32_t>(mesh->vertices.size());
  for (size_t i = 0; i < n; ++i) {
    if (i > 0) {
      const Vec3 axis = cross(tangent[i - 1], tangent[i]);
      const double s = length(axis), c = dot(tangent[i - 1], tangent[i]);
      if (s > 1e-12) {
        const Vec3 k = axis / s;
        const double angle = std::atan2(s, c);
        // Rodrigues' rotation of the normal about k.
        normal = normal * std::cos(angle) + cross(k, normal) * std::sin(angle) +
                 k * (dot(k, normal) * (1 - std::cos(angle)));
      }
      normal = normalize(normal - tangent[i] * dot(normal, tangent[i]));
    }
    const Vec3 binormal = cross(tangent[i], normal);
    for (int s = 0; s < sides; ++s) {
      const double phi = 2 * std::numbers::pi * s / sides;
      mesh->vertices.push_back(
          Vec3f::from(path[i] + (normal * std::cos(phi) + binormal * std::sin(phi)) * radius));
    }
  }
  const uint32_t S = static_cast<uint32_t>(sides);
  for (uint32_t i = 0; i + 1 < n; ++i)
    for (uint32_t s = 0; s < S; ++s) {
      const uint32_t a = base + i * S + s, b = base + i * S + (s + 1) % S,
                     c = base + (i + 1) * S + s, d = base + (i + 1) * S + (s + 1) % S;
      mesh->triangles.push_back({a, b, c});
      mesh->triangles.push_back({b, d, c});
    }
  const uint32_t c0 = static_cast<uint32_t>(mesh->vertices.size());
  mesh->vertices.push_back(Vec3f::from(path.front()));
  const uint32_t c1 = c0 + 1;
  mesh->vertices.push_back(Vec3f::from(path.back()));
  const uint32_t last = base + static_cast<uint32_t>(n - 1) * S;
  for (uint32_t s = 0; s < S; ++s) {
    mesh->triangles.push_back({c0, base + (s + 1) % S, base + s});
    mesh->triangles.push_back({c1, last + s, last + (s + 1) % S});
  }
}

// Splits a dense path where it leaves the segment (growth patterns need no clipping, §6, but a
// spline between two inside samples may cut a concave corner).
std::vector<std::vector<Vec3>> insideRuns(const std::vector<Vec3>& path, const Field& sdf,
                                          double margin) {
  std::vector<std::vector<Vec3>> runs(1);
  for (const auto& p : path) {
    if (sdf.sample(p) <= -margin) {
      runs.back().push_back(p);
    } else if (!runs.back().empty()) {
      runs.emplace_back();
    }
  }
  std::erase_if(runs, [](const std::vector<Vec3>& r) { return r.size() < 3; });
  return runs;
}

void emitPaths(const std::vector<std::vector<Vec3>>& paths, const Field& sdf, double radius,
               bool volume_only, PatternOutput* out) {
  if (volume_only) {
    out->field.reset(sdf.box, sdf.h, kFar);
    for (const auto& p : paths)
      for (size_t i = 0; i + 1 < p.size(); ++i) stampCapsule(&out->field, p[i], p[i + 1], radius);
    for (size_t i = 0; i < out->field.v.size(); ++i)
      out->field.v[i] = std::max(out->field.v[i], sdf.v[i]);
    out->field.outside = sdf.outside;
    return;
  }
  out->explicit_mesh = true;
  for (const auto& p : paths) sweepTube(p, radius, 8, &out->mesh);
}

struct FrameCoords {
  Vec3 origin;
  std::array<Vec3, 3> axes;
  std::array<double, 3> operator()(const Vec3& p) const {
    const Vec3 d = p - origin;
    return {dot(d, axes[0]), dot(d, axes[1]), dot(d, axes[2])};
  }
};

}  // namespace

PatternParams deriveParams(Pattern pattern, const Evidence& e, const FillOptions& options, double h,
                           uint64_t seed) {
  PatternParams p;
  p.pattern = pattern;
  p.seed = seed;
  p.origin = e.centroid;
  p.axes = e.axes;
  // A RANSAC cylinder or cone gives the main axis of rings, tubes, planes and spirals (§5.3: "a
  // sequence of rings" along the cone).
  if (e.shape == ShapeClass::kCylinder || e.shape == ShapeClass::kCone) {
    const Primitive want = e.shape == ShapeClass::kCylinder ? Primitive::kCylinder : Primitive::kCone;
    for (const auto& prim : e.primitives) {
      if (prim.type != want || length(prim.axis) == 0) continue;
      Vec3 a0 = normalize(prim.axis);
      if (dot(a0, e.axes[0]) < 0) a0 = -a0;
      Vec3 a1 = e.axes[1] - a0 * dot(e.axes[1], a0);
      if (length(a1) < 1e-6) a1 = e.axes[2] - a0 * dot(e.axes[2], a0);
      a1 = normalize(a1);
      p.axes = {a0, a1, normalize(cross(a0, a1))};
      break;
    }
  }
  double t = options.thickness > 0 ? 2.0 * options.thickness : 2.5 * h;
  if (options.printable) t = std::max(t, 2.0 * options.min_wall);
  p.thickness = std::max(t, 2.0 * h);
  p.epsilon = std::max(2.0 * options.epsilon, 2.0 * h);
  // §5.1: "a proposal of an optimal distribution of these primitives along the main directions"
  // from the eigenvalues: 8 planes along the main axis, sqrt(l_k / l_1) times as many along the
  // others (D-fill-5), at least 3 thicknesses apart.
  const double l0 = std::max(e.eigenvalues[0], 1e-12);
  for (size_t k = 0; k < 3; ++k) {
    const double extent = std::max(e.extent_hi[k] - e.extent_lo[k], h);
    double s;
    if (options.spacing > 0) {
      s = 2.0 * options.spacing;
    } else {
      const double n = std::clamp(std::round(8.0 * std::sqrt(e.eigenvalues[k] / l0)), 2.0, 16.0);
      s = extent / n;
    }
    p.spacing[k] = std::max(s, 3.0 * p.thickness);
  }
  return p;
}

PatternOutput generatePattern(const SegmentVolume& volume, PatternParams* params, bool volume_only) {
  PatternOutput out;
  const Field& sdf = volume.sdf;
  const double h = sdf.h, t = params->thickness;
  const FrameCoords frame{params->origin, params->axes};
  Rng rng(params->seed);
  auto clipped = [&](auto&& pattern_field) {
    out.field.reset(sdf.box, h, sdf.outside);
    const Box3i& b = sdf.box;
    for (int k = b.lo[2]; k < b.hi[2]; ++k)
      for (int j = b.lo[1]; j < b.hi[1]; ++j)
        for (int i = b.lo[0]; i < b.hi[0]; ++i) {
          const size_t idx = sdf.index(i, j, k);
          const float s = sdf.v[idx];
          if (s >= 3.0f * static_cast<float>(h)) {
            out.field.v[idx] = s;
            continue;
          }
          const auto u = frame(sdf.centre(i, j, k));
          out.field.v[idx] = std::max(s, static_cast<float>(pattern_field(u, s)));
        }
  };
  const auto& sp = params->spacing;
  switch (params->pattern) {
    case Pattern::kParallelPlanes: {
      // Slabs perpendicular to the main axis and a spine along it that joins them (Fig. 3).
      clipped([&](const std::array<double, 3>& u, float) {
        return std::min(slab(u[0], sp[0], t), std::hypot(u[1], u[2]) - 0.75 * t);
      });
      break;
    }
    case Pattern::kCrossedPlanes:
      clipped([&](const std::array<double, 3>& u, float) {
        return std::min(slab(u[0], sp[0], t), slab(u[1], sp[1], t));
      });
      break;
    case Pattern::kRings: {
      // Slabs kept only within 1.5 thicknesses of the surface: rings that follow the segment.
      const double wall = 1.5 * t;
      clipped([&](const std::array<double, 3>& u, float s) {
        return std::max(slab(u[0], sp[0], t), -(static_cast<double>(s) + wall));
      });
      break;
    }
    case Pattern::kTubes: {
      const double s = sp[1], radius = 0.3 * s;
      clipped([&](const std::array<double, 3>& u, float) {
        const double a = u[1] - s * std::round(u[1] / s), b = u[2] - s * std::round(u[2] / s);
        return std::abs(std::hypot(a, b) - radius) - 0.5 * t;
      });
      break;
    }
    case Pattern::kVoronoi: {
      // §6.2: cell walls of seeds distributed inside the volume, the field (d2 - d1) / 2 - t / 2.
      auto interior = voxelsAtDepth(sdf, 0.0, std::numeric_limits<double>::infinity());
      std::vector<Vec3> seeds;
      if (!interior.empty()) {
        const double cell = sp[0];
        const double vol = static_cast<double>(interior.size()) * h * h * h;
        const size_t n = static_cast<size_t>(std::clamp(std::round(vol / (cell * cell * cell)), 6.0, 64.0));
        for (size_t s = 0; s < n; ++s) seeds.push_back(centreOf(sdf, interior[rng.below(interior.size())]));
      }
      params->count = static_cast<uint32_t>(seeds.size());
      clipped([&](const std::array<double, 3>&, float) { return 0.0; });  // placeholder values
      const Box3i& b = sdf.box;
      for (int k = b.lo[2]; k < b.hi[2]; ++k)
        for (int j = b.lo[1]; j < b.hi[1]; ++j)
          for (int i = b.lo[0]; i < b.hi[0]; ++i) {
            const size_t idx = sdf.index(i, j, k);
            const float s = sdf.v[idx];
            if (s >= 3.0f * static_cast<float>(h)) continue;
            const Vec3 p = sdf.centre(i, j, k);
            double d1 = 1e30, d2 = 1e30;
            for (const auto& q : seeds) {
              const Vec3 d = p - q;
              const double dd = dot(d, d);
              if (dd < d1) {
                d2 = d1;
                d1 = dd;
              } else if (dd < d2) {
                d2 = dd;
              }
            }
            const double wall = seeds.size() < 2 ? 1e30 : 0.5 * (std::sqrt(d2) - std::sqrt(d1)) - 0.5 * t;
            out.field.v[idx] = std::max(s, static_cast<float>(wall));
          }
      return out;
    }
    case Pattern::kBranches: {
      // §6.2, space colonisation (Runions et al.): attractors near the surface (depth <= epsilon
      // plus the branch radius, Fig. 8), a root deep inside at the low end of the main axis; each
      // node grows one step towards the mean direction of the attractors nearest to it; attractors
      // within the kill distance of a node are removed.
      const double step = std::max(1.5 * t, 2.0 * h), kill = 2.0 * step;
      auto band = voxelsAtDepth(sdf, 0.5 * t, 0.5 * t + params->epsilon);
      if (band.empty()) band = voxelsAtDepth(sdf, 0.0, std::numeric_limits<double>::infinity());
      std::vector<Vec3> attractors;
      const size_t na = std::min<size_t>(600, band.size());
      for (size_t s = 0; s < na; ++s) attractors.push_back(centreOf(sdf, band[rng.below(band.size())]));
      auto deep = voxelsAtDepth(sdf, 0.5 * t, std::numeric_limits<double>::infinity());
      if (deep.empty()) deep = voxelsAtDepth(sdf, 0.0, std::numeric_limits<double>::infinity());
      std::vector<Vec3> nodes;
      std::vector<int> parent;
      if (!deep.empty() && !attractors.empty()) {
        size_t root = 0;
        double best = 1e300;
        for (size_t i = 0; i < deep.size(); ++i) {
          const double u0 = frame(centreOf(sdf, deep[i]))[0];
          if (u0 < best) {
            best = u0;
            root = i;
          }
        }
        nodes.push_back(centreOf(sdf, deep[root]));
        parent.push_back(-1);
      }
      std::vector<size_t> nearest(attractors.size(), 0);
      std::vector<double> nearest_d(attractors.size(), 1e300);
      std::vector<char> alive(attractors.size(), 1);
      size_t checked = 0;
      constexpr size_t kMaxNodes = 2500;
      for (int iter = 0; iter < 400 && !nodes.empty() && nodes.size() < kMaxNodes; ++iter) {
        for (size_t a = 0; a < attractors.size(); ++a) {
          if (!alive[a]) continue;
          for (size_t n = checked; n < nodes.size(); ++n) {
            const double d = length(attractors[a] - nodes[n]);
            if (d < nearest_d[a]) {
              nearest_d[a] = d;
              nearest[a] = n;
            }
          }
          if (nearest_d[a] < kill) alive[a] = 0;
        }
        checked = nodes.size();
        std::vector<Vec3> pull(nodes.size(), Vec3{0, 0, 0});
        std::vector<int> pulled(nodes.size(), 0);
        for (size_t a = 0; a < attractors.size(); ++a) {
          if (!alive[a]) continue;
          pull[nearest[a]] += normalize(attractors[a] - nodes[nearest[a]]);
          ++pulled[nearest[a]];
        }
        size_t grown = 0;
        const size_t count = nodes.size();
        for (size_t n = 0; n < count && nodes.size() < kMaxNodes; ++n) {
          if (pulled[n] == 0) continue;
          const Vec3 dir = normalize(pull[n]);
          if (length(dir) == 0) continue;
          const Vec3 q = nodes[n] + dir * step;
          if (sdf.sample(q) > 0) continue;
          nodes.push_back(q);
          parent.push_back(static_cast<int>(n));
          ++grown;
        }
        if (grown == 0) break;
      }
      params->count = static_cast<uint32_t>(nodes.size());
      // Pipe model: radius grows with the square root of the leaves a branch carries, capped at 3x.
      std::vector<double> leaves(nodes.size(), 0);
      for (size_t n = nodes.size(); n-- > 0;) {
        if (leaves[n] == 0) leaves[n] = 1;
        if (parent[n] >= 0) leaves[static_cast<size_t>(parent[n])] += leaves[n];
      }
      out.field.reset(sdf.box, h, kFar);
      for (size_t n = 1; n < nodes.size(); ++n) {
        const double r = 0.5 * t * std::min(3.0, std::sqrt(leaves[n]) * 0.5 + 0.5);
        stampCapsule(&out.field, nodes[static_cast<size_t>(parent[n])], nodes[n], r);
      }
      for (size_t i = 0; i < out.field.v.size(); ++i) out.field.v[i] = std::max(out.field.v[i], sdf.v[i]);
      out.field.outside = sdf.outside;
      return out;
    }
    case Pattern::kSplines: {
      // §6.1: samples within epsilon of the surface (tube centres half a thickness deeper),
      // ordered into chains by nearest neighbours and interpolated by Catmull-Rom splines.
      auto band = voxelsAtDepth(sdf, 0.5 * t, 0.5 * t + params->epsilon);
      if (band.empty()) band = voxelsAtDepth(sdf, 0.0, std::numeric_limits<double>::infinity());
      std::vector<std::vector<Vec3>> paths;
      if (!band.empty()) {
        constexpr int curves = 8;
        constexpr int kPoints = 10;
        for (int c = 0; c < curves; ++c) {
          std::vector<Vec3> pts;
          for (int s = 0; s < kPoints; ++s) pts.push_back(centreOf(sdf, band[rng.below(band.size())]));
          // Greedy nearest-neighbour chain from the sample lowest along the main axis.
          std::vector<Vec3> chain;
          size_t cur = 0;
          for (size_t s = 1; s < pts.size(); ++s)
            if (frame(pts[s])[0] < frame(pts[cur])[0]) cur = s;
          std::vector<char> used(pts.size(), 0);
          for (size_t step = 0; step < pts.size(); ++step) {
            used[cur] = 1;
            chain.push_back(pts[cur]);
            double best = 1e300;
            size_t next = cur;
            for (size_t s = 0; s < pts.size(); ++s)
              if (!used[s] && length(pts[s] - pts[cur]) < best) {
                best = length(pts[s] - pts[cur]);
                next = s;
              }
            if (next == cur) break;
            cur = next;
          }
          const auto dense = catmullRom(chain, 12);
          for (auto& run : insideRuns(dense, sdf, 0.25 * t)) paths.push_back(std::move(run));
        }
        params->count = static_cast<uint32_t>(curves);
      }
      emitPaths(paths, sdf, 0.5 * t, volume_only, &out);
      return out;
    }
    case Pattern::kSpirals: {
      // §6.1: base points along the main axis; at each, the largest radius whose circle stays
      // inside the segment (grown from r_init = one voxel while at least 90% of 24 circle samples are
      // inside); the radii are interpolated into a helix of pitch spacing[0].
      const double pitch = params->spacing[0];
      // Extents along the main axis from the voxels (the frame may differ from the PCA frame).
      double u_lo = 1e300, u_hi = -1e300;
      {
        const Box3i& b = sdf.box;
        for (int k = b.lo[2]; k < b.hi[2]; ++k)
          for (int j = b.lo[1]; j < b.hi[1]; ++j)
            for (int i = b.lo[0]; i < b.hi[0]; ++i)
              if (sdf.v[sdf.index(i, j, k)] < 0) {
                const double u0 = frame(sdf.centre(i, j, k))[0];
                u_lo = std::min(u_lo, u0);
                u_hi = std::max(u_hi, u0);
              }
      }
      std::vector<std::vector<Vec3>> paths(1);
      if (u_hi > u_lo) {
        const double base_step = std::max(h, pitch / 8);
        const double max_r = 2.0 * (u_hi - u_lo) + 1.0;
        std::vector<std::pair<double, double>> radii;  // (u0, r)
        for (double u0 = u_lo; u0 <= u_hi; u0 += base_step) {
          const Vec3 base = params->origin + params->axes[0] * u0;
          double r = h, best = 0;
          while (r < max_r) {
            int in = 0;
            for (int s = 0; s < 24; ++s) {
              const double phi = 2 * std::numbers::pi * s / 24;
              const Vec3 q = base + (params->axes[1] * std::cos(phi) + params->axes[2] * std::sin(phi)) * r;
              in += sdf.sample(q) < 0;
            }
            if (in < 22) break;  // under 90% inside
            best = r;
            r += h;
          }
          radii.push_back({u0, best});
        }
        const double turn_step = 2 * std::numbers::pi / 32;
        double theta = 0;
        for (size_t s = 0; s + 1 < radii.size(); ++s) {
          const double du = radii[s + 1].first - radii[s].first;
          const int sub = std::max(1, static_cast<int>(std::ceil(2 * std::numbers::pi * du / pitch / turn_step)));
          for (int q = 0; q < sub; ++q) {
            const double f = static_cast<double>(q) / sub;
            const double u0 = radii[s].first + du * f;
            const double r = (1 - f) * radii[s].second + f * radii[s + 1].second - 0.5 * t;
            theta = 2 * std::numbers::pi * (u0 - u_lo) / pitch;
            if (r < 0.5 * t) {
              if (!paths.back().empty()) paths.emplace_back();
              continue;
            }
            paths.back().push_back(params->origin + params->axes[0] * u0 +
                                   (params->axes[1] * std::cos(theta) + params->axes[2] * std::sin(theta)) * r);
          }
        }
        params->count = static_cast<uint32_t>(radii.size());
      }
      std::vector<std::vector<Vec3>> runs;
      for (const auto& p : paths)
        for (auto& run : insideRuns(p, sdf, 0.25 * t)) runs.push_back(std::move(run));
      emitPaths(runs, sdf, 0.5 * t, volume_only, &out);
      return out;
    }
  }
  // Counts of the clipping patterns: planes / tubes along their axes within the extents.
  if (params->count == 0) {
    const Box3i& b = sdf.box;
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
    for (int k = b.lo[2]; k < b.hi[2]; ++k)
      for (int j = b.lo[1]; j < b.hi[1]; ++j)
        for (int i = b.lo[0]; i < b.hi[0]; ++i)
          if (sdf.v[sdf.index(i, j, k)] < 0) {
            const auto u = frame(sdf.centre(i, j, k));
            for (int a = 0; a < 3; ++a) {
              lo[a] = std::min(lo[a], u[static_cast<size_t>(a)]);
              hi[a] = std::max(hi[a], u[static_cast<size_t>(a)]);
            }
          }
    auto n = [&](int a) {
      return hi[a] < lo[a] ? 0.0
                           : std::floor(hi[a] / sp[static_cast<size_t>(a)] + 0.5) -
                                 std::ceil(lo[a] / sp[static_cast<size_t>(a)] - 0.5) + 1;
    };
    double count = 0;
    switch (params->pattern) {
      case Pattern::kParallelPlanes:
      case Pattern::kRings: count = n(0); break;
      case Pattern::kCrossedPlanes: count = n(0) + n(1); break;
      case Pattern::kTubes: count = n(1) * n(2); break;
      default: break;
    }
    params->count = static_cast<uint32_t>(std::max(0.0, count));
  }
  return out;
}

uint32_t connectPieces(Field* field, double radius) {
  const Box3i& b = field->box;
  const int nx = b.size(0), ny = b.size(1), nz = b.size(2);
  const size_t total = b.count();
  std::vector<int32_t> label(total, -1);
  std::vector<uint32_t> sizes;
  std::vector<size_t> queue;
  const int64_t stride[3] = {1, nx, int64_t(nx) * ny};
  auto coords = [&](size_t idx, int* x, int* y, int* z) {
    *x = static_cast<int>(idx % static_cast<size_t>(nx));
    *y = static_cast<int>((idx / static_cast<size_t>(nx)) % static_cast<size_t>(ny));
    *z = static_cast<int>(idx / (static_cast<size_t>(nx) * static_cast<size_t>(ny)));
  };
  auto forNeighbours = [&](size_t idx, auto&& fn) {
    int x, y, z;
    coords(idx, &x, &y, &z);
    const int c[3] = {x, y, z};
    const int n[3] = {nx, ny, nz};
    for (int a = 0; a < 3; ++a) {
      if (c[a] > 0) fn(idx - static_cast<size_t>(stride[a]));
      if (c[a] + 1 < n[a]) fn(idx + static_cast<size_t>(stride[a]));
    }
  };
  // Enclosed cavities (empty voxels the outside cannot reach through 6-connected empty voxels)
  // become solid: a trapped void would be a second surface of the printed piece (D-fill-6).
  {
    std::vector<char> outside(total, 0);
    std::deque<size_t> flood;
    for (size_t s = 0; s < total; ++s) {
      int x, y, z;
      coords(s, &x, &y, &z);
      const bool border = x == 0 || y == 0 || z == 0 || x + 1 == nx || y + 1 == ny || z + 1 == nz;
      if (border && !(field->v[s] < 0)) {
        outside[s] = 1;
        flood.push_back(s);
      }
    }
    while (!flood.empty()) {
      const size_t cur = flood.front();
      flood.pop_front();
      forNeighbours(cur, [&](size_t nb) {
        if (!outside[nb] && !(field->v[nb] < 0)) {
          outside[nb] = 1;
          flood.push_back(nb);
        }
      });
    }
    for (size_t s = 0; s < total; ++s)
      if (!outside[s] && !(field->v[s] < 0)) field->v[s] = -0.5f * static_cast<float>(field->h);
  }
  for (size_t s = 0; s < total; ++s) {
    if (label[s] >= 0 || !(field->v[s] < 0)) continue;
    const int32_t id = static_cast<int32_t>(sizes.size());
    sizes.push_back(0);
    queue.assign(1, s);
    label[s] = id;
    for (size_t q = 0; q < queue.size(); ++q) {
      ++sizes.back();
      forNeighbours(queue[q], [&](size_t nb) {
        if (label[nb] < 0 && field->v[nb] < 0) {
          label[nb] = id;
          queue.push_back(nb);
        }
      });
    }
  }
  if (sizes.size() <= 1) return 0;
  const int32_t main = static_cast<int32_t>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
  // One breadth-first search from the largest piece; the first voxel reached of every other piece
  // is joined back along the search tree (paths may pass through other pieces, which are then
  // joined too, so one search connects everything).
  std::vector<int64_t> from(total, -2);  // -2 unvisited, -1 source
  std::deque<size_t> bfs;
  for (size_t s = 0; s < total; ++s)
    if (label[s] == main) {
      from[s] = -1;
      bfs.push_back(s);
    }
  std::vector<char> joined(sizes.size(), 0);
  joined[static_cast<size_t>(main)] = 1;
  std::vector<size_t> path_voxels;
  uint32_t connectors = 0;
  while (!bfs.empty()) {
    const size_t cur = bfs.front();
    bfs.pop_front();
    const int32_t l = label[cur];
    if (l >= 0 && !joined[static_cast<size_t>(l)]) {
      joined[static_cast<size_t>(l)] = 1;
      ++connectors;
      for (int64_t p = from[cur]; p >= 0; p = from[static_cast<size_t>(p)]) {
        if (label[static_cast<size_t>(p)] == main) break;
        if (field->v[static_cast<size_t>(p)] >= 0) path_voxels.push_back(static_cast<size_t>(p));
      }
    }
    forNeighbours(cur, [&](size_t nb) {
      if (from[nb] == -2) {
        from[nb] = static_cast<int64_t>(cur);
        bfs.push_back(nb);
      }
    });
  }
  std::sort(path_voxels.begin(), path_voxels.end());
  path_voxels.erase(std::unique(path_voxels.begin(), path_voxels.end()), path_voxels.end());
  const double r = std::max(radius, field->h);
  for (size_t p : path_voxels) {
    int x, y, z;
    coords(p, &x, &y, &z);
    const Vec3 c = field->centre(x + b.lo[0], y + b.lo[1], z + b.lo[2]);
    stampCapsule(field, c, c, r);
  }
  return connectors;
}

uint32_t countPieces(const std::vector<std::array<uint32_t, 3>>& triangles, size_t vertex_count) {
  std::vector<uint32_t> parent(vertex_count);
  for (size_t i = 0; i < vertex_count; ++i) parent[i] = static_cast<uint32_t>(i);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::vector<char> used(vertex_count, 0);
  for (const auto& t : triangles) {
    for (uint32_t c : t) used[c] = 1;
    const uint32_t a = find(t[0]);
    parent[find(t[1])] = a;
    parent[find(t[2])] = a;
  }
  uint32_t pieces = 0;
  for (size_t i = 0; i < vertex_count; ++i)
    if (used[i] && find(static_cast<uint32_t>(i)) == i) ++pieces;
  return pieces;
}

}  // namespace bwthumb::engine::fill::detail
