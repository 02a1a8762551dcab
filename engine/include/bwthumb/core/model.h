// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `model`: MeshSoup -> Model: welding by position, connected components by shared edges,
// normalisation into [-1,1]^3 (paper §5.1) and an oriented bounding box per component.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "bwthumb/core/geometry.h"
#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/limits.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

struct ModelOptions {
  // Weld tolerance as a fraction of the soup's bounding-box diagonal. Vertices of one mesh instance
  // closer than this are merged (exporters split vertices at UV seams and hard edges).
  double weld_tolerance = 1e-5;
  // Drop triangles whose welded corners coincide or whose area is below this fraction of diag^2.
  double degenerate_area = 1e-14;
  // Threads that weld instances side by side (0: hardware concurrency); the model does not depend
  // on it. Engine::analyse uses the job's thread count (AnalysisOptions::render.threads).
  unsigned threads = 1;
};

struct Component {
  uint32_t instance = 0;            // MeshSoup instance the component belongs to
  int32_t mesh = -1;                // glTF mesh index (same mesh reused => congruent without test)
  std::vector<uint32_t> triangles;  // indices into Model::triangles
  std::vector<uint32_t> vertices;   // indices into Model::vertices, sorted, unique
  Aabb bounds;                      // normalised space
  Obb obb;                          // normalised space
  double area = 0;                  // surface area, normalised space
};

struct Model {
  // Welded geometry in normalised space: the soup's bounding box centred at the origin and scaled
  // uniformly so that its longest side spans [-1, 1].
  std::vector<Vec3f> vertices;
  std::vector<std::array<uint32_t, 3>> triangles;
  std::vector<uint32_t> triangle_source;     // soup triangle index per triangle
  std::vector<uint32_t> triangle_component;  // component index per triangle
  std::vector<Component> components;
  std::vector<MeshInstance> instances;       // copied from the soup
  Vec3 world_center;                         // normalised = (world - world_center) * world_scale
  double world_scale = 1.0;
  uint64_t degenerate_dropped = 0;
  std::vector<std::string> warnings;
};

// Fails with kEmptyScene (no non-degenerate triangle), kInvalidGeometry (zero extent) or
// kDeadlineExceeded (checked between mesh instances, every 64 Ki corners of the weld and every
// 64 Ki triangles of the component search, so a job abandoned at its deadline stops within a few
// milliseconds instead of at the end of the stage).
Result<Model> buildModel(const MeshSoup& soup, const ModelOptions& options,
                         const Deadline& deadline = Deadline::never());

// D-quality-3: mesh instances that are inward-facing shells around the rest of the scene (sky
// boxes, room shells): at least kEnclosingInwardShare of the instance's triangle area faces the
// centre of its own bounding box, and that box contains at least kEnclosingCornerShare of the
// corners of all other triangles (which must exist). Seen from outside, such a shell shows only back faces, which a
// glTF viewer culls for doubleSided: false materials; it would frame and hide the scene. Returns
// instance indices, ascending. Pure function.
inline constexpr double kEnclosingInwardShare = 0.9;
inline constexpr double kEnclosingCornerShare = 0.95;
std::vector<uint32_t> enclosingShells(const MeshSoup& soup);
// Removes the triangles (positions, sources, corner ids) of the given instances; the instances
// themselves stay in soup->instances so that indices keep their meaning.
void removeInstanceTriangles(MeshSoup* soup, const std::vector<uint32_t>& instances);

// Oriented bounding box of a point set by PCA of the convex-hull-free point cloud, refined by
// trying the PCA axes and the axis-aligned frame and keeping the smaller volume.
Obb computeObb(const std::vector<Vec3>& points);

}  // namespace bwthumb::engine
