// SPDX-License-Identifier: GPL-3.0-or-later
// JSON of a fill stylization (api/include/bwthumb/api/fill_json.h).
#include "bwthumb/api/fill_json.h"

namespace bwthumb::api {
namespace {

using nlohmann::json;
namespace fill = engine::fill;

struct World {
  const engine::Model& model;
  double inv_scale() const { return model.world_scale > 0 ? 1.0 / model.world_scale : 1.0; }
  json point(const engine::Vec3& p) const {
    const engine::Vec3 w = p * inv_scale() + model.world_center;
    return json::array({w.x, w.y, w.z});
  }
  double length(double l) const { return l * inv_scale(); }
};

json direction(const engine::Vec3& v) { return json::array({v.x, v.y, v.z}); }

json evidenceJson(const World& w, const fill::Evidence& e) {
  json axes = json::array(), eigen = json::array(), extent = json::array();
  for (int a = 0; a < 3; ++a) {
    axes.push_back(direction(e.axes[a]));
    eigen.push_back(e.eigenvalues[a] * w.inv_scale() * w.inv_scale());
    extent.push_back(json::array({w.length(e.extent_lo[a]), w.length(e.extent_hi[a])}));
  }
  json primitives = json::array();
  for (const auto& p : e.primitives) {
    json j = {{"type", fill::primitiveName(p.type)},
              {"coverage", p.coverage},
              {"axis", direction(p.axis)},
              {"point", w.point(p.point)}};
    if (p.type == fill::Primitive::kSphere || p.type == fill::Primitive::kCylinder)
      j["radius"] = w.length(p.radius);
    if (p.type == fill::Primitive::kCone) j["angle_rad"] = p.angle;
    primitives.push_back(std::move(j));
  }
  json coverage = json::object();
  for (auto type : {fill::Primitive::kPlane, fill::Primitive::kSphere, fill::Primitive::kCylinder,
                    fill::Primitive::kCone})
    coverage[std::string(fill::primitiveName(type))] = e.coverage[static_cast<size_t>(type)];
  return {{"shape", fill::shapeClassName(e.shape)},
          {"interior_voxels", e.interior_voxels},
          {"thickened", e.thickened},
          {"centroid", w.point(e.centroid)},
          {"axes", std::move(axes)},
          {"eigenvalues", std::move(eigen)},
          {"extent", std::move(extent)},
          {"ratio21", e.ratio21},
          {"ratio32", e.ratio32},
          {"ratio31", e.ratio31},
          {"ransac_samples", e.ransac_samples},
          {"primitives", std::move(primitives)},
          {"coverage", std::move(coverage)},
          {"tube_radius", w.length(e.tube_radius)},
          {"centreline_length", w.length(e.centreline_length)},
          {"thin", e.thin}};
}

json paramsJson(const World& w, const fill::PatternParams& p) {
  json axes = json::array(), spacing = json::array();
  for (int a = 0; a < 3; ++a) {
    axes.push_back(direction(p.axes[a]));
    spacing.push_back(w.length(p.spacing[a]));
  }
  return {{"pattern", fill::patternName(p.pattern)},
          {"origin", w.point(p.origin)},
          {"axes", std::move(axes)},
          {"spacing", std::move(spacing)},
          {"thickness", w.length(p.thickness)},
          {"epsilon", w.length(p.epsilon)},
          {"count", p.count},
          {"seed", p.seed},
          {"along_centreline", p.along_centreline}};
}

}  // namespace

json fillJson(const engine::Model& model, const fill::Stylized& stylized) {
  const World w{model};
  json out;
  out["style"] = "fill";
  out["printable"] = stylized.printable;
  out["voxel"] = w.length(stylized.voxel);
  out["pieces"] = stylized.pieces;
  if (stylized.printable) {
    out["connectors"] = stylized.connectors;
    out["triangles"] = stylized.combined.triangles.size();
  }
  json segments = json::array();
  for (size_t i = 0; i < stylized.segments.size(); ++i) {
    const auto& s = stylized.segments[i];
    json ranking = json::array();
    for (const auto& r : s.ranking)
      ranking.push_back({{"pattern", fill::patternName(r.pattern)}, {"score", r.score}, {"reason", r.reason}});
    segments.push_back({{"segment", i},
                        {"components", s.components},
                        {"congruence_class", s.congruence_class},
                        {"ranking_from", s.ranking_from},
                        {"pattern", fill::patternName(s.params.pattern)},
                        {"evidence", evidenceJson(w, s.evidence)},
                        {"ranking", std::move(ranking)},
                        {"params", paramsJson(w, s.params)},
                        {"triangles", s.mesh.triangles.size()},
                        {"raw_triangles", s.raw_triangles}});
  }
  out["segments"] = std::move(segments);
  json timings = json::array();
  for (const auto& t : stylized.timings)
    timings.push_back({{"stage", t.stage}, {"ms", t.ms}, {"cpu_ms", t.cpu_ms}});
  out["timings"] = std::move(timings);
  out["warnings"] = stylized.warnings;
  return out;
}

}  // namespace bwthumb::api
