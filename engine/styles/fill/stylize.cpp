// SPDX-License-Identifier: GPL-3.0-or-later
// The fill style's pipeline (§4 Fig. 4): segments, per-segment volume and analysis, ranking,
// generation and clipping, meshing, decimation (meshoptimizer), back to the input's coordinates.
#include <meshoptimizer.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <numeric>

#include "bwthumb/styles/fill/fill.h"
#include "styles/fill/fill_internal.h"

namespace bwthumb::engine::fill {

std::string_view patternName(Pattern pattern) {
  switch (pattern) {
    case Pattern::kParallelPlanes: return "parallel_planes";
    case Pattern::kCrossedPlanes: return "crossed_planes";
    case Pattern::kRings: return "rings";
    case Pattern::kTubes: return "tubes";
    case Pattern::kSplines: return "splines";
    case Pattern::kSpirals: return "spirals";
    case Pattern::kVoronoi: return "voronoi";
    case Pattern::kBranches: return "branches";
  }
  return "crossed_planes";
}

std::optional<Pattern> patternByName(std::string_view name) {
  for (Pattern p : kAllPatterns)
    if (patternName(p) == name) return p;
  return std::nullopt;
}

std::string_view primitiveName(Primitive primitive) {
  switch (primitive) {
    case Primitive::kPlane: return "plane";
    case Primitive::kSphere: return "sphere";
    case Primitive::kCylinder: return "cylinder";
    case Primitive::kCone: return "cone";
  }
  return "plane";
}

std::string_view shapeClassName(ShapeClass shape) {
  switch (shape) {
    case ShapeClass::kBox: return "box";
    case ShapeClass::kEllipsoid: return "ellipsoid";
    case ShapeClass::kCylinder: return "cylinder";
    case ShapeClass::kCone: return "cone";
    case ShapeClass::kIrregular: return "irregular";
  }
  return "irregular";
}

std::string validate(const FillOptions& o) {
  auto bad = [](double v, double lo, double hi) { return !(v >= lo && v <= hi); };
  if (bad(o.thickness, 0, 0.5)) return "thickness must be in [0, 0.5]";
  if (bad(o.spacing, 0, 1)) return "spacing must be in [0, 1]";
  if (bad(o.epsilon, 0, 0.5)) return "epsilon must be in [0, 0.5]";
  if (o.resolution < 16 || o.resolution > 512) return "resolution must be in [16, 512]";
  if (bad(o.min_wall, 0, 0.1)) return "min_wall must be in [0, 0.1]";
  if (bad(o.min_segment_share, 0, 1)) return "min_segment_share must be in [0, 1]";
  if (o.max_segments < 1 || o.max_segments > 1024) return "max_segments must be in [1, 1024]";
  if (o.max_triangles_per_segment < 100) return "max_triangles_per_segment must be at least 100";
  if (o.ransac_samples > 200000) return "ransac_samples must be at most 200000";
  if (o.threads > 1024) return "threads must be at most 1024";
  if (o.band_voxels > 64) return "band_voxels must be at most 64";
  return {};
}

namespace {

using detail::Box3i;
using detail::Field;
using detail::RawMesh;
using detail::SegmentGeometry;
using detail::SegmentVolume;

// Accumulates wall time per named stage, in first-use order.
class Stopwatch {
 public:
  explicit Stopwatch(std::vector<Timing>* timings) : timings_(timings) {}
  void lap(const char* stage) {
    const auto now = std::chrono::steady_clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - last_).count();
    const double cpu = cpuMs();
    const double cpu_ms = cpu - last_cpu_;
    last_ = now;
    last_cpu_ = cpu;
    for (auto& t : *timings_)
      if (t.stage == stage) {
        t.ms += ms;
        t.cpu_ms += cpu_ms;
        return;
      }
    timings_->push_back({stage, ms, cpu_ms});
  }

 private:
  static double cpuMs() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
  }
  std::vector<Timing>* timings_;
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
  double last_cpu_ = cpuMs();
};

uint64_t mix(uint64_t a, uint64_t b) {
  uint64_t x = a ^ (b + 0x9E3779B97F4A7C15ull + (a << 6) + (a >> 2));
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 29;
  return x;
}

Error deadlineError(const char* stage) {
  return makeError(ErrorCode::kDeadlineExceeded, "the deadline passed",
                   std::string("fill: deadline before ") + stage);
}

// §4 "segments": connected components (D-fill-7). Components that are tiny (area share below
// min_segment_share or longest OBB side under 4 voxels) and those beyond max_segments (by
// descending area) are merged into the nearest kept segment (distance between box centres).
std::vector<std::vector<uint32_t>> buildSegments(const Model& model, const FillOptions& o,
                                                 double h) {
  const size_t n = model.components.size();
  double total_area = 0;
  for (const auto& c : model.components) total_area += c.area;
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    return model.components[a].area > model.components[b].area;
  });
  std::vector<char> kept(n, 0);
  uint32_t kept_count = 0;
  for (uint32_t c : order) {
    const auto& comp = model.components[c];
    const double longest = 2.0 * comp.obb.half_extents[0];
    const bool tiny = comp.area < o.min_segment_share * total_area || longest < 4.0 * h;
    if (!tiny && kept_count < o.max_segments) {
      kept[c] = 1;
      ++kept_count;
    }
  }
  if (kept_count == 0 && n > 0) kept[order[0]] = 1;
  std::vector<std::vector<uint32_t>> segments;
  std::vector<int> segment_of(n, -1);
  for (uint32_t c = 0; c < n; ++c)
    if (kept[c]) {
      segment_of[c] = static_cast<int>(segments.size());
      segments.push_back({c});
    }
  for (uint32_t c = 0; c < n; ++c) {
    if (kept[c]) continue;
    const Vec3 centre = model.components[c].bounds.center();
    double best = 1e300;
    int target = 0;
    for (uint32_t k = 0; k < n; ++k) {
      if (!kept[k]) continue;
      const double d = length(model.components[k].bounds.center() - centre);
      if (d < best) {
        best = d;
        target = segment_of[k];
      }
    }
    segments[static_cast<size_t>(target)].push_back(c);
  }
  for (auto& s : segments) std::sort(s.begin(), s.end());
  return segments;
}

// The segment's triangles, each component wound outward by its signed volume (D-fill-1).
SegmentGeometry geometryOf(const Model& model, const std::vector<uint32_t>& components) {
  SegmentGeometry g;
  std::vector<uint32_t> remap(model.vertices.size(), UINT32_MAX);
  for (uint32_t c : components) {
    const auto& comp = model.components[c];
    double volume = 0;
    for (uint32_t t : comp.triangles) {
      const auto& tri = model.triangles[t];
      volume += dot(model.vertices[tri[0]].toDouble(),
                    cross(model.vertices[tri[1]].toDouble(), model.vertices[tri[2]].toDouble()));
    }
    for (uint32_t t : comp.triangles) {
      std::array<uint32_t, 3> tri = model.triangles[t];
      for (auto& v : tri) {
        if (remap[v] == UINT32_MAX) {
          remap[v] = static_cast<uint32_t>(g.vertices.size());
          g.vertices.push_back(model.vertices[v]);
          g.bounds.extend(model.vertices[v].toDouble());
        }
        v = remap[v];
      }
      if (volume < 0) std::swap(tri[1], tri[2]);
      g.triangles.push_back(tri);
    }
  }
  return g;
}

// D-fill-12: the segment's triangles as OpenVDB's distance field reads them. Its cost is mostly
// the voxelisation of every triangle (a flood over the voxels near it), so triangles much smaller
// than a voxel cost without changing the field: they are simplified (meshoptimizer, borders
// locked) while the surface moves by at most kDistanceGeometryError voxels by meshoptimizer's
// error measure, far below the half voxel that the output's own decimation allows. The inside
// vote and RANSAC keep the original triangles.
constexpr double kDistanceGeometryError = 0.25;  // voxels
constexpr size_t kDistanceGeometryMinTriangles = 512;

SegmentGeometry distanceGeometry(const SegmentGeometry& g, double h) {
  if (g.triangles.size() < kDistanceGeometryMinTriangles) return g;
  std::vector<uint32_t> indices;
  indices.reserve(g.triangles.size() * 3);
  for (const auto& t : g.triangles) indices.insert(indices.end(), t.begin(), t.end());
  const Vec3 e = g.bounds.extent();
  const double extent = std::max({e.x, e.y, e.z, h});
  std::vector<uint32_t> out(indices.size());
  const size_t count = meshopt_simplify(out.data(), indices.data(), indices.size(), &g.vertices[0].x,
                                        g.vertices.size(), sizeof(Vec3f), 0,
                                        static_cast<float>(kDistanceGeometryError * h / extent),
                                        meshopt_SimplifyLockBorder, nullptr);
  if (count == 0 || count >= indices.size()) return g;
  SegmentGeometry r;
  r.bounds = g.bounds;
  r.vertices = g.vertices;  // unreferenced vertices are harmless to the distance field
  r.triangles.reserve(count / 3);
  for (size_t i = 0; i + 2 < count; i += 3) r.triangles.push_back({out[i], out[i + 1], out[i + 2]});
  return r;
}

Box3i boxAround(const Aabb& bounds, double h, int margin) {
  Box3i b;
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = static_cast<int>(std::floor(bounds.lo[a] / h)) - margin;
    b.hi[a] = static_cast<int>(std::ceil(bounds.hi[a] / h)) + margin + 1;
  }
  return b;
}

// Every undirected edge used by exactly two triangles, in opposite directions (closed, manifold
// along edges, consistently oriented).
bool closedManifold(const std::vector<std::array<uint32_t, 3>>& triangles) {
  std::vector<uint64_t> directed;
  directed.reserve(triangles.size() * 3);
  for (const auto& t : triangles)
    for (int e = 0; e < 3; ++e)
      directed.push_back(uint64_t{t[static_cast<size_t>(e)]} << 32 | t[static_cast<size_t>((e + 1) % 3)]);
  std::sort(directed.begin(), directed.end());
  for (size_t i = 0; i < directed.size(); ++i) {
    if (i > 0 && directed[i] == directed[i - 1]) return false;  // a directed edge twice
    const uint64_t reverse = (directed[i] << 32) | (directed[i] >> 32);
    if (!std::binary_search(directed.begin(), directed.end(), reverse)) return false;
  }
  return true;
}

// to_error: collapse until the error bound alone stops it (max_triangles is then only a cap
// checked by a second pass); otherwise meshoptimizer stops at max_triangles.
RawMesh simplify(const RawMesh& in, uint32_t max_triangles, double max_error, bool to_error) {
  std::vector<uint32_t> indices;
  indices.reserve(in.triangles.size() * 3);
  for (const auto& t : in.triangles) indices.insert(indices.end(), t.begin(), t.end());
  Aabb box;
  for (const auto& v : in.vertices) box.extend(v.toDouble());
  const double extent = std::max({box.extent().x, box.extent().y, box.extent().z, max_error});
  std::vector<uint32_t> out(indices.size());
  const size_t cap = std::min<size_t>(indices.size(), size_t{max_triangles} * 3);
  const size_t target = to_error ? 0 : cap;
  float error = 0;
  const size_t count = meshopt_simplify(out.data(), indices.data(), indices.size(),
                                        &in.vertices[0].x, in.vertices.size(), sizeof(Vec3f),
                                        target, static_cast<float>(max_error / extent), 0, &error);
  out.resize(count);
  std::vector<Vec3f> vertices(in.vertices.size());
  const size_t unique = meshopt_optimizeVertexFetch(vertices.data(), out.data(), out.size(),
                                                    in.vertices.data(), in.vertices.size(),
                                                    sizeof(Vec3f));
  vertices.resize(unique);
  RawMesh r;
  r.vertices = std::move(vertices);
  for (size_t i = 0; i + 2 < out.size(); i += 3) r.triangles.push_back({out[i], out[i + 1], out[i + 2]});
  return r;
}

// Decimates to at most max_triangles while no vertex moves more than half a voxel (meshoptimizer
// collapses edges onto existing vertices, so the vertices stay a subset of the input's). Edge
// collapses can zip two nearby sheets into a non-manifold edge (seen on thin tube and Voronoi
// walls): the result must stay closed and manifold when the input was, else a quarter-voxel bound is
// tried, else the undecimated mesh is kept (D-fill-9).
RawMesh decimate(const RawMesh& in, uint32_t max_triangles, double h, bool to_error = false) {
  if (in.triangles.empty()) return in;
  const bool was_manifold = closedManifold(in.triangles);
  for (double bound : {0.5 * h, 0.25 * h}) {
    RawMesh r = simplify(in, max_triangles, bound, to_error);
    if (to_error && r.triangles.size() > max_triangles) r = simplify(in, max_triangles, bound, false);
    if (!was_manifold || closedManifold(r.triangles)) return r;
  }
  return in;
}

// D-fill-11: the distance band (voxels) a pattern reads. Meshing uses only cells with a sign change,
// whose corners lie within one voxel of the level set, and clamps the field to 3 voxels: clipping
// patterns (max(sdf, pattern) with pattern >= -0.75 t) need the distance exact to 3 voxels;
// rings to their wall depth 1.5 t plus one voxel; growth patterns read depths down to
// t / 2 + epsilon (their band of samples) plus one voxel.
double patternBand(Pattern pattern, double thickness, double epsilon, double h) {
  switch (pattern) {
    case Pattern::kParallelPlanes:
    case Pattern::kCrossedPlanes:
    case Pattern::kTubes:
    case Pattern::kVoronoi:
      return std::max(3.0, std::ceil(0.75 * thickness / h) + 1);
    case Pattern::kRings:
      return std::max(3.0, std::ceil(1.5 * thickness / h) + 1);
    case Pattern::kSplines:
    case Pattern::kSpirals:
    case Pattern::kBranches:
      return std::max(3.0, std::ceil((0.5 * thickness + epsilon) / h) + 1);
  }
  return std::ceil(std::max(1.5 * thickness, 0.5 * thickness + epsilon) / h) + 1;
}

// D-fill-15: pieces per segment drawn as separate components of the thumbnail (a segment of 16 + 16
// crossed slabs has 32; Voronoi walls beyond this share components).
constexpr uint32_t kMaxPieces = 96;
// D-fill-16: OpenVDB volumeToMesh adaptivity of the slab pieces (0: one quad per cell, 1: merge
// as far as the surface stays flat).
constexpr double kSlabAdaptivity = 1.0;

Mesh toWorld(const RawMesh& raw, const Model& model) {
  Mesh m;
  m.vertices.reserve(raw.vertices.size());
  const double inv = model.world_scale > 0 ? 1.0 / model.world_scale : 1.0;
  for (const auto& v : raw.vertices) m.vertices.push_back(Vec3f::from(v.toDouble() * inv + model.world_center));
  m.triangles = raw.triangles;
  return m;
}

}  // namespace

Result<Stylized> stylize(const Model& model, const ShapeGraph& shapes, const FillOptions& options,
                         const Deadline& deadline) {
  if (std::string msg = validate(options); !msg.empty())
    return makeError(ErrorCode::kInvalidParameter, msg);
  if (model.triangles.empty() || model.components.empty())
    return makeError(ErrorCode::kEmptyScene, "the model has no triangles");
  Stylized out;
  out.printable = options.printable;
  Stopwatch watch(&out.timings);
  const double h = 2.0 / options.resolution;
  out.voxel = h;

  const auto groups = buildSegments(model, options, h);
  double total_area = 0;
  for (const auto& c : model.components) total_area += c.area;
  for (const auto& [index, pattern] : options.segment_pattern) {
    (void)pattern;
    if (index >= groups.size())
      return makeError(ErrorCode::kInvalidParameter,
                       "a pattern names segment " + std::to_string(index) + " but the model has " +
                           std::to_string(groups.size()) + " segments");
  }
  // Thickness and growth band fix the distance band the patterns read (rings, splines).
  double thickness = options.thickness > 0 ? 2.0 * options.thickness : 2.5 * h;
  if (options.printable) thickness = std::max(thickness, 2.0 * options.min_wall);
  thickness = std::max(thickness, 2.0 * h);
  const double epsilon = std::max(2.0 * options.epsilon, 2.0 * h);
  // Rings read the depth down to 1.5 thicknesses, splines and branches down to t/2 + epsilon.
  const double band_voxels =
      std::max(4.0, std::ceil(std::max(1.5 * thickness, 0.5 * thickness + epsilon) / h) + 1);
  const int margin = static_cast<int>(band_voxels) + 2;
  watch.lap("segments");

  Field global;  // printable: the union of every segment's clipped pattern
  if (options.printable) {
    Aabb all;
    for (const auto& v : model.vertices) all.extend(v.toDouble());
    global.reset(boxAround(all, h, margin), h, static_cast<float>(band_voxels * h));
  }

  std::vector<SegmentVolume> volumes;  // kept only while needed (one at a time)
  for (size_t s = 0; s < groups.size(); ++s) {
    if (deadline.expired()) return deadlineError("a segment");
    Segment seg;
    seg.components = groups[s];
    uint32_t largest = seg.components[0];
    for (uint32_t c : seg.components)
      if (model.components[c].area > model.components[largest].area) largest = c;
    seg.congruence_class = shapes.complete && largest < shapes.component_class.size()
                               ? shapes.component_class[largest]
                               : static_cast<uint32_t>(s + 1u) << 20;
    const SegmentGeometry geometry = geometryOf(model, seg.components);
    const Box3i box = boxAround(geometry.bounds, h, margin);
    // decimate=false: no simplification anywhere (D-fill-12).
    const SegmentGeometry distance_geometry =
        options.decimate ? distanceGeometry(geometry, h) : geometry;
    watch.lap("distance input");

    // The inside vote (D-fill-1) decides whether the segment has a volume. With one, the analysis
    // needs only the sign, and the distance field is computed after the pattern is chosen, with
    // the band that pattern reads (D-fill-11); without one (D-fill-2) the thickened surface needs
    // the distance first.
    const std::vector<uint8_t> inside = detail::insideVote(geometry, box, h);
    uint64_t inside_count = 0;
    for (uint8_t v : inside) inside_count += v;
    watch.lap("inside vote");
    SegmentVolume volume;
    volume.thickened = inside_count < 8;
    if (volume.thickened) {
      auto distance = detail::unsignedDistance(distance_geometry, box, h, band_voxels, options.threads, deadline);
      if (!distance.ok()) return std::move(distance).error();
      watch.lap("distance field");
      volume.band = band_voxels * h;
      volume.sdf = std::move(distance.value());
      // No volume (an open sheet, a flat plate, a single triangle): the surface thickened by half
      // a wall (D-fill-2).
      const float w = static_cast<float>(std::max(1.5 * h, 0.75 * thickness));
      for (auto& v : volume.sdf.v) v -= w;
      volume.sdf.outside -= w;
    } else {
      const float b = static_cast<float>(band_voxels * h);
      volume.band = band_voxels * h;
      volume.sdf.reset(box, h, b);
      for (size_t i = 0; i < inside.size(); ++i)
        if (inside[i]) volume.sdf.v[i] = -b;
    }
    for (float v : volume.sdf.v) volume.inside += v < 0;

    std::vector<Vec3> points, normals;
    // RANSAC samples in proportion to the segment's share of the surface (small parts need few;
    // the detection cost grows with the samples), between 800 and ransac_samples.
    double segment_area = 0;
    for (uint32_t c : seg.components) segment_area += model.components[c].area;
    const double share = total_area > 0 ? segment_area / total_area : 1.0;
    const uint32_t samples = std::min(
        options.ransac_samples,
        std::max<uint32_t>(800, static_cast<uint32_t>(4.0 * share * options.ransac_samples)));
    detail::sampleSurface(geometry, samples, mix(options.seed, s), &points, &normals);
    seg.evidence.ransac_samples = points.size();
    seg.evidence.primitives = detail::detectPrimitives(points, normals, geometry.bounds.diagonal(),
                                                       mix(options.seed, s + 0x5151));
    watch.lap("ransac");
    // Analysis (§5.1), after RANSAC: a degenerate PCA frame takes its axes from the planes (D-fill-13).
    detail::pcaOfVolume(volume, &seg.evidence);
    if (!volume.thickened) detail::thinEvidence(volume, segment_area, &seg.evidence);
    watch.lap("pca");
    detail::classify(&seg.evidence);
    seg.ranking = detail::rankPatterns(seg.evidence);
    seg.ranking_from = static_cast<uint32_t>(s);
    // D-fill-4: congruent segments (same class, same component count) take the ranking of the
    // first of them, so symmetric parts are stylized the same way (§3).
    for (size_t r = 0; r < s; ++r) {
      const Segment& other = out.segments[r];
      if (other.congruence_class == seg.congruence_class &&
          other.components.size() == seg.components.size()) {
        seg.ranking = other.ranking;
        seg.ranking_from = other.ranking_from;
        break;
      }
    }
    Pattern pattern = seg.ranking.front().pattern;
    if (options.pattern) pattern = *options.pattern;
    if (auto it = options.segment_pattern.find(static_cast<uint32_t>(s));
        it != options.segment_pattern.end())
      pattern = it->second;
    seg.params = detail::deriveParams(pattern, seg.evidence, options, h, mix(options.seed, s + 0xF111));
    watch.lap("ranking");
    if (deadline.expired()) return deadlineError("pattern generation");
    if (!volume.thickened) {
      const double band = options.band_voxels > 0
                              ? static_cast<double>(options.band_voxels)
                              : patternBand(pattern, seg.params.thickness, seg.params.epsilon, h);
      auto distance = detail::unsignedDistance(distance_geometry, box, h, band, options.threads, deadline);
      if (!distance.ok()) return std::move(distance).error();
      volume.band = band * h;
      volume.sdf = std::move(distance.value());
      for (size_t i = 0; i < inside.size(); ++i)
        if (inside[i]) volume.sdf.v[i] = -volume.sdf.v[i];
      watch.lap("distance field");
    }

    // Generation and clipping (§6).
    if (!options.printable &&
        (pattern == Pattern::kParallelPlanes || pattern == Pattern::kCrossedPlanes)) {
      // D-fill-16: slab by slab. Each clipped slab is meshed and decimated on its own (a plate
      // decimates to a few hundred triangles and stays manifold, where the union's crossings made
      // the decimation fail and keep millions), and is its own piece of the thumbnail (D-fill-15).
      watch.lap("patterns");
      RawMesh all;
      detail::forEachSlabPiece(volume, &seg.params, [&](const Field& f, uint32_t index, uint32_t total) {
        watch.lap("patterns");
        // OpenVDB's adaptive meshing first (merges the flat cells of a plate; closed and manifold
        // in every case measured, else the plain mesh), then meshoptimizer to the error bound
        // alone: a flat plate collapses to a few dozen triangles.
        // Both are checked: every vertex within one voxel of the piece's level set (the field
        // sampled there), else the plain mesh and the capped decimation of D-fill-9 (thin ribbons,
        // a slab across a thickened sheet, came out as spikes).
        auto faithful = [&](const RawMesh& m) {
          for (const auto& v : m.vertices)
            if (!(std::abs(f.sample(v.toDouble())) <= h)) return false;
          return true;
        };
        RawMesh raw = detail::meshField(f, options.threads, options.decimate ? kSlabAdaptivity : 0.0);
        const bool adaptive_ok = !options.decimate || (closedManifold(raw.triangles) && faithful(raw));
        if (!adaptive_ok) raw = detail::meshField(f, options.threads);
        watch.lap("meshing");
        seg.raw_triangles += raw.triangles.size();
        const uint32_t budget = std::max<uint32_t>(1000, options.max_triangles_per_segment / std::max(1u, total));
        RawMesh piece = options.decimate ? decimate(raw, budget, h, true) : std::move(raw);
        if (options.decimate && !faithful(piece)) {
          if (adaptive_ok) raw = detail::meshField(f, options.threads);
          piece = decimate(raw, budget, h);
          if (!faithful(piece)) piece = std::move(raw);
        }
        const auto base = static_cast<uint32_t>(all.vertices.size());
        all.vertices.insert(all.vertices.end(), piece.vertices.begin(), piece.vertices.end());
        for (const auto& t : piece.triangles) {
          all.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
          seg.piece_of_triangle.push_back(std::min(index, kMaxPieces - 1));
        }
        out.pieces += detail::countPieces(piece.triangles, piece.vertices.size());
        watch.lap("decimation");
      });
      seg.mesh = toWorld(all, model);
      if (seg.evidence.thickened)
        out.warnings.push_back("segment " + std::to_string(s) +
                               " has no volume; its surface was thickened");
      out.segments.push_back(std::move(seg));
      continue;
    }
    detail::PatternOutput generated = detail::generatePattern(volume, &seg.params, options.printable);
    watch.lap("patterns");
    if (options.printable) {
      const Field& f = generated.field;
      for (int k = f.box.lo[2]; k < f.box.hi[2]; ++k)
        for (int j = f.box.lo[1]; j < f.box.hi[1]; ++j)
          for (int i = f.box.lo[0]; i < f.box.hi[0]; ++i) {
            if (!global.box.contains(i, j, k)) continue;
            float& g = global.v[global.index(i, j, k)];
            g = std::min(g, f.v[f.index(i, j, k)]);
          }
      watch.lap("patterns");
    } else {
      RawMesh raw = generated.explicit_mesh ? std::move(generated.mesh) : detail::meshField(generated.field, options.threads);
      watch.lap("meshing");
      seg.raw_triangles = raw.triangles.size();
      RawMesh reduced = generated.explicit_mesh || !options.decimate
                            ? std::move(raw)
                            : decimate(raw, options.max_triangles_per_segment, h);
      if (!generated.explicit_mesh)
        seg.piece_of_triangle = detail::pieceLabels(seg.params, generated.seeds, reduced, kMaxPieces);
      seg.mesh = toWorld(reduced, model);
      out.pieces += detail::countPieces(reduced.triangles, reduced.vertices.size());
      watch.lap("decimation");
    }
    if (seg.evidence.thickened)
      out.warnings.push_back("segment " + std::to_string(s) +
                             " has no volume; its surface was thickened");
    out.segments.push_back(std::move(seg));
  }

  if (options.printable) {
    if (deadline.expired()) return deadlineError("connectors");
    out.connectors = detail::connectPieces(&global, std::max(0.5 * thickness, options.min_wall));
    watch.lap("connectors");
    RawMesh raw = detail::meshField(global, options.threads);
    watch.lap("meshing");
    RawMesh reduced = !options.decimate
                          ? std::move(raw)
                          : decimate(raw, options.max_triangles_per_segment *
                                              static_cast<uint32_t>(std::max<size_t>(1, groups.size())),
                                     h);
    out.pieces = detail::countPieces(reduced.triangles, reduced.vertices.size());
    out.combined = toWorld(reduced, model);
    watch.lap("decimation");
  }
  return out;
}

}  // namespace bwthumb::engine::fill
