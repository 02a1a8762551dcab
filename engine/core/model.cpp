// SPDX-License-Identifier: GPL-3.0-or-later
// Welding, connected components, normalisation (§5.1) and oriented bounding boxes.
#include "bwthumb/core/model.h"

#include "bands.h"
#include "disjoint_sets.h"
#include "flat_index.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <numeric>

namespace bwthumb::engine {

namespace {


struct ExactKey {
  uint32_t instance, x, y, z;  // float bit patterns
  bool operator==(const ExactKey&) const = default;
};
struct ExactHash {
  uint64_t operator()(const ExactKey& k) const {
    return mix64((static_cast<uint64_t>(k.x) << 32 | k.y) ^ mix64(static_cast<uint64_t>(k.z) << 32 | k.instance));
  }
};

// Symmetric 3x3 eigen-decomposition by cyclic Jacobi rotations. Columns of `vectors` are the
// eigenvectors.
void jacobiEigen(double a[3][3], double values[3], double vectors[3][3]) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) vectors[i][j] = i == j ? 1.0 : 0.0;
  for (int sweep = 0; sweep < 50; ++sweep) {
    double off = std::abs(a[0][1]) + std::abs(a[0][2]) + std::abs(a[1][2]);
    if (off < 1e-300) break;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        if (std::abs(a[p][q]) < 1e-300) continue;
        double theta = (a[q][q] - a[p][p]) / (2 * a[p][q]);
        double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1));
        double c = 1 / std::sqrt(t * t + 1), s = t * c;
        for (int k = 0; k < 3; ++k) {
          double akp = a[k][p], akq = a[k][q];
          a[k][p] = c * akp - s * akq;
          a[k][q] = s * akp + c * akq;
        }
        for (int k = 0; k < 3; ++k) {
          double apk = a[p][k], aqk = a[q][k];
          a[p][k] = c * apk - s * aqk;
          a[q][k] = s * apk + c * aqk;
        }
        for (int k = 0; k < 3; ++k) {
          double vkp = vectors[k][p], vkq = vectors[k][q];
          vectors[k][p] = c * vkp - s * vkq;
          vectors[k][q] = s * vkp + c * vkq;
        }
      }
  }
  for (int i = 0; i < 3; ++i) values[i] = a[i][i];
}

// The box of the extents [lo, hi] along `axes`: axes sorted by decreasing extent, then the frame
// made right-handed.
Obb boxOnAxes(const Vec3& lo, const Vec3& hi, const std::array<Vec3, 3>& axes) {
  Obb box;
  Vec3 mid = (lo + hi) * 0.5;
  box.center = axes[0] * mid.x + axes[1] * mid.y + axes[2] * mid.z;
  box.axes = axes;
  box.half_extents = (hi - lo) * 0.5;
  std::array<int, 3> order{0, 1, 2};
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return box.half_extents[a] > box.half_extents[b]; });
  Obb sorted = box;
  for (int k = 0; k < 3; ++k) {
    sorted.axes[k] = box.axes[order[k]];
    sorted.half_extents[k] = box.half_extents[order[k]];
  }
  if (dot(cross(sorted.axes[0], sorted.axes[1]), sorted.axes[2]) < 0) sorted.axes[2] = -sorted.axes[2];
  return sorted;
}

// The points' boxes along two frames, `a` and `b`, in one pass over them.
std::array<Obb, 2> fitToAxes(const std::vector<Vec3>& points, const std::array<Vec3, 3>& a,
                             const std::array<Vec3, 3>& b) {
  Vec3 lo_a{1e300, 1e300, 1e300}, hi_a{-1e300, -1e300, -1e300}, lo_b = lo_a, hi_b = hi_a;
  for (const Vec3& p : points)
    for (int k = 0; k < 3; ++k) {
      const double da = dot(p, a[k]), db = dot(p, b[k]);
      lo_a[k] = std::min(lo_a[k], da);
      hi_a[k] = std::max(hi_a[k], da);
      lo_b[k] = std::min(lo_b[k], db);
      hi_b[k] = std::max(hi_b[k], db);
    }
  return {boxOnAxes(lo_a, hi_a, a), boxOnAxes(lo_b, hi_b, b)};
}

double obbMeasure(const Obb& b, double eps) {
  return (b.half_extents.x + eps) * (b.half_extents.y + eps) * (b.half_extents.z + eps);
}

// computeObb of `points`, whose sum (in order) is `sum`.
Obb obbOf(const std::vector<Vec3>& points, const Vec3& sum) {
  if (points.empty()) return Obb{};
  const Vec3 mean = sum / static_cast<double>(points.size());
  double cov[3][3] = {};
  for (const Vec3& p : points) {
    Vec3 d = p - mean;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) cov[i][j] += d[i] * d[j];
  }
  double values[3], vec[3][3];
  jacobiEigen(cov, values, vec);
  std::array<Vec3, 3> pca{Vec3{vec[0][0], vec[1][0], vec[2][0]}, Vec3{vec[0][1], vec[1][1], vec[2][1]},
                          Vec3{vec[0][2], vec[1][2], vec[2][2]}};
  for (auto& a : pca) a = normalize(a);
  const auto [by_pca, by_axes] =
      fitToAxes(points, pca, {Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, 0, 1}});
  double eps = 1e-6 * (by_axes.half_extents.x + by_axes.half_extents.y + by_axes.half_extents.z + 1e-30);
  // Prefer the axis-aligned frame on ties: CAD parts are usually modelled aligned.
  return obbMeasure(by_pca, eps) < obbMeasure(by_axes, eps) * (1 - 1e-6) ? by_pca : by_axes;
}

}  // namespace

Obb computeObb(const std::vector<Vec3>& points) {
  Vec3 sum;
  for (const Vec3& p : points) sum += p;
  return obbOf(points, sum);
}

namespace {

// The steps of buildModel, in order (D-model-1, D-model-2). Each is a free function over the model
// being built; buildModel only strings them together.

Error deadlineInWeld() {
  return makeError(ErrorCode::kDeadlineExceeded,
                   "the thumbnail was not finished within the deadline",
                   "deadline passed in stage weld");
}

// The soup's world-space bounds, from the bounds of its distinct positions (every corner is
// bit-identical to one of them): kInvalidGeometry for non-finite positions or zero extent.
Result<Aabb> checkWorldBounds(const Aabb& world, bool finite) {
  if (!finite)
    return makeError(ErrorCode::kInvalidGeometry, "the model has non-finite vertex positions");
  const Vec3 extent = world.extent();
  const double longest = std::max({extent.x, extent.y, extent.z});
  if (!(longest > 0) || !std::isfinite(longest))
    return makeError(ErrorCode::kInvalidGeometry, "the model's bounds have zero extent");
  return world;
}

// The weld grid over the world bounds: cells at least 4*tol wide and at most 2^20 per axis, so
// that a cell (with one cell of margin on each side) packs into a 64-bit key.
struct WeldGrid {
  Aabb world;
  double tol = 0, tol2 = 0, cell = 0, inv_cell = 0;
  uint64_t cells[3] = {0, 0, 0};

  WeldGrid(const Aabb& bounds, double weld_tolerance) : world(bounds) {
    tol = std::max(weld_tolerance * world.diagonal(), 1e-30);
    tol2 = tol * tol;
    const Vec3 world_extent = world.extent();
    cell = std::max({4 * tol, world_extent.x / (1 << 20), world_extent.y / (1 << 20),
                     world_extent.z / (1 << 20)});
    inv_cell = 1.0 / cell;
    for (int k = 0; k < 3; ++k) cells[k] = static_cast<uint64_t>(world_extent[k] * inv_cell) + 3;
  }
  uint64_t keyOf(int64_t x, int64_t y, int64_t z) const {
    return (static_cast<uint64_t>(x + 1) * cells[1] + static_cast<uint64_t>(y + 1)) * cells[2] +
           static_cast<uint64_t>(z + 1);
  }
};

// Weld grid cell -> its latest welded vertex (the head of the cell's list): open addressing with
// linear probing, load <= 1/2 (sized for `max_cells`, never grows), and beside it a filter of one
// bit per hashed cell (16 bits per expected cell, at most 512 KiB) that rules out most empty cells
// without a probe into the table (a neighbour cell of a point is usually empty, and the table of a
// large instance is larger than the cache). Not thread-safe.
class CellTable {
 public:
  struct Lookup {
    uint32_t head = UINT32_MAX;  // UINT32_MAX: the cell is empty
    uint64_t hash = 0;
    size_t slot =
        SIZE_MAX;  // the cell's slot, or the free slot it would take; SIZE_MAX: not probed
  };

  // `cell_of_vertex`: the cell key of every welded vertex (the table stores only vertex ids and 32
  // bits of the key's hash; a match is confirmed there).
  CellTable(size_t max_cells, const std::vector<uint64_t>& cell_of_vertex)
      : cell_of_(cell_of_vertex) {
    size_t capacity = 64;
    while (capacity < 2 * max_cells) capacity *= 2;
    slots_.assign(capacity, Slot{});
    mask_ = capacity - 1;
    filter_bits_log2_ = 12;
    while (filter_bits_log2_ < 22 && (size_t{1} << filter_bits_log2_) < 16 * max_cells)
      ++filter_bits_log2_;
    filter_.assign((size_t{1} << filter_bits_log2_) / 64, 0);
  }

  Lookup lookup(uint64_t key) const {
    Lookup r;
    r.hash = mix64(key);
    const uint64_t bit = r.hash >> (64 - filter_bits_log2_);
    if ((filter_[bit >> 6] >> (bit & 63) & 1) == 0) return r;
    const auto check = static_cast<uint32_t>(r.hash >> 32);
    for (size_t i = r.hash & mask_;; i = (i + 1) & mask_) {
      const Slot& s = slots_[i];
      if (s.head == UINT32_MAX || (s.check == check && cell_of_[s.head] == key)) {
        r.head = s.head;
        r.slot = i;
        return r;
      }
    }
  }

  // Starts loading the table slot (and filter word) that a later lookup or setHead of `key` reads
  // first: the cells of consecutive positions are far apart in the table.
  void prefetch(uint64_t key) const {
    const uint64_t hash = mix64(key);
    const uint64_t bit = hash >> (64 - filter_bits_log2_);
    __builtin_prefetch(&filter_[bit >> 6]);
    __builtin_prefetch(&slots_[hash & mask_], 1);
  }

  // Makes `head` the head of the cell of `at` (a lookup done after the last setHead).
  void setHead(const Lookup& at, uint32_t head) {
    size_t i = at.slot;
    if (i == SIZE_MAX) {
      i = at.hash & mask_;
      while (slots_[i].head != UINT32_MAX) i = (i + 1) & mask_;
    }
    slots_[i] = {head, static_cast<uint32_t>(at.hash >> 32)};
    const uint64_t bit = at.hash >> (64 - filter_bits_log2_);
    filter_[bit >> 6] |= uint64_t{1} << (bit & 63);
  }

 private:
  struct Slot {
    uint32_t head = UINT32_MAX;
    uint32_t check = 0;
  };
  const std::vector<uint64_t>& cell_of_;
  std::vector<Slot> slots_;
  std::vector<uint64_t> filter_;
  size_t mask_ = 0;
  int filter_bits_log2_ = 12;
};

// Welded vertices of a group of consecutive instances, numbered from 0 within the group, the
// distinct positions of each of its instances, and the scratch tables of one instance.
struct WeldGroup {
  std::vector<Vec3f> welded_normalised;  // the model's vertex of each welded vertex (D-model-2)
  // Per welded vertex of the instance being welded (instance-local ids): its world position, the
  // previous vertex in its cell and its cell key.
  std::vector<Vec3> welded_world;
  std::vector<uint32_t> next_in_cell;
  std::vector<uint64_t> welded_cell;
  // The first corner of each distinct position, instance after instance; the group's r-th
  // instance has those in [run_distinct[r], run_distinct[r + 1]).
  std::vector<uint32_t> distinct_corner;
  std::vector<size_t> run_distinct{0};
  std::vector<uint32_t> distinct_to_welded;
  std::vector<uint32_t> id_distinct;  // loader vertex id - id_lo -> distinct position
  Aabb bounds;                        // of the distinct positions
  bool finite = true;                 // every distinct position is finite
};

// The bit-identical corners of triangles [run_begin, run_end), one mesh instance: appends the
// first corner of each distinct position to g.distinct_corner (and a run to g.run_distinct),
// extends g.bounds by them, and writes `corner_vertex` of those corners (the instance's distinct
// position). False when the deadline expired.
bool findDistinctPositions(const MeshSoup& soup, size_t run_begin, size_t run_end,
                           const Deadline& deadline, WeldGroup& g,
                           std::vector<uint32_t>& corner_vertex) {
  const uint32_t inst = soup.triangles[run_begin].instance;
  const size_t c_begin = 3 * run_begin, c_end = 3 * run_end;
  const size_t first = g.distinct_corner.size();
  // Indexed primitives flattened into the soup: with the loader's vertex ids, corners of one
  // accessor vertex are found by a direct table over the instance's id range; otherwise by hashing
  // the position bits.
  if (deadline.expired()) return false;
  uint32_t id_lo = UINT32_MAX, id_hi = 0;
  if (soup.corner_ids.size() == soup.positions.size())
    for (size_t c = c_begin; c < c_end; ++c) {
      id_lo = std::min(id_lo, soup.corner_ids[c]);
      id_hi = std::max(id_hi, soup.corner_ids[c]);
    }
  if (id_lo <= id_hi && id_hi - id_lo < 4 * (c_end - c_begin)) {
    g.id_distinct.assign(static_cast<size_t>(id_hi - id_lo) + 1, UINT32_MAX);
    for (size_t c = c_begin; c < c_end; ++c) {
      uint32_t& d = g.id_distinct[soup.corner_ids[c] - id_lo];
      if (d == UINT32_MAX) {
        d = static_cast<uint32_t>(g.distinct_corner.size() - first);
        g.distinct_corner.push_back(static_cast<uint32_t>(c));
      }
      corner_vertex[c] = d;
    }
  } else {
    // Sized for about 6 corners per distinct position (closed indexed meshes); grows when needed.
    FlatIndex<ExactKey, ExactHash> exact((c_end - c_begin) / 6 + 16);
    for (size_t c = c_begin; c < c_end; ++c) {
      if ((c & 0xFFFF) == 0xFFFF && deadline.expired()) return false;
      const Vec3f& p = soup.positions[c];
      const ExactKey key{inst, std::bit_cast<uint32_t>(p.x), std::bit_cast<uint32_t>(p.y),
                         std::bit_cast<uint32_t>(p.z)};
      bool inserted = false;
      corner_vertex[c] = exact.findOrInsert(
          key, static_cast<uint32_t>(g.distinct_corner.size() - first), &inserted);
      if (inserted) g.distinct_corner.push_back(static_cast<uint32_t>(c));
    }
  }
  for (size_t d = first; d < g.distinct_corner.size(); ++d) {
    const Vec3 p = soup.positions[g.distinct_corner[d]].toDouble();
    g.finite = g.finite && isFinite(p);
    g.bounds.extend(p);
  }
  g.run_distinct.push_back(g.distinct_corner.size());
  return true;
}

// What the weld's second pass needs besides the grid: the normalisation (D-model-2) and the
// degenerate-triangle threshold.
struct WeldFrame {
  Vec3 center;
  double scale = 1;
  double min_area2 = 0;  // twice the smallest kept area, normalised
};
// corner_vertex of a degenerate triangle's first corner.
constexpr uint32_t kDroppedTriangle = UINT32_MAX;

// Welds the distinct positions of the group's `run`-th instance, triangles [run_begin, run_end),
// into `g` (world and normalised positions) and rewrites `corner_vertex` of its corners from
// distinct positions to welded vertices (group-local ids). Step 3, drop degenerates, happens here
// too: a triangle whose welded corners coincide or whose normalised area is not above
// frame.min_area2 / 2 gets kDroppedTriangle as its first corner.
void weldDistinctPositions(const MeshSoup& soup, const WeldGrid& grid, const WeldFrame& frame,
                           size_t run, size_t run_begin, size_t run_end, WeldGroup& g,
                           std::vector<uint32_t>& corner_vertex) {
  const size_t c_begin = 3 * run_begin, c_end = 3 * run_end;
  const uint32_t* distinct_corner = g.distinct_corner.data() + g.run_distinct[run];
  const size_t distinct = g.run_distinct[run + 1] - g.run_distinct[run];
  // Then the distinct positions on a grid of cells at least 4*tol wide: a point within tol of p
  // lies in p's cell or, on each axis where p is closer than tol to a face, in the neighbour
  // beyond that face (on average 3.4 cells probed, not 8). Only welded vertices enter the grid;
  // CellTable's filter answers most probes of empty cells without touching the table.
  // The instance's welded vertices: world position, previous vertex in its cell and cell key by
  // instance-local id (scratch reused by the group's next instance), normalised position by
  // group-local id, `base` + the local id.
  const auto base = static_cast<uint32_t>(g.welded_normalised.size());
  g.welded_world.clear();
  g.next_in_cell.clear();
  g.welded_cell.clear();
  g.welded_world.reserve(distinct);
  g.next_in_cell.reserve(distinct);
  g.welded_cell.reserve(distinct);
  if (base + distinct > g.welded_normalised.capacity())  // geometric growth over the instances
    g.welded_normalised.reserve(
        std::max<size_t>(base + distinct, 2 * g.welded_normalised.capacity()));
  CellTable cell_head(distinct, g.welded_cell);  // cell -> latest vertex (local id)
  g.distinct_to_welded.resize(distinct);
  // The cell of distinct position d and, per axis, the neighbour within tol of a face (-1, 0, 1).
  auto cellOf = [&](size_t d, int64_t c[3], int64_t near[3]) {
    const Vec3 p = soup.positions[distinct_corner[d]].toDouble();
    for (int k = 0; k < 3; ++k) {
      const double cell_coord = (p[k] - grid.world.lo[k]) * grid.inv_cell;
      c[k] = static_cast<int64_t>(std::floor(cell_coord));
      const double f =
          (cell_coord - static_cast<double>(c[k])) * grid.cell;  // offset in the cell, world units
      near[k] = f < grid.tol ? -1 : (grid.cell - f < grid.tol ? 1 : 0);
    }
    return p;
  };
  constexpr size_t kPrefetchAhead = 16;  // positions
  auto ownKey = [&](size_t d) {
    const Vec3 p = soup.positions[distinct_corner[d]].toDouble();
    int64_t c[3];
    for (int k = 0; k < 3; ++k)
      c[k] = static_cast<int64_t>(std::floor((p[k] - grid.world.lo[k]) * grid.inv_cell));
    return grid.keyOf(c[0], c[1], c[2]);
  };
  for (size_t d = 0; d < distinct; ++d) {
    if (d + kPrefetchAhead < distinct) cell_head.prefetch(ownKey(d + kPrefetchAhead));
    int64_t c[3], near[3];
    const Vec3 p = cellOf(d, c, near);
    uint32_t found = UINT32_MAX;
    const uint64_t own = grid.keyOf(c[0], c[1], c[2]);
    const CellTable::Lookup own_cell = cell_head.lookup(own);  // valid until the next insertion
    for (int k = 0; k < 8 && found == UINT32_MAX; ++k) {
      if (((k & 1) && !near[0]) || ((k & 2) && !near[1]) || ((k & 4) && !near[2])) continue;
      const uint32_t head = k == 0 ? own_cell.head
                                   : cell_head
                                         .lookup(grid.keyOf(c[0] + ((k & 1) ? near[0] : 0),
                                                            c[1] + ((k & 2) ? near[1] : 0),
                                                            c[2] + ((k & 4) ? near[2] : 0)))
                                         .head;
      for (uint32_t v = head; v != UINT32_MAX; v = g.next_in_cell[v]) {
        const Vec3 delta = g.welded_world[v] - p;
        if (dot(delta, delta) <= grid.tol2) {
          found = v;
          break;
        }
      }
    }
    if (found == UINT32_MAX) {
      found = static_cast<uint32_t>(g.welded_world.size());
      g.welded_world.push_back(p);
      g.welded_normalised.push_back(Vec3f::from((p - frame.center) * frame.scale));
      g.next_in_cell.push_back(own_cell.head);
      g.welded_cell.push_back(own);
      cell_head.setHead(own_cell, found);
    }
    g.distinct_to_welded[d] = base + found;
  }
  for (size_t c = c_begin; c < c_end; c += 3) {
    const std::array<uint32_t, 3> tri{g.distinct_to_welded[corner_vertex[c]],
                                      g.distinct_to_welded[corner_vertex[c + 1]],
                                      g.distinct_to_welded[corner_vertex[c + 2]]};
    bool keep = tri[0] != tri[1] && tri[1] != tri[2] && tri[0] != tri[2];
    if (keep) {
      const Vec3 a = g.welded_normalised[tri[0]].toDouble(),
                 b = g.welded_normalised[tri[1]].toDouble(),
                 d = g.welded_normalised[tri[2]].toDouble();
      const double area2 = length(cross(b - a, d - a));
      keep = area2 > frame.min_area2;
    }
    corner_vertex[c] = keep ? tri[0] : kDroppedTriangle;
    corner_vertex[c + 1] = tri[1];
    corner_vertex[c + 2] = tri[2];
  }
}

// The weld's output before normalisation: per group of instances its welded world positions, and
// per soup corner its welded vertex (group-local until collectModel offsets it).
struct Welded {
  std::vector<size_t> run_starts;  // first triangle of each instance run, plus the soup's count
  std::vector<size_t> group_first_run;  // first run of each group, plus the run count
  std::vector<WeldGroup> groups;
  std::vector<uint32_t> corner_vertex;
};

// Step 1, weld: within each mesh instance, bit-identical corners first, then distinct positions
// closer than tol. The soup groups triangles by instance, and welding never crosses instances, so
// the hash tables stay the size of one instance (mostly in cache). Instances are cut into
// contiguous groups of about equal triangle counts, welded on `options.threads` threads; each group
// numbers its welded vertices from 0 and the groups are concatenated in order (collectModel),
// which gives exactly the numbering of one pass over all instances. The world bounds, which the
// weld grid needs, are those of the distinct positions, found between the two passes (checked as
// checkWorldBounds). Fails with kDeadlineExceeded or kInvalidGeometry.
Result<Aabb> weldInstances(const MeshSoup& soup, const ModelOptions& options,
                           const Deadline& deadline, Welded* out) {
  const size_t tri_count = soup.triangles.size();
  out->corner_vertex.resize(soup.positions.size());
  std::vector<size_t>& run_starts = out->run_starts;
  for (size_t t = 0; t < tri_count; ++t)
    if (t == 0 || soup.triangles[t].instance != soup.triangles[t - 1].instance)
      run_starts.push_back(t);
  const size_t runs = run_starts.size();
  run_starts.push_back(tri_count);
  constexpr size_t kParallelWeldMinTriangles = 1u << 15;
  const int groups = tri_count >= kParallelWeldMinTriangles
                         ? std::min<int>(static_cast<int>(resolveThreads(options.threads)),
                                         static_cast<int>(std::min<size_t>(runs, 256)))
                         : 1;
  std::vector<size_t>& group_first_run = out->group_first_run;
  group_first_run.assign(static_cast<size_t>(groups) + 1, runs);
  group_first_run[0] = 0;
  for (int gi = 1, r = 0; gi < groups; ++gi) {
    const size_t target = tri_count * static_cast<size_t>(gi) / static_cast<size_t>(groups);
    while (static_cast<size_t>(r) < runs && run_starts[static_cast<size_t>(r)] < target) ++r;
    group_first_run[static_cast<size_t>(gi)] =
        std::max(group_first_run[static_cast<size_t>(gi) - 1], static_cast<size_t>(r));
  }
  out->groups.resize(static_cast<size_t>(groups));
  std::atomic<bool> weld_expired{false};
  forEachBand(groups, groups, [&](int gi, int, int) {
    const auto g = static_cast<size_t>(gi);
    for (size_t r = group_first_run[g]; r < group_first_run[g + 1]; ++r) {
      if (weld_expired.load(std::memory_order_relaxed) ||
          !findDistinctPositions(soup, run_starts[r], run_starts[r + 1], deadline, out->groups[g],
                                 out->corner_vertex)) {
        weld_expired.store(true, std::memory_order_relaxed);
        return;
      }
    }
  });
  if (weld_expired.load()) return deadlineInWeld();
  // The groups' bounds in group order, axis by axis: the same values, signed zeros included, as
  // one pass over the corners in soup order.
  Aabb bounds;
  bool finite = true;
  for (const WeldGroup& g : out->groups) {
    finite = finite && g.finite;
    for (int k = 0; k < 3; ++k) {
      bounds.lo[k] = std::min(bounds.lo[k], g.bounds.lo[k]);
      bounds.hi[k] = std::max(bounds.hi[k], g.bounds.hi[k]);
    }
  }
  auto world = checkWorldBounds(bounds, finite);
  if (!world) return world;
  if (deadline.expired()) return deadlineInWeld();
  const WeldGrid grid(*world, options.weld_tolerance);
  const Vec3 extent = world->extent();
  WeldFrame frame;
  frame.center = world->center();
  frame.scale = 2.0 / std::max({extent.x, extent.y, extent.z});
  frame.min_area2 = options.degenerate_area * 4.0;  // normalised diag^2 is ~4..12
  forEachBand(groups, groups, [&](int gi, int, int) {
    const auto g = static_cast<size_t>(gi);
    WeldGroup& group = out->groups[g];
    for (size_t r = group_first_run[g]; r < group_first_run[g + 1]; ++r)
      weldDistinctPositions(soup, grid, frame, r - group_first_run[g], run_starts[r],
                            run_starts[r + 1], group, out->corner_vertex);
    // Only the normalised vertices are kept: the scratch goes before the model is allocated.
    group.welded_world = {};
    group.next_in_cell = {};
    group.welded_cell = {};
    group.distinct_corner = {};
    group.distinct_to_welded = {};
    group.id_distinct = {};
  });
  return world;
}

// Steps 2 and 3, normalise (D-model-2) and drop degenerates, put together: concatenates the
// groups' normalised vertices in order into model->vertices and keeps the triangles that
// weldDistinctPositions did not drop, their corners offset by the vertices of the groups before;
// counts the others. Frees each group once copied. kEmptyScene when no triangle is left.
Status collectModel(Welded& welded, size_t tri_count, Model* model) {
  // The vertices first, freeing each group once copied, so that the groups and the triangles are
  // never held at once.
  std::vector<uint32_t> offsets;
  size_t count = 0;
  for (const WeldGroup& g : welded.groups) {
    offsets.push_back(static_cast<uint32_t>(count));
    count += g.welded_normalised.size();
  }
  if (welded.groups.size() == 1) {
    model->vertices = std::move(welded.groups[0].welded_normalised);
  } else {
    model->vertices.reserve(count);
    for (WeldGroup& g : welded.groups) {
      model->vertices.insert(model->vertices.end(), g.welded_normalised.begin(),
                             g.welded_normalised.end());
      g = {};
    }
  }
  welded.groups = {};
  model->triangles.reserve(tri_count);
  model->triangle_source.reserve(tri_count);
  const std::vector<uint32_t>& corner_vertex = welded.corner_vertex;
  for (size_t g = 0; g < offsets.size(); ++g) {
    const uint32_t offset = offsets[g];
    for (size_t t = welded.run_starts[welded.group_first_run[g]];
         t < welded.run_starts[welded.group_first_run[g + 1]]; ++t) {
      if (corner_vertex[3 * t] == kDroppedTriangle) {
        ++model->degenerate_dropped;
        continue;
      }
      model->triangles.push_back({corner_vertex[3 * t] + offset, corner_vertex[3 * t + 1] + offset,
                                  corner_vertex[3 * t + 2] + offset});
      model->triangle_source.push_back(static_cast<uint32_t>(t));
    }
  }
  if (model->triangles.empty())
    return makeError(ErrorCode::kEmptyScene, "every triangle of the model is degenerate");
  if (model->degenerate_dropped > 0)
    model->warnings.push_back(std::to_string(model->degenerate_dropped) +
                              " degenerate triangles dropped");
  return Ok{};
}

// Step 4, components (D-model-1): connected components by shared edges, numbered in order of
// their first triangle. Triangles incident to each vertex in CSR form (counting sort, linear and
// cache-friendly); at each vertex v the triangles around it are sorted by their other corners w > v
// (a hub of degree d costs d log d), and those sharing an edge (v, w) are united. False when the
// deadline expired.
// Triangles incident to each vertex in CSR form: those of vertex v are incident[start[v] ..
// start[v + 1]), ascending.
struct VertexTriangles {
  std::vector<uint32_t> start, incident;
};

bool findComponents(const MeshSoup& soup, const Deadline& deadline, Model* model,
                    VertexTriangles* csr) {
  const auto kept = static_cast<uint32_t>(model->triangles.size());
  DisjointSets sets(kept);
  {
    std::vector<uint32_t>& start = csr->start;
    start.assign(model->vertices.size() + 1, 0);
    for (const auto& tri : model->triangles)
      for (uint32_t v : tri) ++start[v + 1];
    std::partial_sum(start.begin(), start.end(), start.begin());
    std::vector<uint32_t>& incident = csr->incident;
    incident.resize(start.back());
    {
      std::vector<uint32_t> fill(start.begin(), start.end() - 1);
      for (uint32_t t = 0; t < kept; ++t)
        for (uint32_t v : model->triangles[t]) incident[fill[v]++] = t;
    }
    // Each edge (v, w), v < w, once at its lower endpoint v: the triangles around v as (w, t)
    // for their corners w > v, sorted, so that the triangles sharing (v, w) are adjacent and are
    // united in a chain. One pass over the incidence lists, each triangle read three times.
    std::vector<uint64_t> around;  // w << 32 | t
    constexpr size_t kGatherAhead = 24;  // incidences
    const auto vertex_count = static_cast<uint32_t>(model->vertices.size());
    for (uint32_t v = 0; v < vertex_count; ++v) {
      if ((v & 0xFFFF) == 0xFFFF && deadline.expired()) return false;
      if (start[v + 1] - start[v] < 2) continue;
      around.clear();
      for (uint32_t i = start[v]; i < start[v + 1]; ++i) {
        // The triangles around later vertices, ahead of their turn: in soup order they are
        // scattered over the triangle array.
        if (i + kGatherAhead < incident.size())
          __builtin_prefetch(&model->triangles[incident[i + kGatherAhead]]);
        const uint32_t t = incident[i];
        for (uint32_t w : model->triangles[t])
          if (w > v) around.push_back(uint64_t{w} << 32 | t);
      }
      if (around.size() <= 32) {
        for (size_t i = 1; i < around.size(); ++i) {  // insertion sort
          const uint64_t x = around[i];
          size_t j = i;
          for (; j > 0 && around[j - 1] > x; --j) around[j] = around[j - 1];
          around[j] = x;
        }
      } else {
        std::sort(around.begin(), around.end());
      }
      for (size_t i = 1; i < around.size(); ++i)
        if ((around[i] >> 32) == (around[i - 1] >> 32))
          sets.unite(static_cast<uint32_t>(around[i - 1]), static_cast<uint32_t>(around[i]));
    }
  }

  std::vector<uint32_t> root_to_component(kept, UINT32_MAX);
  model->triangle_component.resize(kept);
  for (uint32_t t = 0; t < kept; ++t) {
    uint32_t r = sets.find(t);
    if (root_to_component[r] == UINT32_MAX) {
      root_to_component[r] = static_cast<uint32_t>(model->components.size());
      Component comp;
      comp.instance = soup.triangles[model->triangle_source[t]].instance;
      comp.mesh = comp.instance < soup.instances.size() ? soup.instances[comp.instance].mesh : -1;
      model->components.push_back(std::move(comp));
    }
    const uint32_t ci = root_to_component[r];
    model->triangle_component[t] = ci;
    model->components[ci].triangles.push_back(t);
  }
  return true;
}

// Step 5, OBBs: per component its sorted vertex list, surface area, bounds and oriented bounding
// box (computeObb), all in normalised space. The vertex lists come out sorted and unique from one
// pass over the vertices in order and their incident triangles (no sort).
void measureComponents(const VertexTriangles& csr, Model* model) {
  {
    std::vector<uint32_t> listed_up_to(model->components.size(), UINT32_MAX);  // last vertex added
    const auto vertex_count = static_cast<uint32_t>(model->vertices.size());
    for (uint32_t v = 0; v < vertex_count; ++v)
      for (uint32_t i = csr.start[v]; i < csr.start[v + 1]; ++i) {
        const uint32_t ci = model->triangle_component[csr.incident[i]];
        if (listed_up_to[ci] != v) {
          listed_up_to[ci] = v;
          model->components[ci].vertices.push_back(v);
        }
      }
  }
  std::vector<Vec3> points;
  for (uint32_t ci = 0; ci < model->components.size(); ++ci) {
    Component& comp = model->components[ci];
    for (uint32_t t : comp.triangles) {
      const auto& tri = model->triangles[t];
      Vec3 a = model->vertices[tri[0]].toDouble(), b = model->vertices[tri[1]].toDouble(),
           c = model->vertices[tri[2]].toDouble();
      comp.area += 0.5 * length(cross(b - a, c - a));
    }
    points.clear();
    Vec3 sum;
    for (uint32_t v : comp.vertices) {
      points.push_back(model->vertices[v].toDouble());
      comp.bounds.extend(points.back());
      sum += points.back();
    }
    comp.obb = obbOf(points, sum);
  }
}

}  // namespace

Result<Model> buildModel(const MeshSoup& soup, const ModelOptions& options,
                         const Deadline& deadline) {
  const size_t tri_count = soup.triangles.size();
  if (tri_count == 0) return makeError(ErrorCode::kEmptyScene, "the scene contains no triangles");
  assert(soup.positions.size() == 3 * tri_count);
  Welded welded;
  auto world = weldInstances(soup, options, deadline, &welded);
  if (!world) return std::move(world).error();
  const Vec3 extent = world->extent();

  Model model;
  model.instances = soup.instances;
  model.world_center = world->center();
  model.world_scale = 2.0 / std::max({extent.x, extent.y, extent.z});
  if (auto st = collectModel(welded, tri_count, &model); !st) return std::move(st).error();
  welded = {};
  VertexTriangles csr;
  if (!findComponents(soup, deadline, &model, &csr)) return deadlineInWeld();
  measureComponents(csr, &model);
  return model;
}

std::vector<uint32_t> enclosingShells(const MeshSoup& soup) {
  const size_t n = soup.instances.size();
  if (n < 2 || soup.positions.size() != 3 * soup.triangles.size()) return {};
  std::vector<Aabb> box(n);
  for (size_t t = 0; t < soup.triangles.size(); ++t) {
    const uint32_t i = soup.triangles[t].instance;
    if (i >= n) return {};
    for (int k = 0; k < 3; ++k) box[i].extend(soup.positions[3 * t + k].toDouble());
  }
  std::vector<double> inward(n, 0.0), total(n, 0.0);
  for (size_t t = 0; t < soup.triangles.size(); ++t) {
    const uint32_t i = soup.triangles[t].instance;
    const Vec3 a = soup.positions[3 * t].toDouble(), b = soup.positions[3 * t + 1].toDouble(),
               c = soup.positions[3 * t + 2].toDouble();
    const Vec3 normal = cross(b - a, c - a);  // length = 2 * area
    const double area = length(normal);
    if (!(area > 0) || !std::isfinite(area)) continue;
    total[i] += area;
    if (dot(normal, box[i].center() - (a + b + c) * (1.0 / 3.0)) > 0) inward[i] += area;
  }
  std::vector<uint32_t> shells;
  for (uint32_t i = 0; i < n; ++i) {
    if (box[i].empty() || !(total[i] > 0) || inward[i] < kEnclosingInwardShare * total[i]) continue;
    // Encloses the rest: at least kEnclosingCornerShare of the other triangles' corners lie in
    // the shell's box (VC: a few ground triangles reach 2% beyond its sky box).
    uint64_t inside = 0, others = 0;
    for (size_t t = 0; t < soup.triangles.size(); ++t) {
      if (soup.triangles[t].instance == i) continue;
      for (int k = 0; k < 3; ++k) {
        const Vec3 p = soup.positions[3 * t + k].toDouble();
        ++others;
        inside += p.x >= box[i].lo.x && p.y >= box[i].lo.y && p.z >= box[i].lo.z && p.x <= box[i].hi.x &&
                  p.y <= box[i].hi.y && p.z <= box[i].hi.z;
      }
    }
    const bool contains = others > 0 && inside >= kEnclosingCornerShare * static_cast<double>(others);
    if (contains) shells.push_back(i);
  }
  return shells;
}

void removeInstanceTriangles(MeshSoup* soup, const std::vector<uint32_t>& instances) {
  if (instances.empty()) return;
  std::vector<uint8_t> drop(soup->instances.size(), 0);
  for (uint32_t i : instances)
    if (i < drop.size()) drop[i] = 1;
  const bool ids = soup->corner_ids.size() == soup->positions.size();
  size_t out = 0;
  for (size_t t = 0; t < soup->triangles.size(); ++t) {
    const uint32_t inst = soup->triangles[t].instance;
    if (inst < drop.size() && drop[inst]) continue;
    soup->triangles[out] = soup->triangles[t];
    for (int k = 0; k < 3; ++k) {
      soup->positions[3 * out + k] = soup->positions[3 * t + k];
      if (ids) soup->corner_ids[3 * out + k] = soup->corner_ids[3 * t + k];
    }
    ++out;
  }
  soup->triangles.resize(out);
  soup->positions.resize(3 * out);
  if (ids) soup->corner_ids.resize(3 * out);
}

}  // namespace bwthumb::engine
