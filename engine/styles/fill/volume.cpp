// SPDX-License-Identifier: GPL-3.0-or-later
// The fill style's only OpenVDB translation unit: unsigned distance fields of a segment's triangles
// (meshToUnsignedDistanceField: no closed surface required, the sign comes from D-fill-1) and
// meshing of clipped fields back into triangles (volumeToMesh, §6 "meshed back").
#include <openvdb/openvdb.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <mutex>

#include "styles/fill/fill_internal.h"

namespace bwthumb::engine::fill::detail {
namespace {

void initOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

// Lets OpenVDB abandon a conversion when the job's deadline passes.
struct DeadlineInterrupter : openvdb::util::NullInterrupter {
  explicit DeadlineInterrupter(const Deadline& d) : deadline(d) {}
  bool wasInterrupted(int /*percent*/ = -1) override { return deadline.expired(); }
  const Deadline& deadline;
};

// OpenVDB parallelises with TBB over every core by default; the job's thread budget bounds it (and
// on a busy machine idle TBB workers spinning between the many small per-segment calls would cost
// CPU without progress).
tbb::task_arena arenaFor(unsigned threads) {
  return tbb::task_arena(threads == 0 ? tbb::task_arena::automatic : static_cast<int>(threads));
}

}  // namespace

Result<Field> unsignedDistance(const SegmentGeometry& geometry, const Box3i& box, double h,
                               double band_voxels, unsigned threads, const Deadline& deadline) {
  initOpenVdb();
  Field out;
  out.reset(box, h, static_cast<float>(band_voxels * h));
  try {
    auto xform = openvdb::math::Transform::createLinearTransform(h);
    std::vector<openvdb::Vec3s> points;
    points.reserve(geometry.vertices.size());
    for (const auto& v : geometry.vertices) points.emplace_back(v.x, v.y, v.z);
    std::vector<openvdb::Vec3I> triangles;
    triangles.reserve(geometry.triangles.size());
    for (const auto& t : geometry.triangles) triangles.emplace_back(t[0], t[1], t[2]);
    std::vector<openvdb::Vec4I> quads;
    DeadlineInterrupter interrupter(deadline);
    // Through the base class: OpenVDB instantiates the NullInterrupter variant in its library
    // (OPENVDB_USE_EXPLICIT_INSTANTIATION), so this TU does not compile the whole template
    // (2 min of CPU otherwise); the virtual wasInterrupted still reaches the deadline.
    openvdb::util::NullInterrupter& base = interrupter;
    openvdb::FloatGrid::Ptr grid;
    arenaFor(threads).execute([&] {
      grid = openvdb::tools::meshToUnsignedDistanceField<openvdb::FloatGrid>(
          base, *xform, points, triangles, quads, static_cast<float>(band_voxels));
    });
    if (deadline.expired())
      return makeError(ErrorCode::kDeadlineExceeded, "the deadline passed", "fill: distance field");
    for (auto it = grid->cbeginValueOn(); it; ++it) {
      if (!it.isVoxelValue()) continue;
      const openvdb::Coord c = it.getCoord();
      if (!box.contains(c.x(), c.y(), c.z())) continue;
      out.v[out.index(c.x(), c.y(), c.z())] = std::min(*it, out.outside);
    }
  } catch (const std::exception& e) {
    return makeError(ErrorCode::kInternal, "the distance field could not be computed",
                     std::string("openvdb meshToUnsignedDistanceField: ") + e.what());
  }
  return out;
}

RawMesh meshField(const Field& field, unsigned threads, double adaptivity) {
  initOpenVdb();
  RawMesh mesh;
  const double h = field.h;
  const float clamp = static_cast<float>(3.0 * h);
  const float nudge = static_cast<float>(0.01 * h);
  try {
    auto grid = openvdb::FloatGrid::create(clamp);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(h));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    auto acc = grid->getAccessor();
    bool any_inside = false;
    const Box3i& b = field.box;
    for (int k = b.lo[2]; k < b.hi[2]; ++k)
      for (int j = b.lo[1]; j < b.hi[1]; ++j)
        for (int i = b.lo[0]; i < b.hi[0]; ++i) {
          float v = field.v[field.index(i, j, k)];
          if (!(v < clamp)) continue;  // background (also NaN, never produced)
          v = std::max(v, -clamp);
          // A sample exactly on the level set (a box face through voxel centres) makes OpenVDB put
          // the dual points of neighbouring cells on the same spot: coincident vertices and
          // zero-area triangles, which a printer's slicer (and CGAL) reads as self-intersections.
          // Samples within 1% of a voxel of zero are pushed to that distance, keeping their side.
          if (std::abs(v) < nudge) v = v < 0 ? -nudge : nudge;
          any_inside = any_inside || v < 0;
          acc.setValue(openvdb::Coord(i, j, k), v);
        }
    if (!any_inside) return mesh;
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> triangles;
    std::vector<openvdb::Vec4I> quads;
    arenaFor(threads).execute(
        [&] { openvdb::tools::volumeToMesh(*grid, points, triangles, quads, 0.0, adaptivity, true); });
    mesh.vertices.reserve(points.size());
    for (const auto& p : points) mesh.vertices.push_back({p.x(), p.y(), p.z()});
    mesh.triangles.reserve(triangles.size() + 2 * quads.size());
    for (const auto& t : triangles) mesh.triangles.push_back({t.x(), t.y(), t.z()});
    auto dist2 = [&](uint32_t a, uint32_t c) {
      const auto d = points[a] - points[c];
      return d.lengthSqr();
    };
    for (const auto& q : quads) {
      if (dist2(q[0], q[2]) <= dist2(q[1], q[3])) {
        mesh.triangles.push_back({q[0], q[1], q[2]});
        mesh.triangles.push_back({q[0], q[2], q[3]});
      } else {
        mesh.triangles.push_back({q[0], q[1], q[3]});
        mesh.triangles.push_back({q[1], q[2], q[3]});
      }
    }
  } catch (const std::exception&) {
    return RawMesh{};  // OpenVDB only throws on type errors, which cannot happen here
  }
  // Outward winding: OpenVDB's orientation convention is not part of its documented contract, so
  // the signed volume decides (a closed surface of a non-empty solid has positive volume).
  double volume = 0;
  for (const auto& t : mesh.triangles) {
    const Vec3 a = mesh.vertices[t[0]].toDouble(), b2 = mesh.vertices[t[1]].toDouble(),
               c = mesh.vertices[t[2]].toDouble();
    volume += dot(a, cross(b2, c));
  }
  if (volume < 0)
    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  return mesh;
}

}  // namespace bwthumb::engine::fill::detail
