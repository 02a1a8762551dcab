// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `congruence` (§5.1, after Yang et al. 2015). Decisions: docs/decisions/congruence.md
// (D-congruence-1..12).
#include "bwthumb/core/congruence.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <numbers>
#include <numeric>
#include <optional>
#include <tuple>
#include <utility>

#include "bands.h"
#include "bwthumb/core/closest_point.h"
#include "disjoint_sets.h"

namespace bwthumb::engine {

namespace {

// ---------------------------------------------------------------------------------------------
// Small linear algebra: row-major 3x3 rotations.

struct Mat3 {
  std::array<double, 9> m{1, 0, 0, 0, 1, 0, 0, 0, 1};
  double operator()(int r, int c) const { return m[r * 3 + c]; }
  double& operator()(int r, int c) { return m[r * 3 + c]; }
  Vec3 operator*(const Vec3& v) const {
    return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
            m[6] * v.x + m[7] * v.y + m[8] * v.z};
  }
  Mat3 operator*(const Mat3& o) const {
    Mat3 r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        double s = 0;
        for (int k = 0; k < 3; ++k) s += (*this)(i, k) * o(k, j);
        r(i, j) = s;
      }
    return r;
  }
  Mat3 transposed() const {
    Mat3 r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r(i, j) = (*this)(j, i);
    return r;
  }
  Vec3 transposedTimes(const Vec3& v) const {
    return {m[0] * v.x + m[3] * v.y + m[6] * v.z, m[1] * v.x + m[4] * v.y + m[7] * v.z,
            m[2] * v.x + m[5] * v.y + m[8] * v.z};
  }
  double det() const {
    return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
           m[2] * (m[3] * m[7] - m[4] * m[6]);
  }
};

// Rotation by `degrees` about local axis `axis` (0, 1, 2).
Mat3 axisRotation(int axis, double degrees) {
  const double a = degrees * std::numbers::pi / 180, c = std::cos(a), s = std::sin(a);
  const int i = (axis + 1) % 3, j = (axis + 2) % 3;
  Mat3 r;
  r(i, i) = c;
  r(i, j) = -s;
  r(j, i) = s;
  r(j, j) = c;
  return r;
}

// Largest eigenvector of a symmetric 4x4 matrix by cyclic Jacobi rotations.
std::array<double, 4> largestEigenvector4(std::array<std::array<double, 4>, 4> a) {
  std::array<std::array<double, 4>, 4> v{};
  for (int i = 0; i < 4; ++i) v[i][i] = 1;
  for (int sweep = 0; sweep < 60; ++sweep) {
    double off = 0;
    for (int p = 0; p < 4; ++p)
      for (int q = p + 1; q < 4; ++q) off += std::abs(a[p][q]);
    if (off < 1e-300) break;
    for (int p = 0; p < 3; ++p)
      for (int q = p + 1; q < 4; ++q) {
        if (std::abs(a[p][q]) < 1e-300) continue;
        const double theta = (a[q][q] - a[p][p]) / (2 * a[p][q]);
        const double t =
            (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1));
        const double c = 1 / std::sqrt(t * t + 1), s = t * c;
        for (int k = 0; k < 4; ++k) {
          const double akp = a[k][p], akq = a[k][q];
          a[k][p] = c * akp - s * akq;
          a[k][q] = s * akp + c * akq;
        }
        for (int k = 0; k < 4; ++k) {
          const double apk = a[p][k], aqk = a[q][k];
          a[p][k] = c * apk - s * aqk;
          a[q][k] = s * apk + c * aqk;
        }
        for (int k = 0; k < 4; ++k) {
          const double vkp = v[k][p], vkq = v[k][q];
          v[k][p] = c * vkp - s * vkq;
          v[k][q] = s * vkp + c * vkq;
        }
      }
  }
  int best = 0;
  for (int i = 1; i < 4; ++i)
    if (a[i][i] > a[best][best]) best = i;
  return {v[0][best], v[1][best], v[2][best], v[3][best]};
}

// Proper rotation R and translation t minimising sum |R p_i + t - q_i|^2 (Horn's closed form by
// unit quaternions, which never yields a reflection).
void fitRigid(const std::vector<Vec3>& p, const std::vector<Vec3>& q, Mat3& rot, Vec3& trans) {
  Vec3 pc, qc;
  for (size_t i = 0; i < p.size(); ++i) {
    pc += p[i];
    qc += q[i];
  }
  pc = pc / static_cast<double>(p.size());
  qc = qc / static_cast<double>(q.size());
  double s[3][3] = {};
  for (size_t i = 0; i < p.size(); ++i) {
    const Vec3 a = p[i] - pc, b = q[i] - qc;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) s[r][c] += a[r] * b[c];
  }
  const double sxx = s[0][0], sxy = s[0][1], sxz = s[0][2], syx = s[1][0], syy = s[1][1],
               syz = s[1][2], szx = s[2][0], szy = s[2][1], szz = s[2][2];
  std::array<std::array<double, 4>, 4> n{{
      {sxx + syy + szz, syz - szy, szx - sxz, sxy - syx},
      {syz - szy, sxx - syy - szz, sxy + syx, szx + sxz},
      {szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy},
      {sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz},
  }};
  const auto e = largestEigenvector4(n);
  const double w = e[0], x = e[1], y = e[2], z = e[3];
  const double norm2 = w * w + x * x + y * y + z * z;
  if (!(norm2 > 0)) {
    rot = Mat3{};
    trans = qc - pc;
    return;
  }
  const double k = 2 / norm2;
  rot.m = {1 - k * (y * y + z * z), k * (x * y - w * z),     k * (x * z + w * y),
           k * (x * y + w * z),     1 - k * (x * x + z * z), k * (y * z - w * x),
           k * (x * z - w * y),     k * (y * z + w * x),     1 - k * (x * x + y * y)};
  trans = qc - rot * pc;
}

// Deterministic RNG (splitmix64): the same samples on every platform.
class SplitMix {
 public:
  explicit SplitMix(uint64_t seed) : state_(seed) {}
  uint64_t next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }

 private:
  uint64_t state_;
};

// ---------------------------------------------------------------------------------------------
// Congruence frame (D-congruence-2). Model::obb comes from PCA, whose axes are arbitrary in any
// plane where two eigenvalues coincide (square or n-fold sections, bodies of revolution), and then
// the box is neither tight nor reproducible across copies. We refine it by coordinate descent:
// for each axis in turn, the other two axes are replaced by the minimum-area rectangle of the
// points projected on their plane (2D convex hull + rotating calipers). The minimum-area
// rectangle depends only on the shape, not on its placement, so congruent copies get congruent
// frames (up to the shape's own symmetries and the axis flips tried later).

using Vec2 = std::array<double, 2>;

double cross2(const Vec2& o, const Vec2& a, const Vec2& b) {
  return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
}

// Drops points strictly inside the polygon of the extreme points in 8 directions (Akl-Toussaint):
// exact for the hull, and removes most points of dense meshes before the O(n log n) sort. With
// `pockets`, also the points strictly inside the triangle that each octagon edge forms with the
// point farthest outside it (the first level of quickhull; D-congruence-10): its corners are
// input points, so such a point is inside the hull and no hull vertex either.
void dropInteriorPoints(std::vector<Vec2>& pts, bool pockets) {
  if (pts.size() < 64) return;
  // One pass for the 8 extremes: per direction the first point of largest value, as 8 passes.
  // The directions are (1, 0), (1, 1), (0, 1), (-1, 1) and their negations. x * 1 + y * 0 is x up
  // to the sign of a zero, which no comparison sees, and negation is exact, so the first largest
  // value along a negated direction is the first smallest along the direction: 4 values, their
  // first maxima and first minima.
  std::array<Vec2, 8> poly;
  std::array<double, 4> hi, lo;
  hi.fill(-std::numeric_limits<double>::infinity());
  lo.fill(std::numeric_limits<double>::infinity());
  for (const Vec2& p : pts) {
    const double x = p[0], y = p[1];
    const double v[4] = {x, x + y, y, y - x};
    for (int d = 0; d < 4; ++d) {
      if (v[d] > hi[d]) hi[d] = v[d], poly[d] = p;
      if (v[d] < lo[d]) lo[d] = v[d], poly[d + 4] = p;
    }
  }
  // cross2(poly[d], poly[d + 1], p) with the edge's differences computed once.
  std::array<Vec2, 8> edge;
  for (int d = 0; d < 8; ++d)
    edge[d] = {poly[(d + 1) % 8][0] - poly[d][0], poly[(d + 1) % 8][1] - poly[d][1]};
  auto side = [&](int d, const Vec2& p) {
    return edge[d][0] * (p[1] - poly[d][1]) - edge[d][1] * (p[0] - poly[d][0]);
  };
  if (!pockets) {
    auto inside = [&](const Vec2& p) {
      for (int d = 0; d < 8; ++d)
        if (!(side(d, p) > 0)) return false;
      return true;
    };
    pts.erase(std::remove_if(pts.begin(), pts.end(), inside), pts.end());
    return;
  }
  // The same survivors in the same order, each with its pocket: the first edge it is not
  // strictly inside of; per pocket the point farthest outside its edge.
  std::vector<uint8_t> pocket;
  pocket.reserve(pts.size());
  std::array<double, 8> far_side;
  far_side.fill(0);
  std::array<Vec2, 8> far{};
  size_t kept = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const Vec2 p = pts[i];
    int d = 0;
    double s = 0;
    for (; d < 8; ++d)
      if (!((s = side(d, p)) > 0)) break;
    if (d == 8) continue;
    if (s < far_side[d]) far_side[d] = s, far[d] = p;
    pts[kept++] = p;
    pocket.push_back(static_cast<uint8_t>(d));
  }
  pts.resize(kept);
  // Strictly inside triangle (poly[d], far[d], poly[d + 1]) (counter-clockwise: far[d] lies
  // strictly right of the CCW edge d): strictly right of edge d and strictly left of both edges
  // through far[d].
  kept = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const Vec2 p = pts[i];
    const int d = pocket[i];
    const bool drop = far_side[d] < 0 && side(d, p) < 0 && cross2(poly[d], far[d], p) > 0 &&
                      cross2(far[d], poly[(d + 1) % 8], p) > 0;
    if (!drop) pts[kept++] = p;
  }
  pts.resize(kept);
}

// For very large point sets: keep, per 1024 bins along each axis, the points with the smallest
// and largest other coordinate. Hull vertices are missed by at most one bin width (0.1% of the
// extent), which is far below the congruence tolerance; small sets stay exact.
void keepBinExtremes(std::vector<Vec2>& pts) {
  constexpr size_t kBins = 1024;
  if (pts.size() <= 8 * kBins) return;
  std::vector<Vec2> kept;
  for (int axis = 0; axis < 2; ++axis) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const Vec2& p : pts) {
      lo = std::min(lo, p[axis]);
      hi = std::max(hi, p[axis]);
    }
    const double scale = hi > lo ? (kBins - 1) / (hi - lo) : 0.0;
    std::vector<int64_t> low(kBins, -1), high(kBins, -1);
    const int other = 1 - axis;
    for (size_t i = 0; i < pts.size(); ++i) {
      const auto b = static_cast<size_t>((pts[i][axis] - lo) * scale);
      if (low[b] < 0 || pts[i][other] < pts[low[b]][other]) low[b] = static_cast<int64_t>(i);
      if (high[b] < 0 || pts[i][other] > pts[high[b]][other]) high[b] = static_cast<int64_t>(i);
    }
    for (size_t b = 0; b < kBins; ++b) {
      if (low[b] >= 0) kept.push_back(pts[low[b]]);
      if (high[b] >= 0) kept.push_back(pts[high[b]]);
    }
  }
  pts = std::move(kept);
}

// std::array's operator< on two doubles (lexicographic through operator<=>), spelt out: the same
// answer for every pair, NaN included (unordered compares false), so std::sort makes the same
// comparisons and moves and gives the same sequence.
struct LexicographicLess {
  bool operator()(const Vec2& a, const Vec2& b) const {
    if (a[0] < b[0]) return true;
    if (a[0] == b[0]) return a[1] < b[1];
    return false;
  }
};

// Convex hull, counter-clockwise, without collinear points (Andrew's monotone chain). `pts` is
// scratch: it is filtered and sorted in place.
std::vector<Vec2> convexHull(std::vector<Vec2>& pts, bool pockets) {
  dropInteriorPoints(pts, pockets);
  keepBinExtremes(pts);
  std::sort(pts.begin(), pts.end(), LexicographicLess{});
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  if (pts.size() < 3) return pts;
  std::vector<Vec2> hull(2 * pts.size());
  size_t k = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross2(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && cross2(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  hull.resize(k - 1);
  return hull;
}

// Direction (unit 2D vector) of one side of the minimum-area enclosing rectangle, and its area.
// Rotating calipers over the hull edges: the three supporting points only move forward.
std::pair<Vec2, double> minAreaRectangle(const std::vector<Vec2>& hull) {
  const size_t h = hull.size();
  if (h < 3) return {{1, 0}, 0};
  auto along = [&](size_t i, const Vec2& u) {
    return hull[i % h][0] * u[0] + hull[i % h][1] * u[1];
  };
  Vec2 best_dir{1, 0};
  double best_area = std::numeric_limits<double>::infinity();
  size_t far_u = 1, far_v = 1, near_u = 1;
  for (size_t i = 0; i < h; ++i) {
    const Vec2& a = hull[i];
    const Vec2& b = hull[(i + 1) % h];
    const double len = std::hypot(b[0] - a[0], b[1] - a[1]);
    if (!(len > 0)) continue;
    const Vec2 u{(b[0] - a[0]) / len, (b[1] - a[1]) / len};
    const Vec2 v{-u[1], u[0]};  // inward for a CCW hull
    if (i == 0) {
      far_u = far_v = near_u = 0;
      for (size_t j = 1; j < h; ++j) {
        if (along(j, u) > along(far_u, u)) far_u = j;
        if (along(j, v) > along(far_v, v)) far_v = j;
        if (along(j, u) < along(near_u, u)) near_u = j;
      }
    } else {
      for (size_t guard = 0; guard < h && along(far_u + 1, u) >= along(far_u, u); ++guard) ++far_u;
      for (size_t guard = 0; guard < h && along(far_v + 1, v) >= along(far_v, v); ++guard) ++far_v;
      for (size_t guard = 0; guard < h && along(near_u + 1, u) <= along(near_u, u); ++guard)
        ++near_u;
    }
    const double width = along(far_u, u) - along(near_u, u);
    const double height = along(far_v, v) - (a[0] * v[0] + a[1] * v[1]);
    const double area = width * height;
    if (area < best_area) {
      best_area = area;
      best_dir = u;
    }
  }
  return {best_dir, best_area};
}

// Tight box of `points` in the frame `axes` (orthonormal), sorted by decreasing extent and made
// right-handed, as Model::obb is.
Obb boxInFrame(const std::vector<Vec3>& points, std::array<Vec3, 3> axes) {
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  for (const Vec3& p : points)
    for (int k = 0; k < 3; ++k) {
      const double d = dot(p, axes[k]);
      lo[k] = std::min(lo[k], d);
      hi[k] = std::max(hi[k], d);
    }
  std::array<int, 3> order{0, 1, 2};
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return hi[a] - lo[a] > hi[b] - lo[b]; });
  Obb box;
  const Vec3 mid = (lo + hi) * 0.5;
  box.center = axes[0] * mid.x + axes[1] * mid.y + axes[2] * mid.z;
  for (int k = 0; k < 3; ++k) {
    box.axes[k] = axes[order[k]];
    box.half_extents[k] = 0.5 * (hi[order[k]] - lo[order[k]]);
  }
  if (dot(cross(box.axes[0], box.axes[1]), box.axes[2]) < 0) box.axes[2] = -box.axes[2];
  return box;
}

// The points of `points` that can matter to any box or projected hull of the frame fit, in their
// order (D-congruence-9): a point whose ball of radius `margin` lies inside the convex hull P of
// the extreme points in 14 directions (the axes of `axes` and their 8 diagonals) is dropped. Such
// a point is at least `margin` below P's support, hence the hull's, in every direction, so it is
// never the minimum or maximum of a projection on a unit axis (boxInFrame) nor an extreme or a
// vertex of a projected hull; the margin (1e-6 of the extent, at least 1e-12 in normalised
// space) is far above the rounding of those dot products (~1e-15), so the computed extremes are
// the same values. P is the intersection of the supporting planes through triples of its points
// (each facet of P is one); points are tested against them, first failing plane ends the test.
// Below this many points the 14 extremes and their planes cost more than they save.
constexpr size_t kMinHullCandidatePoints = 512;

std::vector<Vec3> hullCandidates(const std::vector<Vec3>& points, const std::array<Vec3, 3>& axes) {
  if (points.size() < kMinHullCandidatePoints) return points;
  std::array<Vec3, 14> dirs;
  for (int k = 0; k < 3; ++k) dirs[2 * k] = axes[k], dirs[2 * k + 1] = -axes[k];
  for (int s = 0; s < 8; ++s)
    dirs[6 + s] = axes[0] * (s & 1 ? -1.0 : 1.0) + axes[1] * (s & 2 ? -1.0 : 1.0) +
                  axes[2] * (s & 4 ? -1.0 : 1.0);
  std::array<double, 14> best;
  std::array<size_t, 14> arg{};
  best.fill(-std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < points.size(); ++i)
    for (int d = 0; d < 14; ++d) {
      const double v = dot(points[i], dirs[d]);
      if (v > best[d]) best[d] = v, arg[d] = i;
    }
  // Planes and tests relative to one extreme point, so that every tolerance scales with the
  // component's extent, not with its distance from the origin.
  const Vec3 origin = points[arg[0]];
  std::vector<Vec3> ext;
  {
    std::vector<size_t> ids(arg.begin(), arg.end());
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    for (size_t i : ids) ext.push_back(points[i] - origin);
  }
  double scale = 0;
  for (const Vec3& e : ext) scale = std::max(scale, length(e));
  if (!(scale > 0)) return points;
  const double margin = 1e-6 * scale + 1e-12, slack = 1e-9 * scale;
  struct Plane {
    Vec3 n;
    double d;
  };
  std::vector<Plane> planes;
  // Any unit normal with the support of P as offset bounds a half-space containing P, so noisy
  // normals of near-collinear triples are harmless; every facet of P is the plane of a triple of
  // its points, so the intersection of the planes kept (those through their triple) is P.
  auto add = [&](const Vec3& normal, double support) {
    for (const Plane& p : planes)
      if (std::abs(p.d - support) <= slack && length(p.n - normal) <= 1e-9) return;
    planes.push_back({normal, support});
  };
  for (size_t i = 0; i < ext.size(); ++i)
    for (size_t j = i + 1; j < ext.size(); ++j)
      for (size_t k = j + 1; k < ext.size(); ++k) {
        const Vec3 n = cross(ext[j] - ext[i], ext[k] - ext[i]);
        const double len = length(n);
        if (!(len > 0)) continue;
        const Vec3 u = n / len;
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (const Vec3& e : ext) {
          const double v = dot(u, e);
          lo = std::min(lo, v);
          hi = std::max(hi, v);
        }
        const double on = dot(u, ext[i]);
        if (on >= hi - slack) add(u, hi);
        if (on <= lo + slack) add(-u, -lo);
      }
  if (planes.size() < 4) return points;  // P is flat: no point is strictly inside it
  auto deep = [&](const Vec3& p) {
    const Vec3 q = p - origin;
    for (const Plane& pl : planes)
      if (!(dot(pl.n, q) < pl.d - margin)) return false;
    return true;
  };
  // Parts whose vertices nearly all lie on their hull (cylinders, thin shells) gain nothing from
  // the test: when a strided probe of 64 points finds fewer than 16 deep ones, keep all points.
  size_t probe_deep = 0;
  for (size_t i = 0; i < 64; ++i) probe_deep += deep(points[i * points.size() / 64]);
  if (probe_deep < 16) return points;
  std::vector<Vec3> kept;
  for (const Vec3& p : points)
    if (!deep(p)) kept.push_back(p);
  return kept;
}

Obb congruenceFrame(const Model& model, const Component& comp, bool reduce) {
  std::vector<Vec3> points;
  points.reserve(comp.vertices.size());
  for (uint32_t v : comp.vertices) points.push_back(model.vertices[v].toDouble());
  if (points.size() < 3) return comp.obb;
  if (reduce) points = hullCandidates(points, comp.obb.axes);
  Obb box = boxInFrame(points, comp.obb.axes);
  auto volume = [](const Obb& b) {
    const double s = 1e-9 * (b.half_extents[0] + 1e-300);  // flat parts: compare areas
    return (b.half_extents[0] + s) * (b.half_extents[1] + s) * (b.half_extents[2] + s);
  };
  std::vector<Vec2> projected;
  projected.reserve(points.size());
  // Steps since the box last changed. A step is a function of (points, box, k) only, so once the
  // three steps before it left the box unchanged, step k repeats the one three steps earlier,
  // which left the box unchanged too: it is skipped, with the same result (D-congruence-10).
  int steps_unchanged = 0;
  for (int round = 0; round < 2; ++round) {
    bool improved = false;
    for (int k = 0; k < 3; ++k) {
      if (steps_unchanged >= 3) continue;
      ++steps_unchanged;
      const Vec3 ai = box.axes[(k + 1) % 3], aj = box.axes[(k + 2) % 3];
      projected.resize(points.size());
      for (size_t p = 0; p < points.size(); ++p)
        projected[p] = {dot(points[p], ai), dot(points[p], aj)};
      const auto [dir, area] = minAreaRectangle(convexHull(projected, reduce));
      if (!(area > 0)) continue;
      std::array<Vec3, 3> axes = box.axes;
      axes[(k + 1) % 3] = normalize(ai * dir[0] + aj * dir[1]);
      axes[(k + 2) % 3] = normalize(ai * -dir[1] + aj * dir[0]);
      const Obb candidate = boxInFrame(points, axes);
      if (volume(candidate) < volume(box) * (1 - 1e-9)) {
        box = candidate;
        improved = true;
        steps_unchanged = 0;
      }
    }
    if (!improved) break;
  }
  return box;
}

// ---------------------------------------------------------------------------------------------
// Per-component shape data in the component's own OBB frame (origin at the OBB centre, axes in
// order of decreasing extent): sample points and a uniform grid of triangles for bounded
// point-to-surface distance queries.

class ShapeData {
 public:
  ShapeData(const Model& model, uint32_t component, const Obb& obb, uint32_t max_samples,
            double cell_hint) {
    const Component& comp = model.components[component];
    auto toLocal = [&](const Vec3f& v) {
      const Vec3 d = v.toDouble() - obb.center;
      return Vec3{dot(d, obb.axes[0]), dot(d, obb.axes[1]), dot(d, obb.axes[2])};
    };
    triangles_.reserve(comp.triangles.size());
    for (uint32_t t : comp.triangles) {
      const auto& tri = model.triangles[t];
      triangles_.push_back({toLocal(model.vertices[tri[0]]), toLocal(model.vertices[tri[1]]),
                            toLocal(model.vertices[tri[2]])});
    }
    buildSamples(model, comp, component, std::clamp<uint32_t>(max_samples, 8, 1u << 16), toLocal);
    buildGrid(obb.half_extents, cell_hint);
    stamp_.assign(triangles_.size(), 0);
  }

  const std::vector<Vec3>& samples() const { return samples_; }

  // Distance from local point p to the surface, or +inf when farther than `radius`. When
  // `closest` is given it receives the closest surface point found. With `good_enough` > 0 the
  // search stops at the first surface point within that distance and returns its distance, an
  // upper bound of the full search's answer; when no such point exists the answer is the full
  // search's (the same cells in the same order, only an extra stopping rule; D-congruence-9).
  double distance(const Vec3& p, double radius, Vec3* closest = nullptr,
                  double good_enough = 0) {
    int lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      lo[k] = cellOf(p[k] - radius, k);
      hi[k] = cellOf(p[k] + radius, k);
      if (lo[k] > hi[k]) return std::numeric_limits<double>::infinity();
    }
    if (++query_ == 0) {
      std::fill(stamp_.begin(), stamp_.end(), 0);
      query_ = 1;
    }
    double best2 = radius * radius;
    // A hit this close cannot change the RMS or max tests measurably: stop searching.
    const double exact2 = std::max(1e-8 * best2, good_enough * good_enough);
    bool found = false;
    auto scan = [&](size_t cell) {
      for (uint32_t i = cell_start_[cell]; i < cell_start_[cell + 1]; ++i) {
        const uint32_t t = cell_items_[i];
        if (stamp_[t] == query_) continue;
        stamp_[t] = query_;
        const auto& tri = triangles_[t];
        const Vec3 q = closestOnTriangle(p, tri[0], tri[1], tri[2]);
        const Vec3 d = q - p;
        const double d2 = dot(d, d);
        if (d2 <= best2) {
          best2 = d2;
          found = true;
          if (closest) *closest = q;
          if (d2 <= exact2) return true;
        }
      }
      return false;
    };
    auto index = [&](int x, int y, int z) {
      return (static_cast<size_t>(z) * dims_[1] + y) * dims_[0] + x;
    };
    // Squared distance from p to a cell's box along axis k, for cell index i.
    auto gap2 = [&](int i, int k) {
      const double cell = 1.0 / inv_cell_[k];
      const double a = origin_[k] + i * cell, b = a + cell;
      const double g = p[k] < a ? a - p[k] : (p[k] > b ? p[k] - b : 0.0);
      return g * g;
    };
    // Cells in shells of growing Chebyshev distance around the point's own cell, each skipped when
    // its box is farther than the best hit so far. A shell's nearest box is never nearer than the
    // previous shell's, so the search stops at the first shell with nothing left to scan.
    const int c[3] = {cellOf(p[0], 0), cellOf(p[1], 1), cellOf(p[2], 2)};
    const int rings = std::max({c[0] - lo[0], hi[0] - c[0], c[1] - lo[1], hi[1] - c[1],
                                c[2] - lo[2], hi[2] - c[2]});
    for (int r = 0; r <= rings; ++r) {
      bool any = false;
      for (int z = std::max(lo[2], c[2] - r); z <= std::min(hi[2], c[2] + r); ++z) {
        const double gz = gap2(z, 2);
        if (gz > best2) continue;
        const bool z_edge = std::abs(z - c[2]) == r;
        for (int y = std::max(lo[1], c[1] - r); y <= std::min(hi[1], c[1] + r); ++y) {
          const double gy = gz + gap2(y, 1);
          if (gy > best2) continue;
          const bool yz_edge = z_edge || std::abs(y - c[1]) == r;
          // Off the shell's faces in y and z, only x = c - r and x = c + r lie on the shell.
          auto visit = [&](int x) {
            if (x < lo[0] || x > hi[0] || gy + gap2(x, 0) > best2) return false;
            any = true;
            return scan(index(x, y, z));
          };
          if (yz_edge) {
            for (int x = std::max(lo[0], c[0] - r); x <= std::min(hi[0], c[0] + r); ++x)
              if (visit(x)) return std::sqrt(best2);
          } else if (visit(c[0] - r) || (r > 0 && visit(c[0] + r))) {
            return std::sqrt(best2);
          }
        }
      }
      if (!any && r > 0) break;
    }
    return found ? std::sqrt(best2) : std::numeric_limits<double>::infinity();
  }

 private:
  template <class ToLocal>
  void buildSamples(const Model& model, const Component& comp, uint32_t component, uint32_t budget,
                    const ToLocal& toLocal) {
    SplitMix rng(0xB3D5'6A11'0000'0000ull ^ (static_cast<uint64_t>(component) * 0x100000001B3ull));
    // Up to half the budget on vertices (all when few, else a seeded subset), the rest
    // area-weighted on the surface.
    const uint32_t vertex_budget = budget / 2;
    if (comp.vertices.size() <= vertex_budget) {
      for (uint32_t v : comp.vertices) samples_.push_back(toLocal(model.vertices[v]));
    } else {
      for (uint32_t i = 0; i < vertex_budget; ++i)
        samples_.push_back(
            toLocal(model.vertices[comp.vertices[rng.next() % comp.vertices.size()]]));
    }
    std::vector<double> cumulative(triangles_.size());
    double total = 0;
    for (size_t t = 0; t < triangles_.size(); ++t) {
      const auto& tri = triangles_[t];
      total += 0.5 * length(cross(tri[1] - tri[0], tri[2] - tri[0]));
      cumulative[t] = total;
    }
    if (!(total > 0)) return;
    while (samples_.size() < budget) {
      const double r = rng.uniform() * total;
      const size_t t = std::min<size_t>(
          static_cast<size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), r) -
                              cumulative.begin()),
          triangles_.size() - 1);
      double u = rng.uniform(), v = rng.uniform();
      if (u + v > 1) {
        u = 1 - u;
        v = 1 - v;
      }
      const auto& tri = triangles_[t];
      samples_.push_back(tri[0] + (tri[1] - tri[0]) * u + (tri[2] - tri[0]) * v);
    }
  }

  void buildGrid(const Vec3& half, double cell_hint) {
    Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    for (const auto& tri : triangles_)
      for (const Vec3& p : tri)
        for (int k = 0; k < 3; ++k) {
          lo[k] = std::min(lo[k], p[k]);
          hi[k] = std::max(hi[k], p[k]);
        }
    const double diag = 2 * length(half);
    // About one triangle per cell, cells no smaller than the query scale, at most 64 per axis.
    const double pad = 1e-9 * (diag + 1e-30);
    Vec3 ext;
    for (int k = 0; k < 3; ++k) {
      lo[k] -= pad;
      hi[k] += pad;
      ext[k] = hi[k] - lo[k];
    }
    const double vol = std::max(ext.x * ext.y * ext.z, 1e-30);
    double cell_size = std::cbrt(vol / std::max<size_t>(triangles_.size(), 1));
    cell_size = std::max(cell_size, cell_hint);
    for (int k = 0; k < 3; ++k) {
      origin_[k] = lo[k];
      dims_[k] = std::clamp(static_cast<int>(std::ceil(ext[k] / cell_size)), 1, 64);
      inv_cell_[k] = dims_[k] / ext[k];
    }
    const size_t cells = static_cast<size_t>(dims_[0]) * dims_[1] * dims_[2];
    // Counting sort of (cell, triangle) by cell: the triangles' cell ranges once, then two passes
    // over them (count, place).
    cell_start_.assign(cells + 1, 0);
    std::vector<std::array<uint8_t, 6>> ranges(triangles_.size());  // lo xyz, hi xyz (< 64)
    for (size_t t = 0; t < triangles_.size(); ++t) {
      const auto& tri = triangles_[t];
      for (int k = 0; k < 3; ++k) {
        const double mn = std::min({tri[0][k], tri[1][k], tri[2][k]});
        const double mx = std::max({tri[0][k], tri[1][k], tri[2][k]});
        ranges[t][k] = static_cast<uint8_t>(cellOf(mn, k));
        ranges[t][k + 3] = static_cast<uint8_t>(cellOf(mx, k));
      }
    }
    auto forCells = [&](const std::array<uint8_t, 6>& r, auto&& f) {
      for (int z = r[2]; z <= r[5]; ++z)
        for (int y = r[1]; y <= r[4]; ++y) {
          const size_t row = (static_cast<size_t>(z) * dims_[1] + y) * dims_[0];
          for (int x = r[0]; x <= r[3]; ++x) f(row + x);
        }
    };
    for (const auto& r : ranges) forCells(r, [&](size_t cell) { ++cell_start_[cell + 1]; });
    std::partial_sum(cell_start_.begin(), cell_start_.end(), cell_start_.begin());
    cell_items_.resize(cell_start_[cells]);
    std::vector<uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (size_t t = 0; t < ranges.size(); ++t)
      forCells(ranges[t],
               [&](size_t cell) { cell_items_[fill[cell]++] = static_cast<uint32_t>(t); });
  }

  // Cell index along axis k, clamped to the grid (queries outside clamp to the border cells,
  // which is conservative for the bounded search).
  int cellOf(double x, int k) const {
    const double c = std::floor((x - origin_[k]) * inv_cell_[k]);
    if (!(c >= 0)) return 0;
    return static_cast<int>(std::min(c, static_cast<double>(dims_[k] - 1)));
  }

  std::vector<std::array<Vec3, 3>> triangles_;
  std::vector<Vec3> samples_;
  Vec3 origin_;
  int dims_[3] = {1, 1, 1};
  double inv_cell_[3] = {1, 1, 1};
  std::vector<uint32_t> cell_start_;
  std::vector<uint32_t> cell_items_;
  std::vector<uint32_t> stamp_;
  uint32_t query_ = 0;
};

// ---------------------------------------------------------------------------------------------
// The shape test of §5.1: does a rigid motion (no reflection) map A onto B within tolerance?

struct Thresholds {
  double rms = 0;  // absolute, normalised space
  double max = 0;
  bool bounded = true;  // decide by bounded queries where they can (D-congruence-9)
};

// One-directional fit of `from` samples, mapped by x -> rot * x + trans, onto `to`. Returns
// false as soon as a sample is farther than th.max.
bool fitsOneWay(const std::vector<Vec3>& from, ShapeData& to, const Mat3& rot, const Vec3& trans,
                const Thresholds& th, double* sum2) {
  // A strided pre-pass over about 32 samples first: a wrong motion is usually rejected there. It
  // can only reject what the full pass would also reject (any sample beyond th.max fails), so
  // the answer is the same as one pass in order; most non-congruent pairs and wrong candidate
  // rotations cost 32 queries instead of up to max_sample_points.
  // The pre-pass's distances are kept and reused by the full pass (the same query gives the same
  // distance), so a fitting motion costs no query twice.
  const size_t stride = std::max<size_t>(1, from.size() / 32);
  std::array<double, 64> pre;
  size_t kept = 0;
  if (stride > 1)
    for (size_t i = 0; i < from.size(); i += stride) {
      const double d = to.distance(rot * from[i] + trans, th.max);
      if (!(d <= th.max)) return false;
      if (kept < pre.size()) pre[kept++] = d;
    }
  for (size_t i = 0; i < from.size(); ++i) {
    const bool cached = stride > 1 && i % stride == 0 && i / stride < kept;
    const double d = cached ? pre[i / stride] : to.distance(rot * from[i] + trans, th.max);
    if (!(d <= th.max)) return false;
    *sum2 += d * d;
  }
  return true;
}

// fitsOneWay with every query stopped at the first surface point within the RMS threshold
// (D-congruence-9). Such a distance bounds the full query's answer from above, and a query
// without such a point gives the full answer, so: a sample beyond th.max fails as in fitsOneWay;
// when the bounds pass the RMS test (with a margin of 1e-9 for the order of the sums), the exact
// distances pass it too; otherwise the answer is unknown and fitsOneWay must decide.
enum class Verdict { kFits, kFails, kUnknown };

Verdict fitsOneWayBounded(const std::vector<Vec3>& from, ShapeData& to, const Mat3& rot,
                          const Vec3& trans, const Thresholds& th) {
  const double good_enough = th.rms * (1 - 1e-6);
  const size_t stride = std::max<size_t>(1, from.size() / 32);
  std::array<double, 64> pre;
  size_t kept = 0;
  if (stride > 1)
    for (size_t i = 0; i < from.size(); i += stride) {
      const double d = to.distance(rot * from[i] + trans, th.max, nullptr, good_enough);
      if (!(d <= th.max)) return Verdict::kFails;
      if (kept < pre.size()) pre[kept++] = d;
    }
  double sum2 = 0;
  for (size_t i = 0; i < from.size(); ++i) {
    const bool cached = stride > 1 && i % stride == 0 && i / stride < kept;
    const double d =
        cached ? pre[i / stride] : to.distance(rot * from[i] + trans, th.max, nullptr, good_enough);
    if (!(d <= th.max)) return Verdict::kFails;
    sum2 += d * d;
  }
  return sum2 <= (1 - 1e-9) * th.rms * th.rms * static_cast<double>(from.size()) ? Verdict::kFits
                                                                                : Verdict::kUnknown;
}

bool fitsBothWaysExact(ShapeData& a, ShapeData& b, const Mat3& rot, const Vec3& trans,
                       const Thresholds& th);

// The two-way test of fitsBothWaysExact, decided by the bounded queries where they can.
bool fitsBothWays(ShapeData& a, ShapeData& b, const Mat3& rot, const Vec3& trans,
                  const Thresholds& th) {
  if (!th.bounded) return fitsBothWaysExact(a, b, rot, trans, th);
  const Verdict ab = fitsOneWayBounded(a.samples(), b, rot, trans, th);
  if (ab == Verdict::kFails) return false;
  const Mat3 inv = rot.transposed();
  const Vec3 inv_trans = -(inv * trans);
  const Verdict ba = fitsOneWayBounded(b.samples(), a, inv, inv_trans, th);
  if (ba == Verdict::kFails) return false;
  if (ab == Verdict::kFits && ba == Verdict::kFits) return true;
  return fitsBothWaysExact(a, b, rot, trans, th);
}

bool fitsBothWaysExact(ShapeData& a, ShapeData& b, const Mat3& rot, const Vec3& trans,
                       const Thresholds& th) {
  double sum_ab = 0, sum_ba = 0;
  if (!fitsOneWay(a.samples(), b, rot, trans, th, &sum_ab)) return false;
  if (sum_ab > th.rms * th.rms * static_cast<double>(a.samples().size())) return false;
  // Inverse motion: x -> rot^T (x - trans).
  const Mat3 inv = rot.transposed();
  const Vec3 inv_trans = -(inv * trans);
  if (!fitsOneWay(b.samples(), a, inv, inv_trans, th, &sum_ba)) return false;
  return sum_ba <= th.rms * th.rms * static_cast<double>(b.samples().size());
}

// Candidate rotations from A's OBB frame to B's (D-congruence-2): the proper signed permutations
// that map each A axis onto a B axis of compatible extent (only the identity permutation when the
// extents are distinct, giving the 4 proper flips), and, when exactly two extents are near-equal
// (a body of revolution or a square section, whose PCA axes in that plane are arbitrary), also
// rotations about the third axis in steps of `step_deg` (15° by default).
std::vector<Mat3> candidateRotations(const Vec3& ha, const Vec3& hb, double degenerate_tol,
                                     double step_deg) {
  auto near = [&](double x, double y) {
    return std::abs(x - y) <= degenerate_tol * std::max({x, y, 1e-12});
  };
  std::vector<Mat3> out;
  std::array<int, 3> perm{0, 1, 2};
  do {
    bool ok = true;
    for (int k = 0; k < 3; ++k) ok = ok && (perm[k] == k || near(ha[k], hb[perm[k]]));
    if (!ok) continue;
    for (int signs = 0; signs < 8; ++signs) {
      Mat3 m;
      m.m.fill(0);
      // B coordinate perm[k] receives +-A coordinate k.
      for (int k = 0; k < 3; ++k) m(perm[k], k) = (signs >> k) & 1 ? -1.0 : 1.0;
      if (m.det() > 0) out.push_back(m);  // reflections are never congruent (D-congruence-1)
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  const bool n01 = near(hb[0], hb[1]), n12 = near(hb[1], hb[2]);
  if (n01 != n12 && step_deg > 0) {
    const int axis = n01 ? 2 : 0;
    const size_t base = out.size();
    // Flips and swaps already give every 90°; sweep the first quarter turn.
    for (double angle = step_deg; angle < 90.0 - 1e-9; angle += step_deg) {
      const Mat3 r = axisRotation(axis, angle);
      for (size_t i = 0; i < base; ++i) out.push_back(r * out[i]);
    }
  }
  return out;
}

// Rigid ICP of A onto B from an initial motion; returns the refined motion. Each side uses at
// most kIcpSamples strided samples: the fit only proposes a motion, which fitsBothWays then checks
// on every sample (D-congruence-6).
constexpr size_t kIcpSamples = 128;

void refineIcp(ShapeData& a, ShapeData& b, Mat3& rot, Vec3& trans, double radius,
               uint32_t iterations) {
  std::vector<Vec3> src, dst;
  const auto& sa = a.samples();
  const auto& sb = b.samples();
  const size_t stride_a = std::max<size_t>(1, sa.size() / kIcpSamples);
  const size_t stride_b = std::max<size_t>(1, sb.size() / kIcpSamples);
  for (uint32_t it = 0; it < iterations; ++it) {
    src.clear();
    dst.clear();
    for (size_t i = 0; i < sa.size(); i += stride_a) {
      const Vec3& p = sa[i];
      Vec3 q;
      if (b.distance(rot * p + trans, radius, &q) <= radius) {
        src.push_back(p);
        dst.push_back(q);
      }
    }
    // Also pull from B's side so that a partial overlap cannot shrink onto a sub-part.
    const Mat3 inv = rot.transposed();
    const Vec3 inv_trans = -(inv * trans);
    for (size_t i = 0; i < sb.size(); i += stride_b) {
      const Vec3& q = sb[i];
      Vec3 p;
      if (a.distance(inv * q + inv_trans, radius, &p) <= radius) {
        src.push_back(p);
        dst.push_back(q);
      }
    }
    if (src.size() < 4) return;
    fitRigid(src, dst, rot, trans);
  }
}

// Fraction of A's samples that land within `radius` of B, estimated on at most 64 strided
// samples: it only ranks ICP starting points (D-congruence-6).
double coverage(ShapeData& a, ShapeData& b, const Mat3& rot, const Vec3& trans, double radius) {
  const auto& samples = a.samples();
  const size_t stride = std::max<size_t>(1, samples.size() / 64);
  size_t hits = 0, tried = 0;
  for (size_t i = 0; i < samples.size(); i += stride, ++tried)
    hits += b.distance(rot * samples[i] + trans, radius, nullptr, radius) <= radius;
  return static_cast<double>(hits) / std::max<size_t>(tried, 1);
}

enum class Alignment { kCongruent, kMirrorImage, kDifferent };

Alignment shapesAlign(ShapeData& a, ShapeData& b, const Vec3& ha, const Vec3& hb,
                      const CongruenceOptions& options) {
  const double diag = 2 * std::max(length(ha), length(hb));
  Thresholds th;
  th.rms = options.shape_tolerance * diag;
  th.max = 3 * options.shape_tolerance * diag;
  th.bounded = options.shortcuts;
  const std::vector<Mat3> rotations =
      candidateRotations(ha, hb, 2 * options.extent_tolerance, options.sweep_step_deg);
  const Vec3 zero;
  for (const Mat3& r : rotations)
    if (fitsBothWays(a, b, r, zero, th)) return Alignment::kCongruent;
  if (options.icp_iterations == 0) return Alignment::kDifferent;
  // A reflected OBB alignment that fits means B is A's mirror image, with frames good enough to
  // align them directly; had A a mirror plane of its own, a proper alignment above would have
  // fitted. Not congruent (D-congruence-1), and no ICP (D-congruence-7).
  for (const Mat3& r : rotations) {
    Mat3 mirrored = r;
    for (int k = 0; k < 3; ++k) mirrored(k, 2) = -mirrored(k, 2);
    if (fitsBothWays(a, b, mirrored, zero, th)) return Alignment::kMirrorImage;
  }
  // No OBB alignment fits directly: refine the two best-covering ones by ICP (PCA frames of
  // near-symmetric parts are noisy; D-congruence-2).
  const double radius = 4 * th.max;
  std::vector<std::pair<double, size_t>> ranked;
  for (size_t i = 0; i < rotations.size(); ++i)
    ranked.emplace_back(-coverage(a, b, rotations[i], zero, radius), i);
  std::sort(ranked.begin(), ranked.end());
  for (size_t k = 0; k < std::min<size_t>(2, ranked.size()); ++k) {
    if (-ranked[k].first < 0.5) break;
    Mat3 rot = rotations[ranked[k].second];
    Vec3 trans;
    refineIcp(a, b, rot, trans, radius, options.icp_iterations);
    if (fitsBothWays(a, b, rot, trans, th)) return Alignment::kCongruent;
  }
  return Alignment::kDifferent;
}

// ---------------------------------------------------------------------------------------------
// Grouping.


bool extentsCompatible(const Vec3& a, const Vec3& b, double tol) {
  const double floor = 0.05 * std::max(a[0], b[0]);
  for (int k = 0; k < 3; ++k)
    if (std::abs(a[k] - b[k]) > tol * std::max({a[k], b[k], floor})) return false;
  return true;
}

bool countsCompatible(size_t a, size_t b, double ratio) {
  const double lo = static_cast<double>(std::min(a, b)), hi = static_cast<double>(std::max(a, b));
  return hi <= ratio * lo;
}

// The pre-filter's tests that need no congruence frame: vertex and triangle counts, surface area
// (D-congruence-3).
bool countsAndAreaCompatible(const Component& a, const Component& b, const CongruenceOptions& o) {
  return countsCompatible(a.vertices.size(), b.vertices.size(), o.max_count_ratio) &&
         countsCompatible(a.triangles.size(), b.triangles.size(), o.max_count_ratio) &&
         !(std::abs(a.area - b.area) > o.area_tolerance * std::max(a.area, b.area));
}

// Linear part of an instance's world matrix.
Mat3 linearPart(const Mat4& w) {
  Mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = w(i, j);
  return r;
}

// True when two placements of the same mesh differ by a rigid motion: equal metric tensors
// L^T L (so the relative transform is orthogonal) and the same handedness (D-congruence-4).
bool rigidlyRelated(const Mat4& wa, const Mat4& wb) {
  const Mat3 la = linearPart(wa), lb = linearPart(wb);
  if (la.det() * lb.det() <= 0) return false;
  const Mat3 ga = la.transposed() * la, gb = lb.transposed() * lb;
  double scale = 0, diff = 0;
  for (int i = 0; i < 9; ++i) {
    scale = std::max(scale, std::abs(ga.m[i]));
    diff = std::max(diff, std::abs(ga.m[i] - gb.m[i]));
  }
  return diff <= 1e-5 * scale;
}

// ---------------------------------------------------------------------------------------------
// Copies are matched within kCopyTolerance * shape_tolerance * the OBB diagonal, and only when
// their areas agree within kCopyAreaTolerance (relative; a cheap first check).
constexpr double kCopyTolerance = 0.05;
constexpr double kCopyAreaTolerance = 1e-3;

// Rigid copies (D-congruence-8): a component whose k-th triangle is, corner by corner, the image
// of the k-th triangle of another component under one proper rigid motion, within a deviation far
// below the shape tolerance. Found through the index structure in O(corners), without frames.

struct RigidMotion {
  Mat3 rot;          // proper (det +1) by construction
  Vec3 trans;
  double deviation = 0;  // max |rot * from + trans - to| over corresponding corners
};

class CopyFinder {
 public:
  explicit CopyFinder(const Model& model) : model_(model) {}

  // Three corners of `comp` spanning it (the first corner, the one farthest from it, the one
  // farthest from their line), as corner ordinals 3 * k + j; false when its corners are collinear.
  bool basisCorners(uint32_t comp, std::array<uint32_t, 3>* out) const {
    const Component& c = model_.components[comp];
    const size_t corners = 3 * c.triangles.size();
    if (corners < 3) return false;
    const Vec3 p0 = corner(c, 0);
    uint32_t i1 = 0;
    double d1 = 0;
    for (size_t i = 1; i < corners; ++i) {
      const Vec3 d = corner(c, i) - p0;
      const double l = dot(d, d);
      if (l > d1) d1 = l, i1 = static_cast<uint32_t>(i);
    }
    if (!(d1 > 0)) return false;
    const Vec3 u = normalize(corner(c, i1) - p0);
    uint32_t i2 = 0;
    double d2 = 0;
    for (size_t i = 1; i < corners; ++i) {
      const Vec3 w = cross(corner(c, i) - p0, u);
      const double l = dot(w, w);
      if (l > d2) d2 = l, i2 = static_cast<uint32_t>(i);
    }
    // Collinear within rounding: no reliable rotation from three points.
    if (!(d2 > 1e-12 * d1)) return false;
    *out = {0, i1, i2};
    return true;
  }

  // False when `to` cannot be a copy that match() accepts at `tolerance`: a rigid motion keeps
  // the distance between two corners, so corners of `to` each within `tolerance` of their image
  // are as far apart as those of `from` up to 2 * tolerance (the slack covers rounding). Probes
  // the first corner against a few others, without the basis (D-congruence-10).
  bool mayMatch(uint32_t from, uint32_t to, double tolerance) const {
    const Component& a = model_.components[from];
    const Component& b = model_.components[to];
    const size_t corners = 3 * a.triangles.size();
    if (corners < 2 || 3 * b.triangles.size() != corners) return true;
    const Vec3 a0 = corner(a, 0), b0 = corner(b, 0);
    for (const size_t i : {size_t{1}, size_t{2}, corners / 3, corners / 2, corners - 1}) {
      if (i == 0 || i >= corners) continue;
      const double da = length(corner(a, i) - a0), db = length(corner(b, i) - b0);
      if (std::abs(da - db) > 2 * tolerance * (1 + 1e-6) + 1e-9 * (da + db) + 1e-300) return false;
    }
    return true;
  }

  // The proper rigid motion mapping `from` onto `to` corner by corner (triangle k of each, corner
  // j), when every corner lands within `tolerance`; nullopt otherwise (different counts, another
  // triangle order, another shape, a reflection of a chiral part, a scale). `basis` comes from
  // basisCorners(from).
  std::optional<RigidMotion> match(uint32_t from, uint32_t to, const std::array<uint32_t, 3>& basis,
                                   double tolerance) const {
    const Component& a = model_.components[from];
    const Component& b = model_.components[to];
    if (a.triangles.size() != b.triangles.size() || a.vertices.size() != b.vertices.size())
      return std::nullopt;
    const Mat3 fa = frameOf(corner(a, basis[0]), corner(a, basis[1]), corner(a, basis[2]));
    const Mat3 fb = frameOf(corner(b, basis[0]), corner(b, basis[1]), corner(b, basis[2]));
    RigidMotion m;
    m.rot = fb * fa.transposed();
    m.trans = corner(b, basis[0]) - m.rot * corner(a, basis[0]);
    const double tol2 = tolerance * tolerance;
    double worst2 = 0;
    for (size_t k = 0; k < a.triangles.size(); ++k) {
      const auto& ta = model_.triangles[a.triangles[k]];
      const auto& tb = model_.triangles[b.triangles[k]];
      for (int j = 0; j < 3; ++j) {
        const Vec3 d = m.rot * model_.vertices[ta[j]].toDouble() + m.trans -
                       model_.vertices[tb[j]].toDouble();
        const double d2 = dot(d, d);
        if (!(d2 <= tol2)) return std::nullopt;
        worst2 = std::max(worst2, d2);
      }
    }
    m.deviation = std::sqrt(worst2);
    return m;
  }

 private:
  Vec3 corner(const Component& c, size_t i) const {
    return model_.vertices[model_.triangles[c.triangles[i / 3]][i % 3]].toDouble();
  }
  // Right-handed orthonormal frame (columns) of three non-collinear points.
  static Mat3 frameOf(const Vec3& p0, const Vec3& p1, const Vec3& p2) {
    const Vec3 e1 = normalize(p1 - p0);
    const Vec3 e3 = normalize(cross(e1, p2 - p0));
    const Vec3 e2 = cross(e3, e1);
    Mat3 f;
    for (int r = 0; r < 3; ++r) {
      f(r, 0) = e1[r];
      f(r, 1) = e2[r];
      f(r, 2) = e3[r];
    }
    return f;
  }
  const Model& model_;
};

// Whether the shape test of §5.1 between rigid copies A and B (points of B = motion(points of A)
// within `deviation`) is certain to accept, given their congruence frames: the map from A's frame
// coordinates to B's is x -> q_rot * x + q_trans; when some candidate rotation C (tried by the
// test with zero translation) is within `bound` of it on every point of both boxes, each sample's
// distance is at most bound, below the RMS threshold (D-congruence-8).
bool copyCertainlyFits(const Obb& fa, const Obb& fb, const RigidMotion& a_to_b,
                       const std::vector<Mat3>& rotations, double rms_threshold) {
  // Frame coordinates x of A: world = fa.center + sum x_k fa.axes[k]; world_B = rot * world +
  // trans; B's coordinates: dot(world_B - fb.center, fb.axes[k]).
  Mat3 q;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) q(r, c) = dot(fb.axes[r], a_to_b.rot * fa.axes[c]);
  const Vec3 moved = a_to_b.rot * fa.center + a_to_b.trans - fb.center;
  const Vec3 qt{dot(fb.axes[0], moved), dot(fb.axes[1], moved), dot(fb.axes[2], moved)};
  const double reach = std::max(length(fa.half_extents), length(fb.half_extents));
  const double fixed = length(qt) + a_to_b.deviation;
  for (const Mat3& c : rotations) {
    double frob2 = 0;
    for (int i = 0; i < 9; ++i) frob2 += (c.m[i] - q.m[i]) * (c.m[i] - q.m[i]);
    if (std::sqrt(frob2) * reach + fixed <= 0.5 * rms_threshold) return true;
  }
  return false;
}

}  // namespace

ShapeGraph findCongruentComponents(const Model& model, const CongruenceOptions& options,
                                   const Deadline& deadline) {
  const auto n = static_cast<uint32_t>(model.components.size());
  auto expired = [] {
    ShapeGraph incomplete;
    incomplete.complete = false;
    return incomplete;
  };
  ShapeGraph graph;
  DisjointSets sets(n);
  std::vector<std::array<uint32_t, 2>> edges;

  // 1. Reused meshes: the k-th component of one instance of mesh m matches the k-th component of
  //    every other rigidly related instance of m with the same triangle count.
  std::vector<uint32_t> local_index(n, 0);
  {
    std::vector<uint32_t> per_instance(model.instances.size() + 1, 0);
    for (uint32_t c = 0; c < n; ++c) {
      const uint32_t inst = std::min<uint32_t>(model.components[c].instance,
                                               static_cast<uint32_t>(model.instances.size()));
      local_index[c] = per_instance[inst]++;
    }
  }
  std::vector<uint32_t> by_mesh;
  for (uint32_t c = 0; c < n; ++c)
    if (model.components[c].mesh >= 0 && model.components[c].instance < model.instances.size())
      by_mesh.push_back(c);
  std::sort(by_mesh.begin(), by_mesh.end(), [&](uint32_t a, uint32_t b) {
    const Component &ca = model.components[a], &cb = model.components[b];
    return std::tie(ca.mesh, local_index[a], a) < std::tie(cb.mesh, local_index[b], b);
  });
  std::vector<bool> is_unit_head(n, true);
  for (size_t begin = 0; begin < by_mesh.size();) {
    size_t end = begin + 1;
    const Component& first = model.components[by_mesh[begin]];
    while (end < by_mesh.size() && model.components[by_mesh[end]].mesh == first.mesh &&
           local_index[by_mesh[end]] == local_index[by_mesh[begin]])
      ++end;
    // Heads: one per distinct placement kind; each member chains to the last member of its head.
    std::vector<std::pair<uint32_t, uint32_t>> heads;  // (head, last member)
    for (size_t i = begin; i < end; ++i) {
      const uint32_t c = by_mesh[i];
      const Component& comp = model.components[c];
      bool joined = false;
      for (auto& [head, last] : heads) {
        const Component& h = model.components[head];
        if (h.triangles.size() == comp.triangles.size() &&
            rigidlyRelated(model.instances[h.instance].world,
                           model.instances[comp.instance].world)) {
          sets.unite(head, c);
          edges.push_back({std::min(last, c), std::max(last, c)});
          last = c;
          is_unit_head[c] = false;
          ++graph.instanced;
          joined = true;
          break;
        }
      }
      if (!joined) heads.emplace_back(c, c);
    }
    begin = end;
  }
  if (deadline.expired()) return expired();

  // 2. Geometric test between unit heads, in order of increasing longest half-extent, against
  //    the representatives of classes of similar extent (greedy leader clustering).
  std::vector<uint32_t> order;
  for (uint32_t c = 0; c < n; ++c)
    if (is_unit_head[c]) order.push_back(c);
  // A head whose counts and area fit no other head's can never pass the pre-filter below, in
  // either role, so it needs no congruence frame and leaves the loop's outcome unchanged
  // (D-congruence-3). Heads sorted by area; each looks for one fitting neighbour among the heads
  // of similar area (at most kPartnerProbes, beyond which it is kept, as it always may be).
  {
    auto fits = [&](uint32_t a, uint32_t b) {
      return countsAndAreaCompatible(model.components[a], model.components[b], options);
    };
    std::vector<uint32_t> by_area = order;
    std::sort(by_area.begin(), by_area.end(), [&](uint32_t a, uint32_t b) {
      return std::make_pair(model.components[a].area, a) < std::make_pair(model.components[b].area, b);
    });
    constexpr size_t kPartnerProbes = 64;
    std::vector<uint8_t> keep(n, 0);
    for (size_t i = 0; i < by_area.size(); ++i) {
      const uint32_t c = by_area[i];
      const double area = model.components[c].area;
      bool found = false;
      size_t probes = 0;
      // Areas within the tolerance of `area` lie on both sides of i in the sorted order.
      for (size_t j = i + 1; j < by_area.size() && !found && probes < kPartnerProbes; ++j, ++probes) {
        const double other = model.components[by_area[j]].area;
        if (other - area > options.area_tolerance * std::max(area, other)) break;
        found = fits(c, by_area[j]);
      }
      for (size_t j = i; j-- > 0 && !found && probes < kPartnerProbes; ++probes) {
        const double other = model.components[by_area[j]].area;
        if (area - other > options.area_tolerance * std::max(area, other)) break;
        found = fits(c, by_area[j]);
      }
      keep[c] = found || probes >= kPartnerProbes || !(area >= 0);
    }
    std::erase_if(order, [&](uint32_t c) { return !keep[c]; });
    graph.without_partner = by_area.size() - order.size();
  }
  // Rigid copies among the remaining heads (D-congruence-8): heads with the same triangle and
  // vertex counts are matched corner by corner against up to kMaxOriginals earlier heads of those
  // counts; a match records the proper rigid motion from the group's original to the copy.
  std::vector<uint32_t> copy_root(n, UINT32_MAX);
  std::vector<RigidMotion> from_root(n);
  std::vector<Obb> frames(n);
  {
    constexpr size_t kMaxOriginals = 8;
    const CopyFinder finder(model);
    std::vector<uint32_t> by_counts = order;
    auto counts = [&](uint32_t c) {
      return std::make_tuple(model.components[c].triangles.size(),
                             model.components[c].vertices.size(), c);
    };
    std::sort(by_counts.begin(), by_counts.end(),
              [&](uint32_t a, uint32_t b) { return counts(a) < counts(b); });
    struct Original {
      uint32_t component;
      int basis_state;  // 0 not computed yet, 1 valid, -1 collinear (matches nothing)
      std::array<uint32_t, 3> basis;
    };
    std::vector<Original> originals;
    for (size_t i = 0; i < by_counts.size(); ++i) {
      const uint32_t c = by_counts[i];
      const Component& comp = model.components[c];
      if (i == 0 || std::get<0>(counts(by_counts[i - 1])) != comp.triangles.size() ||
          std::get<1>(counts(by_counts[i - 1])) != comp.vertices.size())
        originals.clear();
      copy_root[c] = c;
      for (Original& o : originals) {
        const Component& orig = model.components[o.component];
        if (std::abs(orig.area - comp.area) > kCopyAreaTolerance * std::max(orig.area, comp.area))
          continue;
        const double tolerance =
            kCopyTolerance * options.shape_tolerance * 2 * length(orig.obb.half_extents);
        if (!finder.mayMatch(o.component, c, tolerance)) continue;
        if (o.basis_state == 0) o.basis_state = finder.basisCorners(o.component, &o.basis) ? 1 : -1;
        if (o.basis_state < 0) continue;
        if (auto motion = finder.match(o.component, c, o.basis, tolerance)) {
          copy_root[c] = o.component;
          from_root[c] = *motion;
          break;
        }
      }
      if (copy_root[c] == c && originals.size() < kMaxOriginals) originals.push_back({c, 0, {}});
    }
  }
  // Whether the shape test between heads a and b, rigid copies of one original, certainly accepts
  // (D-congruence-8): the motion a -> b composed from the original's motions to each.
  auto copiesCertainlyFit = [&](uint32_t a, uint32_t b, const Vec3& ha, const Vec3& hb) {
    if (!options.shortcuts || copy_root[a] == UINT32_MAX || copy_root[a] != copy_root[b])
      return false;
    const RigidMotion &ma = from_root[a], &mb = from_root[b];
    RigidMotion a_to_b;
    a_to_b.rot = mb.rot * ma.rot.transposed();
    a_to_b.trans = mb.trans - a_to_b.rot * ma.trans;
    a_to_b.deviation = ma.deviation + mb.deviation;
    const double diag = 2 * std::max(length(ha), length(hb));
    return copyCertainlyFits(
        frames[a], frames[b], a_to_b,
        candidateRotations(ha, hb, 2 * options.extent_tolerance, options.sweep_step_deg),
        options.shape_tolerance * diag);
  };
  // The heads' congruence frames, independent per component: on up to options.threads threads,
  // each taking the next chunk of heads; every frame depends only on its component, so the
  // result is the same for any thread count.
  {
    constexpr size_t kChunk = 16;
    constexpr size_t kMinHeadsPerThread = 64;
    const int threads = static_cast<int>(std::min<size_t>(
        resolveThreads(options.threads), std::max<size_t>(1, order.size() / kMinHeadsPerThread)));
    std::atomic<size_t> next{0};
    std::atomic<bool> frames_expired{false};
    forEachBand(threads, threads, [&](int, int, int) {
      for (size_t begin;
           (begin = next.fetch_add(kChunk, std::memory_order_relaxed)) < order.size();) {
        if (frames_expired.load(std::memory_order_relaxed) || deadline.expired()) {
          frames_expired.store(true, std::memory_order_relaxed);
          return;
        }
        for (size_t i = begin; i < std::min(begin + kChunk, order.size()); ++i)
          frames[order[i]] = congruenceFrame(model, model.components[order[i]], options.shortcuts);
      }
    });
    if (frames_expired.load()) return expired();
  }
  auto longest = [&](uint32_t c) { return frames[c].half_extents[0]; };
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    return std::make_pair(longest(a), a) < std::make_pair(longest(b), b);
  });
  std::vector<std::unique_ptr<ShapeData>> shapes(n);
  auto shapeOf = [&](uint32_t c) -> ShapeData& {
    if (!shapes[c]) {
      const double diag = 2 * length(frames[c].half_extents);
      shapes[c] = std::make_unique<ShapeData>(model, c, frames[c], options.max_sample_points,
                                              3 * options.shape_tolerance * diag);
    }
    return *shapes[c];
  };
  std::vector<uint32_t> reps;  // sorted by longest half-extent (appended in that order)
  uint64_t checks = 0;
  for (uint32_t c : order) {
    const Component& comp = model.components[c];
    const Vec3& hc = frames[c].half_extents;
    const double lower = hc[0] - options.extent_tolerance * hc[0];
    auto first = std::lower_bound(reps.begin(), reps.end(), lower,
                                  [&](uint32_t r, double v) { return longest(r) < v; });
    bool matched = false;
    for (auto it = first; it != reps.end(); ++it) {
      const uint32_t r = *it;
      if ((++checks & 255) == 0 && deadline.expired()) return expired();
      if (sets.find(r) == sets.find(c)) continue;
      const Component& rep = model.components[r];
      const Vec3& hr = frames[r].half_extents;
      if (!extentsCompatible(hc, hr, options.extent_tolerance)) continue;
      if (!countsAndAreaCompatible(comp, rep, options)) continue;
      ++graph.candidate_pairs;
      ++graph.shape_tests;
      if ((graph.shape_tests & 15) == 0 && deadline.expired()) return expired();
      const bool certified = copiesCertainlyFit(c, r, hc, hr);
      graph.certified_copies += certified;
      const Alignment alignment = certified
                                      ? Alignment::kCongruent
                                      : shapesAlign(shapeOf(c), shapeOf(r), hc, hr, options);
      graph.mirror_images += alignment == Alignment::kMirrorImage;
      if (alignment == Alignment::kCongruent) {
        sets.unite(c, r);
        edges.push_back({std::min(c, r), std::max(c, r)});
        matched = true;
      }
    }
    if (!matched) {
      reps.push_back(c);
    } else {
      shapes[c].reset();  // never queried again: only representatives are
    }
  }
  if (deadline.expired()) return expired();
  graph.component_class.assign(n, UINT32_MAX);
  std::vector<uint32_t> root_class(n, UINT32_MAX);
  for (uint32_t c = 0; c < n; ++c) {
    const uint32_t root = sets.find(c);
    if (root_class[root] == UINT32_MAX) {
      root_class[root] = static_cast<uint32_t>(graph.classes.size());
      graph.classes.emplace_back();
    }
    graph.component_class[c] = root_class[root];
    graph.classes[root_class[root]].push_back(c);
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  graph.edges = std::move(edges);
  return graph;
}

}  // namespace bwthumb::engine
