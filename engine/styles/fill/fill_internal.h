// SPDX-License-Identifier: GPL-3.0-or-later
// Private interfaces between the fill style's translation units. Library types (OpenVDB, CGAL,
// Eigen, meshoptimizer, tinygltf) stay inside their .cpp files: volume.cpp (OpenVDB), ransac.cpp
// (CGAL), analysis.cpp (Eigen), stylize.cpp (meshoptimizer), glb.cpp (tinygltf).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "bwthumb/styles/fill/fill.h"

namespace bwthumb::engine::fill::detail {

// A box of lattice indices, lo inclusive, hi exclusive. The global lattice puts the centre of
// voxel (i, j, k) at (i, j, k) * h in normalised space (OpenVDB's index-space convention).
struct Box3i {
  std::array<int, 3> lo{0, 0, 0}, hi{0, 0, 0};
  int size(int a) const { return hi[a] - lo[a]; }
  size_t count() const { return size_t(size(0)) * size_t(size(1)) * size_t(size(2)); }
  bool contains(int i, int j, int k) const {
    return i >= lo[0] && i < hi[0] && j >= lo[1] && j < hi[1] && k >= lo[2] && k < hi[2];
  }
};

// A dense scalar field over a box of the lattice, x fastest.
struct Field {
  Box3i box;
  double h = 0;  // voxel edge, normalised units
  std::vector<float> v;
  float outside = 1e30f;  // value reported outside the box

  void reset(const Box3i& b, double voxel, float fill) {
    box = b;
    h = voxel;
    v.assign(b.count(), fill);
    outside = fill;
  }
  size_t index(int i, int j, int k) const {
    return (size_t(k - box.lo[2]) * size_t(box.size(1)) + size_t(j - box.lo[1])) *
               size_t(box.size(0)) +
           size_t(i - box.lo[0]);
  }
  float at(int i, int j, int k) const { return box.contains(i, j, k) ? v[index(i, j, k)] : outside; }
  Vec3 centre(int i, int j, int k) const { return Vec3{double(i), double(j), double(k)} * h; }
  // Trilinear sample at a normalised-space point.
  float sample(const Vec3& p) const;
};

// Triangles of one segment in normalised space (copied out of the Model).
struct SegmentGeometry {
  std::vector<Vec3f> vertices;
  std::vector<std::array<uint32_t, 3>> triangles;
  Aabb bounds;
};

// The segment's volume on the lattice: signed distance (negative inside, normalised units) clamped
// to +-band; exact (OpenVDB unsigned distance) within the band, sign from the vote of D-fill-1.
struct SegmentVolume {
  Field sdf;
  double band = 0;  // normalised units
  uint64_t inside = 0;
  bool thickened = false;
};

// ---- volume.cpp (OpenVDB) ----
// Unsigned distance (normalised units) to the triangles at every voxel centre of `box`, exact within
// band_voxels voxels and band_voxels * h beyond, computed with at most `threads` threads (0: all
// cores). Fails with kDeadlineExceeded or kInternal.
Result<Field> unsignedDistance(const SegmentGeometry& geometry, const Box3i& box, double h,
                               double band_voxels, unsigned threads, const Deadline& deadline);
// Triangles of the zero level set of `field` (negative inside), normalised space, outward winding,
// shared vertices (OpenVDB volumeToMesh, adaptivity 0, quads split along the shorter diagonal).
struct RawMesh {
  std::vector<Vec3f> vertices;
  std::vector<std::array<uint32_t, 3>> triangles;
};
RawMesh meshField(const Field& field, unsigned threads, double adaptivity = 0.0);

// ---- ransac.cpp (CGAL) ----
// Efficient RANSAC (plane, sphere, cylinder, cone) on oriented surface samples; deterministic for a
// seed. `diagonal` scales the tolerances. Primitives sorted by descending coverage.
std::vector<DetectedPrimitive> detectPrimitives(const std::vector<Vec3>& points,
                                                const std::vector<Vec3>& normals, double diagonal,
                                                uint64_t seed);

// ---- analysis.cpp (Eigen) ----
// Per-voxel inside vote (D-fill-1) of the segment's triangles over `box`: 1 inside, 0 outside.
std::vector<uint8_t> insideVote(const SegmentGeometry& geometry, const Box3i& box, double h);
// PCA of the negative voxels of `volume` (§5.1): fills centroid, axes, eigenvalues, extents,
// ratios and interior_voxels of `evidence`.
void pcaOfVolume(const SegmentVolume& volume, Evidence* evidence);
// Area-weighted oriented surface samples (seeded).
void sampleSurface(const SegmentGeometry& geometry, uint32_t count, uint64_t seed,
                   std::vector<Vec3>* points, std::vector<Vec3>* normals);
// Shape class from RANSAC coverage, then the ranking of §5.3 (D-fill-3), best first.
void classify(Evidence* evidence);
std::vector<RankedPattern> rankPatterns(const Evidence& evidence);

// ---- patterns.cpp ----
struct PatternOutput {
  Field field;  // the clipped pattern's field (negative inside) over the segment's box, or
  RawMesh mesh;  // an explicit sweep (splines, spirals without printable)
  bool explicit_mesh = false;
  std::vector<Vec3> seeds;  // Voronoi: the cell seeds (for pieceLabels)
};
PatternParams deriveParams(Pattern pattern, const Evidence& evidence, const FillOptions& options,
                           double h, uint64_t seed);
// Generates the pattern and clips it by the segment's volume (§6). When `volume_only`, growth
// patterns are rasterised into the field instead of swept (printable output).
PatternOutput generatePattern(const SegmentVolume& volume, PatternParams* params,
                              bool volume_only);
// D-fill-16: parallel and crossed planes piece by piece (without printable): every clipped slab (and
// the spine of parallel planes) as the field max(sdf, piece) over the part of the segment's box
// within 3 voxels of the piece, handed to `fn(field, index, total)` in order. Sets params->count
// (slabs that reach the interior). The union of the pieces is the pattern of generatePattern.
void forEachSlabPiece(const SegmentVolume& volume, PatternParams* params,
                      const std::function<void(const Field&, uint32_t, uint32_t)>& fn);
// D-fill-14: the thin-tube evidence of a segment with a volume (`volume.sdf` negative inside) of
// surface area `area` (normalised units^2): fills tube_radius, centreline_length and thin.
void thinEvidence(const SegmentVolume& volume, double area, Evidence* evidence);
// The centrelines of the segment's interior (D-fill-14), one per 26-connected piece of it: its
// voxels binned by hop distance from one end of the piece (the voxel farthest from its first
// voxel), `step` hops per bin; the centroid of every bin, in order along the piece.
std::vector<std::vector<Vec3>> centrelines(const Field& sdf, int step);
// D-fill-15: the pattern piece of every triangle of `mesh` (by its centroid): the ring, the tube
// of the lattice, the Voronoi wall (pair of nearest seeds); numbered
// 0.. in first-appearance order, at most max_pieces (later ones share by index modulo). Empty for
// growth patterns (no separable pieces) and planes (meshed piece by piece, forEachSlabPiece).
std::vector<uint32_t> pieceLabels(const PatternParams& params, const std::vector<Vec3>& seeds,
                                  const RawMesh& mesh, uint32_t max_pieces);
// Printable (D-fill-6): joins every 6-connected solid piece of `field` to the largest one by
// voxel paths thickened to `radius` (normalised units). Returns the connectors added.
uint32_t connectPieces(Field* field, double radius);

// Connected pieces of a triangle mesh (by shared vertices).
uint32_t countPieces(const std::vector<std::array<uint32_t, 3>>& triangles, size_t vertex_count);

}  // namespace bwthumb::engine::fill::detail
