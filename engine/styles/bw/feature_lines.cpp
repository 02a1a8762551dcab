// SPDX-License-Identifier: GPL-3.0-or-later Stage `realise` (§6.1; docs/architecture.md):
// projection of sharp edges through the Camera. Kept apart from realise.cpp so that the realisation
// does not pull the camera code into binaries that do not need it.
#include <cassert>

#include "bwthumb/styles/bw/realise.h"

namespace bwthumb::engine {

std::vector<FeatureLine> traceFeatureLines(const Model& model, const Camera& camera,
                                           const RenderBuffers& buffers, const PatchGraph& graph,
                                           const std::vector<SharpEdge>& edges, double width_px,
                                           const FeatureLineOptions& options) {
  ProjectionInfo info;
  info.perspective = camera.projection == Projection::kPerspective;
  // Pixel footprint: the image window spans x1 - x0 (tangent or world units) over `width` columns.
  info.pixel_size = camera.width > 0 ? (camera.x1 - camera.x0) / camera.width : 0.0;
  std::vector<ProjectedEdge> projected;
  projected.reserve(edges.size());
  for (const SharpEdge& e : edges) {
    if (e.non_manifold && !options.non_manifold_edges) continue;  // D-sharp-2
    if (e.bevel_width > 0 && !(options.bevel_px > 0)) continue;   // D-sharp-3
    assert(e.v0 < model.vertices.size() && e.v1 < model.vertices.size());
    const Vec3 p0 = model.vertices[e.v0].toDouble();
    const Vec3 p1 = model.vertices[e.v1].toDouble();
    ProjectedEdge pe;
    if (!camera.project(p0, &pe.x0, &pe.y0) || !camera.project(p1, &pe.x1, &pe.y1)) continue;
    pe.depth0 = camera.depth(p0);
    pe.depth1 = camera.depth(p1);
    if (e.bevel_width > 0) {  // D-sharp-3: a bevel is an edge where it is below bevel_px pixels
      const double footprint =
          info.pixel_size * (info.perspective ? 0.5 * (pe.depth0 + pe.depth1) : 1.0);
      // Narrower than bevel_px pixels, between surfaces that are wider.
      if (!(e.bevel_width <= options.bevel_px * footprint) ||
          !(e.bevel_extent >= options.bevel_px * footprint))
        continue;
    }
    pe.component = e.component;
    projected.push_back(pe);
  }
  return traceProjectedFeatureLines(projected, info, buffers, graph, width_px, options);
}

}  // namespace bwthumb::engine
