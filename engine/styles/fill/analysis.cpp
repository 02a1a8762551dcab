// SPDX-License-Identifier: GPL-3.0-or-later
// Shape analysis of one segment (§5.1) and the pattern ranking (§5.3): the inside vote that signs
// the distance field (D-fill-1), PCA of the interior voxel centres (Eigen), surface samples for
// RANSAC, the shape class and the scores (D-fill-3).
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <optional>
#include <cmath>
#include <cstdio>
#include <random>

#include "styles/fill/fill_internal.h"

namespace bwthumb::engine::fill::detail {

float Field::sample(const Vec3& p) const {
  const double fx = p.x / h, fy = p.y / h, fz = p.z / h;
  const int i = static_cast<int>(std::floor(fx)), j = static_cast<int>(std::floor(fy)),
            k = static_cast<int>(std::floor(fz));
  const double tx = fx - i, ty = fy - j, tz = fz - k;
  double r = 0;
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const double w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty) * (dz ? tz : 1 - tz);
        if (w > 0) r += w * at(i + dx, j + dy, k + dz);
      }
  return static_cast<float>(r);
}

namespace {

struct Hit {
  uint32_t column;
  float t;
  int8_t normal_sign;  // sign of the triangle normal's component along the ray axis
  bool operator<(const Hit& o) const { return column != o.column ? column < o.column : t < o.t; }
};

}  // namespace

// D-fill-1: rays along +x, -x, +y, -y, +z, -z through every voxel centre; each ray votes inside
// when the signed count of surfaces it crossed (entering +1, leaving -1, by the triangle's winding)
// is positive; the voxel is inside with at least 4 of 6 votes. Closed, consistently wound meshes
// get the exact inside; a hole spoils only the rays that pass through it (at most 2 of 6 for a
// voxel behind one hole), nested and overlapping shells are united. Column centres are offset by a
// tiny fixed fraction of a voxel so that axis-aligned edges never pass exactly through them.
std::vector<uint8_t> insideVote(const SegmentGeometry& geometry, const Box3i& box, double h) {
  std::vector<uint8_t> votes(box.count(), 0);
  const double jitter[2] = {1.2345e-4 * h, 0.7654e-4 * h};
  std::vector<Hit> hits;
  for (int a = 0; a < 3; ++a) {
    const int u = (a + 1) % 3, w = (a + 2) % 3;
    const int nu = box.size(u);
    hits.clear();
    for (const auto& tri : geometry.triangles) {
      const Vec3 p0 = geometry.vertices[tri[0]].toDouble(), p1 = geometry.vertices[tri[1]].toDouble(),
                 p2 = geometry.vertices[tri[2]].toDouble();
      const double n_a = cross(p1 - p0, p2 - p0)[a];
      if (n_a == 0 || !std::isfinite(n_a)) continue;
      const double lo_u = std::min({p0[u], p1[u], p2[u]}), hi_u = std::max({p0[u], p1[u], p2[u]});
      const double lo_w = std::min({p0[w], p1[w], p2[w]}), hi_w = std::max({p0[w], p1[w], p2[w]});
      const int iu0 = std::max(box.lo[u], static_cast<int>(std::ceil((lo_u - jitter[0]) / h)));
      const int iu1 = std::min(box.hi[u] - 1, static_cast<int>(std::floor((hi_u - jitter[0]) / h)));
      const int iw0 = std::max(box.lo[w], static_cast<int>(std::ceil((lo_w - jitter[1]) / h)));
      const int iw1 = std::min(box.hi[w] - 1, static_cast<int>(std::floor((hi_w - jitter[1]) / h)));
      for (int iw = iw0; iw <= iw1; ++iw)
        for (int iu = iu0; iu <= iu1; ++iu) {
          const double cu = iu * h + jitter[0], cw = iw * h + jitter[1];
          // Edge functions in the (u, w) plane; their sum is the projected doubled area n_a.
          auto edge = [&](const Vec3& s, const Vec3& e) {
            return (e[u] - s[u]) * (cw - s[w]) - (e[w] - s[w]) * (cu - s[u]);
          };
          const double e0 = edge(p1, p2), e1 = edge(p2, p0), e2 = edge(p0, p1);
          const bool in = (e0 > 0 && e1 > 0 && e2 > 0) || (e0 < 0 && e1 < 0 && e2 < 0);
          if (!in) continue;
          const double sum = e0 + e1 + e2;
          const double t = (e0 * p0[a] + e1 * p1[a] + e2 * p2[a]) / sum;
          const uint32_t column = static_cast<uint32_t>((iw - box.lo[w]) * nu + (iu - box.lo[u]));
          hits.push_back({column, static_cast<float>(t), static_cast<int8_t>(n_a > 0 ? 1 : -1)});
        }
    }
    std::sort(hits.begin(), hits.end());
    const int na = box.size(a);
    std::vector<int> forward(static_cast<size_t>(na)), backward(static_cast<size_t>(na));
    size_t begin = 0;
    while (begin < hits.size()) {
      size_t end = begin;
      while (end < hits.size() && hits[end].column == hits[begin].column) ++end;
      const uint32_t column = hits[begin].column;
      const int iu = box.lo[u] + static_cast<int>(column % static_cast<uint32_t>(nu));
      const int iw = box.lo[w] + static_cast<int>(column / static_cast<uint32_t>(nu));
      // Forward (+a): entering where the normal points against the ray (sign -1).
      size_t hidx = begin;
      int wind = 0;
      for (int ia = 0; ia < na; ++ia) {
        const double c = (box.lo[a] + ia) * h;
        while (hidx < end && hits[hidx].t < c) wind += hits[hidx++].normal_sign < 0 ? 1 : -1;
        forward[static_cast<size_t>(ia)] = wind;
      }
      // Backward (-a): entering where the normal points along +a.
      hidx = end;
      wind = 0;
      for (int ia = na - 1; ia >= 0; --ia) {
        const double c = (box.lo[a] + ia) * h;
        while (hidx > begin && hits[hidx - 1].t > c) wind += hits[--hidx].normal_sign > 0 ? 1 : -1;
        backward[static_cast<size_t>(ia)] = wind;
      }
      for (int ia = 0; ia < na; ++ia) {
        const int votes_here = (forward[static_cast<size_t>(ia)] > 0) + (backward[static_cast<size_t>(ia)] > 0);
        if (votes_here == 0) continue;
        std::array<int, 3> idx{};
        idx[a] = box.lo[a] + ia;
        idx[u] = iu;
        idx[w] = iw;
        const size_t vi = (size_t(idx[2] - box.lo[2]) * size_t(box.size(1)) + size_t(idx[1] - box.lo[1])) *
                              size_t(box.size(0)) + size_t(idx[0] - box.lo[0]);
        votes[vi] = static_cast<uint8_t>(votes[vi] + votes_here);
      }
      begin = end;
    }
  }
  for (auto& v : votes) v = v >= 4 ? 1 : 0;
  return votes;
}

namespace {

// D-fill-13: where two or three eigenvalues are (nearly) equal, the eigenvectors of that
// eigenspace are arbitrary (a cube's came out along its diagonals, so its crossed planes ran
// corner to corner and the thumbnail was a diagonal lattice). The axes of a degenerate eigenspace
// are then taken from the normals of the RANSAC planes with the most coverage that lie in it, so
// a box's planes follow its faces. The well-defined axis (if any) and the eigenvalues stay.
constexpr double kDegenerateRatio = 0.9;    // eigenvalue ratio above which two axes are "equal"
constexpr double kMinPlaneCoverage = 0.05;  // planes with less of the surface do not steer axes
constexpr double kPerpendicular = 0.2;      // |cos| below which a normal lies in the eigenspace

// Sign convention of every axis: the component of largest magnitude is positive (deterministic).
Vec3 positiveLargest(Vec3 a) {
  int big = 0;
  for (int c = 1; c < 3; ++c)
    if (std::abs(a[c]) > std::abs(a[big]) + 1e-12) big = c;
  return a[big] < 0 ? -a : a;
}

// The normal of the highest-coverage plane perpendicular (within kPerpendicular) to every vector
// of `fixed`, projected off them and normalised; nullopt when there is none.
std::optional<Vec3> bestPlaneNormal(const std::vector<DetectedPrimitive>& primitives,
                                    const std::vector<Vec3>& fixed) {
  const DetectedPrimitive* best = nullptr;
  for (const auto& p : primitives) {
    if (p.type != Primitive::kPlane || p.coverage < kMinPlaneCoverage) continue;
    bool in_space = true;
    for (const Vec3& f : fixed) in_space = in_space && std::abs(dot(p.axis, f)) < kPerpendicular;
    if (in_space && (best == nullptr || p.coverage > best->coverage)) best = &p;
  }
  if (best == nullptr) return std::nullopt;
  Vec3 n = best->axis;
  for (const Vec3& f : fixed) n = n - f * dot(n, f);
  if (length(n) < 1e-9) return std::nullopt;
  return positiveLargest(normalize(n));
}

void alignDegenerateAxes(const std::vector<DetectedPrimitive>& primitives, double ratio21,
                         double ratio32, std::array<Vec3, 3>* axes) {
  auto& a = *axes;
  if (ratio21 > kDegenerateRatio && ratio32 > kDegenerateRatio) {  // all three equal
    auto n0 = bestPlaneNormal(primitives, {});
    if (!n0) return;
    auto n1 = bestPlaneNormal(primitives, {*n0});
    if (!n1) return;
    a = {*n0, *n1, normalize(cross(*n0, *n1))};
  } else if (ratio21 > kDegenerateRatio) {  // the two largest equal: axes[2] is defined
    auto n0 = bestPlaneNormal(primitives, {a[2]});
    if (!n0) return;
    a[0] = *n0;
    a[1] = normalize(cross(a[2], a[0]));
  } else if (ratio32 > kDegenerateRatio) {  // the two smallest equal: axes[0] is defined
    auto n1 = bestPlaneNormal(primitives, {a[0]});
    if (!n1) return;
    a[1] = *n1;
    a[2] = normalize(cross(a[0], a[1]));
  }
}

}  // namespace

void pcaOfVolume(const SegmentVolume& volume, Evidence* evidence) {
  const Field& f = volume.sdf;
  const Box3i& b = f.box;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  uint64_t n = 0;
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i)
        if (f.v[f.index(i, j, k)] < 0) {
          mean += Eigen::Vector3d(i, j, k);
          ++n;
        }
  evidence->interior_voxels = n;
  evidence->thickened = volume.thickened;
  if (n == 0) {
    evidence->centroid = f.centre((b.lo[0] + b.hi[0]) / 2, (b.lo[1] + b.hi[1]) / 2,
                                  (b.lo[2] + b.hi[2]) / 2);
    evidence->ratio21 = evidence->ratio32 = evidence->ratio31 = 1;
    return;
  }
  mean /= static_cast<double>(n);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i)
        if (f.v[f.index(i, j, k)] < 0) {
          const Eigen::Vector3d d = Eigen::Vector3d(i, j, k) - mean;
          cov += d * d.transpose();
        }
  cov /= static_cast<double>(n);
  cov *= f.h * f.h;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
  // Eigen sorts ascending; we report descending.
  std::array<Vec3, 3> axes;
  for (int r = 0; r < 3; ++r) {
    const Eigen::Vector3d e = solver.eigenvectors().col(2 - r);
    axes[static_cast<size_t>(r)] = normalize(positiveLargest(Vec3{e.x(), e.y(), e.z()}));
    evidence->eigenvalues[static_cast<size_t>(r)] = std::max(0.0, solver.eigenvalues()(2 - r));
  }
  axes[2] = normalize(cross(axes[0], axes[1]));  // right-handed
  evidence->centroid = Vec3{mean.x(), mean.y(), mean.z()} * f.h;
  const auto& l = evidence->eigenvalues;
  evidence->ratio21 = l[0] > 0 ? l[1] / l[0] : 1;
  evidence->ratio32 = l[1] > 0 ? l[2] / l[1] : 1;
  evidence->ratio31 = l[0] > 0 ? l[2] / l[0] : 1;
  alignDegenerateAxes(evidence->primitives, evidence->ratio21, evidence->ratio32, &axes);
  evidence->axes = axes;
  std::array<double, 3> lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i)
        if (f.v[f.index(i, j, k)] < 0) {
          const Vec3 d = f.centre(i, j, k) - evidence->centroid;
          for (size_t a = 0; a < 3; ++a) {
            const double u = dot(d, axes[a]);
            lo[a] = std::min(lo[a], u);
            hi[a] = std::max(hi[a], u);
          }
        }
  evidence->extent_lo = lo;
  evidence->extent_hi = hi;
}

void sampleSurface(const SegmentGeometry& geometry, uint32_t count, uint64_t seed,
                   std::vector<Vec3>* points, std::vector<Vec3>* normals) {
  points->clear();
  normals->clear();
  std::vector<double> cumulative;
  cumulative.reserve(geometry.triangles.size());
  double total = 0;
  for (const auto& t : geometry.triangles) {
    const Vec3 a = geometry.vertices[t[0]].toDouble(), b = geometry.vertices[t[1]].toDouble(),
               c = geometry.vertices[t[2]].toDouble();
    const double area = 0.5 * length(cross(b - a, c - a));
    total += std::isfinite(area) ? area : 0.0;
    cumulative.push_back(total);
  }
  if (!(total > 0) || count == 0) return;
  std::mt19937_64 rng(seed);
  // Integer arithmetic on the generator's output: identical across standard libraries.
  auto uniform = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  points->reserve(count);
  normals->reserve(count);
  for (uint32_t s = 0; s < count; ++s) {
    const double x = uniform() * total;
    const size_t ti = std::min(cumulative.size() - 1, static_cast<size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), x) - cumulative.begin()));
    const auto& t = geometry.triangles[ti];
    const Vec3 a = geometry.vertices[t[0]].toDouble(), b = geometry.vertices[t[1]].toDouble(),
               c = geometry.vertices[t[2]].toDouble();
    double r1 = uniform(), r2 = uniform();
    if (r1 + r2 > 1) {
      r1 = 1 - r1;
      r2 = 1 - r2;
    }
    points->push_back(a + (b - a) * r1 + (c - a) * r2);
    normals->push_back(normalize(cross(b - a, c - a)));
  }
}

// D-fill-3: the shape class from the summed RANSAC coverage per primitive type.
void classify(Evidence* e) {
  e->coverage = {0, 0, 0, 0};
  for (const auto& p : e->primitives) e->coverage[static_cast<size_t>(p.type)] += p.coverage;
  const double plane = e->coverage[0], sphere = e->coverage[1], cylinder = e->coverage[2],
               cone = e->coverage[3];
  const double total = plane + sphere + cylinder + cone;
  if (cone >= 0.3 && cone >= cylinder && cone >= sphere)
    e->shape = ShapeClass::kCone;
  else if (cylinder >= 0.35 && cylinder >= sphere)
    e->shape = ShapeClass::kCylinder;
  else if (sphere >= 0.5)
    e->shape = ShapeClass::kEllipsoid;
  else if (plane >= 0.6)
    e->shape = ShapeClass::kBox;
  else if (total < 0.5)
    e->shape = ShapeClass::kIrregular;
  else if (plane >= std::max({sphere, cylinder, cone}))
    e->shape = ShapeClass::kBox;
  else if (sphere >= std::max(cylinder, cone))
    e->shape = ShapeClass::kEllipsoid;
  else
    e->shape = cylinder >= cone ? ShapeClass::kCylinder : ShapeClass::kCone;
}

// §5.3 and D-fill-3. Scores: equal eigenvalues favour crossed planes, one dominant eigenvalue
// parallel planes along it, a RANSAC cone (or cylinder) rings, irregular shapes (little RANSAC
// coverage) splines and spirals. Voronoi and branches are never proposed by the paper's ranking
// (Fig. 3 caption): they come last with fixed small scores.
std::vector<RankedPattern> rankPatterns(const Evidence& e) {
  const double iso = e.ratio31;           // 1 when all three eigenvalues are equal
  const double dominant = 1 - e.ratio21;  // 1 when one eigenvalue dominates
  const double flat = 1 - e.ratio32;      // 1 for a plate
  const double total = e.coverage[0] + e.coverage[1] + e.coverage[2] + e.coverage[3];
  const double irregular = std::clamp(1 - total, 0.0, 1.0);
  const bool box = e.shape == ShapeClass::kBox, ellipsoid = e.shape == ShapeClass::kEllipsoid,
             cylinder = e.shape == ShapeClass::kCylinder, cone = e.shape == ShapeClass::kCone,
             irr = e.shape == ShapeClass::kIrregular;
  auto fmt = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", v);
    return std::string(buf);
  };
  const std::string ratios = "l2/l1 " + fmt(e.ratio21) + ", l3/l2 " + fmt(e.ratio32) +
                             ", l3/l1 " + fmt(e.ratio31);
  std::string shape = std::string(shapeClassName(e.shape)) + "-like";
  std::vector<RankedPattern> r;
  r.push_back({Pattern::kCrossedPlanes,
               iso + (box ? 0.3 : 0) + (ellipsoid ? 0.4 : 0) + (flat > 0.75 ? 0.5 * flat : 0),
               "equal eigenvalues or a flat segment (" + ratios + "), " + shape});
  r.push_back({Pattern::kParallelPlanes, dominant + (box ? 0.2 : 0),
               "one dominant eigenvalue (" + ratios + "), " + shape});
  r.push_back({Pattern::kRings, 0.6 * dominant + (cone ? 1.3 : 0) + (cylinder ? 1.1 : 0),
               "RANSAC " + shape + ", " + ratios});
  r.push_back({Pattern::kTubes, 0.5 * dominant + (cylinder ? 0.8 : 0) + (cone ? 0.5 : 0),
               "RANSAC " + shape + ", " + ratios});
  r.push_back({Pattern::kSplines, (irr ? 1.0 : 0.0) + 0.6 * irregular,
               "RANSAC explains " + fmt(1 - irregular) + " of the surface"});
  r.push_back({Pattern::kSpirals, (irr ? 0.8 : 0.0) + 0.4 * irregular + 0.2 * dominant,
               "RANSAC explains " + fmt(1 - irregular) + " of the surface"});
  // D-fill-14: a thin tube keeps its continuity: a coil about its centreline first, a wire along
  // it second (slabs would cut it into beads).
  if (e.thin) {
    const std::string why = "thin tube (radius " + fmt(e.tube_radius) + ", centreline " +
                            fmt(e.centreline_length) + "), follows its centreline";
    for (auto& p : r) {
      if (p.pattern == Pattern::kSpirals) {
        p.score += 2.5;
        p.reason = why;
      } else if (p.pattern == Pattern::kSplines) {
        p.score += 2.3;
        p.reason = why;
      }
    }
  }
  r.push_back({Pattern::kVoronoi, 0.05, "not proposed by the ranking (paper Fig. 3)"});
  r.push_back({Pattern::kBranches, 0.04, "not proposed by the ranking (paper Fig. 3)"});
  std::stable_sort(r.begin(), r.end(),
                   [](const RankedPattern& a, const RankedPattern& b) { return a.score > b.score; });
  return r;
}

}  // namespace bwthumb::engine::fill::detail
