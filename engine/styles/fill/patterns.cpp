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

// Parallel-transport frames along a polyline (Hanson and Ma): the normal is carried from sample to
// sample by the minimal rotation taking one tangent to the next, so a sweep does not twist.
struct Frames {
  std::vector<Vec3> tangent, normal, binormal;
};
Frames transportFrames(const std::vector<Vec3>& path) {
  Frames f;
  const size_t n = path.size();
  f.tangent.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const Vec3 d = path[std::min(n - 1, i + 1)] - path[i == 0 ? 0 : i - 1];
    f.tangent[i] = normalize(d);
  }
  for (size_t i = 0; i < n; ++i)
    if (length(f.tangent[i]) == 0) f.tangent[i] = i > 0 ? f.tangent[i - 1] : Vec3{0, 0, 1};
  if (n == 0) return f;
  Vec3 normal = std::abs(f.tangent[0].x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  normal = normalize(normal - f.tangent[0] * dot(normal, f.tangent[0]));
  for (size_t i = 0; i < n; ++i) {
    if (i > 0) {
      const Vec3 axis = cross(f.tangent[i - 1], f.tangent[i]);
      const double s = length(axis), c = dot(f.tangent[i - 1], f.tangent[i]);
      if (s > 1e-12) {
        const Vec3 k = axis / s;
        const double angle = std::atan2(s, c);
        // Rodrigues' rotation of the normal about k.
        normal = normal * std::cos(angle) + cross(k, normal) * std::sin(angle) +
                 k * (dot(k, normal) * (1 - std::cos(angle)));
      }
      normal = normalize(normal - f.tangent[i] * dot(normal, f.tangent[i]));
    }
    f.normal.push_back(normal);
    f.binormal.push_back(cross(f.tangent[i], normal));
  }
  return f;
}

// §6.1: a generalized cylinder around the polyline with parallel-transport frames. Closed
// (capped), outward winding, appended to `mesh`.
void sweepTube(const std::vector<Vec3>& path, double radius, int sides, RawMesh* mesh) {
  if (path.size() < 2) return;
  const size_t n = path.size();
  const Frames f = transportFrames(path);
  const uint32_t base = static_cast<uint32_t>(mesh->vertices.size());
  for (size_t i = 0; i < n; ++i)
    for (int s = 0; s < sides; ++s) {
      const double phi = 2 * std::numbers::pi * s / sides;
      mesh->vertices.push_back(
          Vec3f::from(path[i] + (f.normal[i] * std::cos(phi) + f.binormal[i] * std::sin(phi)) * radius));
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

// The polyline resampled at arc-length steps of `ds` (ends kept).
std::vector<Vec3> resample(const std::vector<Vec3>& path, double ds) {
  std::vector<Vec3> out;
  if (path.size() < 2 || !(ds > 0)) return path;
  out.push_back(path.front());
  double carry = 0;  // arc length since the last output sample
  for (size_t i = 0; i + 1 < path.size(); ++i) {
    const Vec3 a = path[i], d = path[i + 1] - a;
    const double len = length(d);
    double t = ds - carry;
    while (t <= len) {
      out.push_back(a + d * (t / len));
      t += ds;
    }
    carry = len - (t - ds);
  }
  if (length(out.back() - path.back()) > 0.25 * ds) out.push_back(path.back());
  return out;
}

// Largest radius (from h, in steps of h, at most max_r) of a circle about `centre` in the plane of
// (n, b) with at least 22 of its 24 samples inside the segment (§6.1: the enclosed radius whose
// outside ratio stays under 10%). 0 when even r = h fails.
double enclosedRadius(const Field& sdf, const Vec3& centre, const Vec3& n, const Vec3& b, double max_r) {
  const double h = sdf.h;
  double r = h, best = 0;
  while (r < max_r) {
    int in = 0;
    for (int s = 0; s < 24; ++s) {
      const double phi = 2 * std::numbers::pi * s / 24;
      in += sdf.sample(centre + (n * std::cos(phi) + b * std::sin(phi)) * r) < 0;
    }
    if (in < 22) break;
    best = r;
    r += h;
  }
  return best;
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

std::vector<std::vector<Vec3>> centrelines(const Field& sdf, int step) {
  const Box3i& b = sdf.box;
  const int nx = b.size(0), ny = b.size(1), nz = b.size(2);
  const size_t total = b.count();
  std::vector<std::vector<Vec3>> out;
  if (step < 1) return out;
  std::vector<int32_t> reached(total, -1), hops(total, -1);
  std::vector<size_t> queue;
  // 26-connected breadth-first search over the interior, hop counts into `d`; returns the last
  // voxel reached (one of the farthest).
  auto bfs = [&](size_t start, std::vector<int32_t>& d) {
    queue.assign(1, start);
    d[start] = 0;
    for (size_t q = 0; q < queue.size(); ++q) {
      const size_t cur = queue[q];
      const int x = static_cast<int>(cur % static_cast<size_t>(nx));
      const int y = static_cast<int>((cur / static_cast<size_t>(nx)) % static_cast<size_t>(ny));
      const int z = static_cast<int>(cur / (static_cast<size_t>(nx) * static_cast<size_t>(ny)));
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int X = x + dx, Y = y + dy, Z = z + dz;
            if ((dx | dy | dz) == 0 || X < 0 || Y < 0 || Z < 0 || X >= nx || Y >= ny || Z >= nz)
              continue;
            const size_t nb = (static_cast<size_t>(Z) * static_cast<size_t>(ny) + static_cast<size_t>(Y)) *
                                  static_cast<size_t>(nx) +
                              static_cast<size_t>(X);
            if (d[nb] >= 0 || !(sdf.v[nb] < 0)) continue;
            d[nb] = d[cur] + 1;
            queue.push_back(nb);
          }
    }
    return queue.back();
  };
  for (size_t first = 0; first < total; ++first) {
    if (!(sdf.v[first] < 0) || reached[first] >= 0) continue;
    // One connected piece of the interior: from its first voxel to the farthest (one end), then
    // hop distances from that end.
    bfs(bfs(first, reached), hops);
    const size_t bins = static_cast<size_t>(hops[queue.back()] / step) + 1;
    std::vector<Vec3> sum(bins, Vec3{0, 0, 0});
    std::vector<uint64_t> count(bins, 0);
    for (size_t idx : queue) {
      const size_t bin = static_cast<size_t>(hops[idx] / step);
      const int x = static_cast<int>(idx % static_cast<size_t>(nx)) + b.lo[0];
      const int y = static_cast<int>((idx / static_cast<size_t>(nx)) % static_cast<size_t>(ny)) + b.lo[1];
      const int z = static_cast<int>(idx / (static_cast<size_t>(nx) * static_cast<size_t>(ny))) + b.lo[2];
      sum[bin] += sdf.centre(x, y, z);
      ++count[bin];
    }
    std::vector<Vec3> line;
    for (size_t i = 0; i < bins; ++i)
      if (count[i] > 0) line.push_back(sum[i] / static_cast<double>(count[i]));
    out.push_back(std::move(line));
  }
  return out;
}

void thinEvidence(const SegmentVolume& volume, double area, Evidence* e) {
  const double h = volume.sdf.h;
  if (!(area > 0) || volume.inside == 0) return;
  const double v = static_cast<double>(volume.inside) * h * h * h;
  e->tube_radius = 2.0 * v / area;  // a tube of radius R: V = pi R^2 L, A = 2 pi R L
  // Slabs along the main axis are extent / 8 apart (D-fill-5): a part whose diameter is under
  // 1.5 times that, or under 6 voxels (a ring's wall 1.5 t on each side leaves no hole), is cut into
  // separate discs. Only such parts pay for the centreline.
  const double main_spacing = std::max(e->extent_hi[0] - e->extent_lo[0], h) / 8.0;
  const double diameter = 2.0 * e->tube_radius;
  if (!(diameter < std::max(1.5 * main_spacing, 6.0 * h))) return;
  const int step = std::max(2, static_cast<int>(std::lround(e->tube_radius / h)));
  double len = 0;
  size_t points = 0;
  for (const auto& line : centrelines(volume.sdf, step)) {
    len += step * h;  // the end bins' centroids lie half a bin inside the ends
    for (size_t i = 0; i + 1 < line.size(); ++i) len += length(line[i + 1] - line[i]);
    points += line.size();
  }
  if (points < 3) return;
  e->centreline_length = len;
  // Tube-like: the volume is explained by a tube of radius 2V/A along the centreline (a plate of
  // thickness T has 2V/A = T but sqrt(V / (pi L)) >> T).
  const double r_from_length = std::sqrt(v / (std::numbers::pi * len));
  e->thin = r_from_length <= 1.3 * e->tube_radius;
}

void forEachSlabPiece(const SegmentVolume& volume, PatternParams* params,
                      const std::function<void(const Field&, uint32_t, uint32_t)>& fn) {
  const Field& sdf = volume.sdf;
  const double h = sdf.h, t = params->thickness;
  const FrameCoords frame{params->origin, params->axes};
  const auto& sp = params->spacing;
  const bool crossed = params->pattern == Pattern::kCrossedPlanes;
  const int families = crossed ? 2 : 1;
  const float near = static_cast<float>(3.0 * h);  // meshField's clamp: farther is background
  struct Piece {
    int family = 0;  // 0, 1: slab families; 2: the spine
    int64_t k = 0;
    Box3i box;
    bool inside = false;
  };
  std::vector<Piece> pieces;
  size_t last = 0;  // consecutive voxels mostly hit the same piece
  auto pieceFor = [&](int family, int64_t k) -> Piece& {
    if (last < pieces.size() && pieces[last].family == family && pieces[last].k == k)
      return pieces[last];
    for (size_t n = 0; n < pieces.size(); ++n)
      if (pieces[n].family == family && pieces[n].k == k) {
        last = n;
        return pieces[n];
      }
    last = pieces.size();
    Piece p;
    p.family = family;
    p.k = k;
    p.box.lo = {INT32_MAX, INT32_MAX, INT32_MAX};
    p.box.hi = {INT32_MIN, INT32_MIN, INT32_MIN};
    pieces.push_back(p);
    return pieces.back();
  };
  auto grow = [](Box3i* b, int i, int j, int k) {
    const int c[3] = {i, j, k};
    for (int a = 0; a < 3; ++a) {
      b->lo[static_cast<size_t>(a)] = std::min(b->lo[static_cast<size_t>(a)], c[a] - 1);
      b->hi[static_cast<size_t>(a)] = std::max(b->hi[static_cast<size_t>(a)], c[a] + 2);
    }
  };
  auto spine = [&](const std::array<double, 3>& u) { return std::hypot(u[1], u[2]) - 0.75 * t; };
  // One pass: the box of voxels within `near` of each piece (and of the segment).
  const Box3i& b = sdf.box;
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i) {
        const float s = sdf.v[sdf.index(i, j, k)];
        if (!(s < near)) continue;
        const auto u = frame(sdf.centre(i, j, k));
        for (int f = 0; f < families; ++f) {
          const double uf = u[static_cast<size_t>(f)], spf = sp[static_cast<size_t>(f)];
          const auto slab_k = static_cast<int64_t>(std::floor(uf / spf));
          // The nearest slab centre ((k + 1/2) spacing) is slab_k's; a voxel near two slabs
          // (spacing < 6 voxels + t) also belongs to the neighbour's box.
          for (int64_t kk = slab_k - 1; kk <= slab_k + 1; ++kk) {
            const double d = std::abs(uf - spf * (static_cast<double>(kk) + 0.5)) - 0.5 * t;
            if (d < 3.0 * h) {
              Piece& p = pieceFor(f, kk);
              grow(&p.box, i, j, k);
              p.inside = p.inside || (s < 0 && d < 0);
            }
          }
        }
        if (!crossed && spine(u) < 3.0 * h) {
          Piece& p = pieceFor(2, 0);
          grow(&p.box, i, j, k);
          p.inside = p.inside || (s < 0 && spine(u) < 0);
        }
      }
  std::erase_if(pieces, [](const Piece& p) { return !p.inside; });
  std::sort(pieces.begin(), pieces.end(), [](const Piece& a, const Piece& c) {
    return a.family != c.family ? a.family < c.family : a.k < c.k;
  });
  params->count = 0;
  for (const auto& p : pieces) params->count += p.family < 2;
  Field field;
  for (size_t n = 0; n < pieces.size(); ++n) {
    const Piece& p = pieces[n];
    Box3i box;
    for (int a = 0; a < 3; ++a) {
      box.lo[static_cast<size_t>(a)] = std::max(b.lo[static_cast<size_t>(a)], p.box.lo[static_cast<size_t>(a)]);
      box.hi[static_cast<size_t>(a)] = std::min(b.hi[static_cast<size_t>(a)], p.box.hi[static_cast<size_t>(a)]);
    }
    field.reset(box, h, sdf.outside);
    for (int k = box.lo[2]; k < box.hi[2]; ++k)
      for (int j = box.lo[1]; j < box.hi[1]; ++j)
        for (int i = box.lo[0]; i < box.hi[0]; ++i) {
          const float s = sdf.v[sdf.index(i, j, k)];
          float& v = field.v[field.index(i, j, k)];
          if (!(s < near)) {
            v = s;
            continue;
          }
          const auto u = frame(sdf.centre(i, j, k));
          const double d = p.family == 2
                               ? spine(u)
                               : std::abs(u[static_cast<size_t>(p.family)] -
                                          sp[static_cast<size_t>(p.family)] * (static_cast<double>(p.k) + 0.5)) -
                                     0.5 * t;
          v = std::max(s, static_cast<float>(d));
        }
    fn(field, static_cast<uint32_t>(n), static_cast<uint32_t>(pieces.size()));
  }
}

std::vector<uint32_t> pieceLabels(const PatternParams& params, const std::vector<Vec3>& seeds,
                                  const RawMesh& mesh, uint32_t max_pieces) {
  const Pattern p = params.pattern;
  // Parallel and crossed planes are meshed piece by piece instead (forEachSlabPiece).
  if (p != Pattern::kRings && p != Pattern::kTubes && p != Pattern::kVoronoi) return {};
  const FrameCoords frame{params.origin, params.axes};
  const auto& sp = params.spacing;
  auto slabIndex = [](double u, double spacing) { return static_cast<int64_t>(std::floor(u / spacing)); };
  auto key = [&](const Vec3& c) -> uint64_t {
    const auto u = frame(c);
    switch (p) {
      case Pattern::kRings: return static_cast<uint64_t>(slabIndex(u[0], sp[0]) + (int64_t{1} << 40));
      case Pattern::kTubes: {
        const double s = sp[1];
        return (static_cast<uint64_t>(std::llround(u[1] / s) + (int64_t{1} << 20)) << 24) +
               static_cast<uint64_t>(std::llround(u[2] / s) + (int64_t{1} << 20));
      }
      case Pattern::kVoronoi: {
        size_t a = 0, b = 0;
        double d1 = 1e300, d2 = 1e300;
        for (size_t i = 0; i < seeds.size(); ++i) {
          const double d = dot(c - seeds[i], c - seeds[i]);
          if (d < d1) {
            d2 = d1;
            b = a;
            d1 = d;
            a = i;
          } else if (d < d2) {
            d2 = d;
            b = i;
          }
        }
        return (uint64_t(std::min(a, b)) << 32) | uint64_t(std::max(a, b));
      }
      default: return 0;
    }
  };
  std::vector<uint32_t> out;
  out.reserve(mesh.triangles.size());
  std::vector<std::pair<uint64_t, uint32_t>> ids;  // key -> piece, small (slabs, walls)
  for (const auto& tri : mesh.triangles) {
    const Vec3 c = (mesh.vertices[tri[0]].toDouble() + mesh.vertices[tri[1]].toDouble() +
                    mesh.vertices[tri[2]].toDouble()) /
                   3.0;
    const uint64_t k = key(c);
    uint32_t id = UINT32_MAX;
    for (const auto& [kk, v] : ids)
      if (kk == k) {
        id = v;
        break;
      }
    if (id == UINT32_MAX) {
      id = static_cast<uint32_t>(ids.size()) % std::max<uint32_t>(1, max_pieces);
      ids.push_back({k, id});
    }
    out.push_back(id);
  }
  return out;
}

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
  // D-fill-14: on a thin tube, splines and spirals follow its centreline; a spiral's pitch is two
  // diameters (a coil), at least 3 thicknesses, at most the main spacing.
  if (e.thin && (pattern == Pattern::kSplines || pattern == Pattern::kSpirals)) {
    p.along_centreline = true;
    p.tube_radius = e.tube_radius;
    if (options.spacing <= 0)
      p.spacing[0] = std::clamp(4.0 * e.tube_radius, 3.0 * p.thickness,
                                std::max(3.0 * p.thickness, p.spacing[0]));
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
      out.seeds = seeds;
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
      if (params->along_centreline) {
        // D-fill-14: one spline through the centroids of the centreline, a wire of half the part's
        // radius (at least half a thickness).
        std::vector<std::vector<Vec3>> paths;
        for (const auto& line : centrelines(sdf, std::max(2, static_cast<int>(std::lround(params->tube_radius / h)))))
          if (line.size() >= 2)
            for (auto& run : insideRuns(resample(catmullRom(line, 8), h), sdf, 0.25 * t))
              paths.push_back(std::move(run));
        params->count = static_cast<uint32_t>(paths.size());
        emitPaths(paths, sdf, std::max(0.5 * t, 0.5 * params->tube_radius), volume_only, &out);
        return out;
      }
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
      if (params->along_centreline) {
        // D-fill-14: the helix of §6.1 about the curved centreline (parallel-transport frames), at
        // the largest enclosed radius per base point minus half a thickness, never below zero (the
        // coil degenerates into the centreline rather than breaking).
        std::vector<std::vector<Vec3>> paths;
        const double pitch = params->spacing[0];
        double turns = 0;
        for (const auto& line : centrelines(sdf, std::max(2, static_cast<int>(std::lround(params->tube_radius / h))))) {
          if (line.size() < 2) continue;
          const auto axis = resample(catmullRom(line, 8), pitch / 32);
          const Frames f = transportFrames(axis);
          double arc = 0;
          paths.emplace_back();
          for (size_t i = 0; i < axis.size(); ++i) {
            if (i > 0) arc += length(axis[i] - axis[i - 1]);
            const double r = enclosedRadius(sdf, axis[i], f.normal[i], f.binormal[i],
                                            4.0 * params->tube_radius + 2.0 * h);
            const double radius = std::max(0.0, r - 0.5 * t);
            const double theta = 2 * std::numbers::pi * arc / pitch;
            paths.back().push_back(axis[i] + (f.normal[i] * std::cos(theta) + f.binormal[i] * std::sin(theta)) * radius);
          }
          turns += arc / pitch;
        }
        params->count = static_cast<uint32_t>(std::ceil(turns));
        std::vector<std::vector<Vec3>> runs;
        for (const auto& p : paths)
          for (auto& run : insideRuns(p, sdf, 0.25 * t)) runs.push_back(std::move(run));
        emitPaths(runs, sdf, 0.5 * t, volume_only, &out);
        return out;
      }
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
          const double best = enclosedRadius(sdf, base, params->axes[1], params->axes[2], max_r);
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
