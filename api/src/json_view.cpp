// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/api/json_view.h"

#include "bwthumb/api/params.h"

namespace bwthumb::api {

using nlohmann::json;

nlohmann::json timingsJson(const std::vector<engine::StageTime>& timings) {
  json t = json::object();
  for (const auto& s : timings) t[s.name] = s.ms;
  return t;
}

nlohmann::json viewChoiceJson(const engine::ViewChoice& c) {
  json j{{"azimuth", c.azimuth_deg},
         {"elevation", c.elevation_deg},
         {"auto_view", c.auto_view},
         {"auto_up", c.auto_up},
         {"up", {c.up.x, c.up.y, c.up.z}},
         {"up_axis", c.up_name}};
  if (c.auto_up) j["tipping_deg"] = c.tipping_deg;
  if (c.auto_view) {
    json cands = json::array();
    for (const auto& s : c.scores)
      cands.push_back({{"azimuth", s.azimuth_deg},
                       {"elevation", s.elevation_deg},
                       {"area", s.area},
                       {"parts", s.parts},
                       {"complexity", s.complexity},
                       {"grazing", s.grazing},
                       {"edge_on", s.edge_on},
                       {"underside", s.underside},
                       {"total", s.total}});
    j["candidates"] = std::move(cands);
  }
  j["ms"] = c.ms;
  return j;
}

std::string viewHeader(const engine::ViewChoice& c) {
  char buf[160];
  std::string up = c.up_name;
  if (up == "auto") {
    std::snprintf(buf, sizeof buf, "auto(%.4f,%.4f,%.4f)", c.up.x, c.up.y, c.up.z);
    up = buf;
  }
  std::snprintf(buf, sizeof buf, "azimuth=%g; elevation=%g; up=%s", c.azimuth_deg, c.elevation_deg,
                up.c_str());
  std::string out = buf;
  if (c.auto_view || c.auto_up)
    out += std::string("; auto=") + (c.auto_view ? "view" : "") +
           (c.auto_view && c.auto_up ? "," : "") + (c.auto_up ? "up" : "");
  return out;
}

nlohmann::json inspectJson(const engine::LoadReport& report, const engine::Model& model,
                           const engine::ShapeGraph* shapes) {
  json j;
  j["triangles"] = {{"in_meshes", report.triangles_in_meshes},
                    {"in_scene", report.triangles_in_scene},
                    {"after_welding", model.triangles.size()},
                    {"degenerate_dropped", model.degenerate_dropped}};
  j["vertices_after_welding"] = model.vertices.size();
  j["nodes"] = {{"in_file", report.nodes_in_file}, {"instances", report.node_instances}};
  j["format"] = engine::modelFormatName(report.format);
  j["z_up_by_convention"] = engine::zUpByConvention(report.format);
  j["scene"] = report.scene;
  j["scenes"] = report.scenes_in_file;
  j["extensions_used"] = report.extensions_used;
  j["extensions_required"] = report.extensions_required;
  json warnings = report.warnings;
  for (const auto& w : model.warnings) warnings.push_back(w);
  j["warnings"] = warnings;
  json comps = json::array();
  for (size_t i = 0; i < model.components.size(); ++i) {
    const auto& c = model.components[i];
    json cj{{"id", i}, {"triangles", c.triangles.size()}, {"mesh", c.mesh}};
    if (c.instance < model.instances.size()) {
      const auto& inst = model.instances[c.instance];
      cj["node"] = inst.node;
      cj["node_name"] = inst.node_name;
      cj["mesh_name"] = inst.mesh_name;
      if (inst.gpu_instance >= 0) cj["gpu_instance"] = inst.gpu_instance;
    }
    if (shapes && i < shapes->component_class.size()) cj["congruence_class"] = shapes->component_class[i];
    comps.push_back(std::move(cj));
  }
  j["component_count"] = model.components.size();
  j["components"] = std::move(comps);
  if (shapes) j["congruence_classes"] = shapes->classes.size();
  return j;
}

nlohmann::json layoutJson(const engine::Analysis& a, const engine::Output& out) {
  json j;
  const auto& g = out.layoutGraph(a);  // with masses (D-quality-20), the regrouped graph
  const auto& labels = out.labels;
  j["analysis"] = {{"width", g.width},
                   {"height", g.height},
                   {"foreground_px", g.foreground_px},
                   {"fragments_merged", g.fragments_merged},
                   {"triangles_in_scene", a.report().triangles_in_scene},
                   {"triangles_after_welding", a.model().triangles.size()},
                   {"components", a.model().components.size()},
                   {"congruence_classes", a.shapes().classes.size()},
                   {"sharp_edges", a.sharpEdges().size()},
                   {"patches", g.patches.size()},
                   {"boundaries", g.boundaries.size()},
                   {"inclusions", g.inclusions.size()}};
  j["output"] = {{"width", out.request.width},
                 {"height", out.request.height},
                 {"width_px", out.request.width_px},
                 {"halos_drawn", out.halos_drawn},
                 {"feature_lines_drawn", out.lines_drawn}};
  json patches = json::array();
  for (size_t i = 0; i < g.patches.size(); ++i) {
    const auto& p = g.patches[i];
    json pj{{"id", i},
            {"component", p.component},
            {"pixels", p.pixels},
            {"area", p.area},
            {"max_dt_px", p.max_dt_px},
            {"perimeter_px", p.perimeter_px},
            {"background_px", p.background_px},
            {"bbox", p.bbox}};
    if (i < labels.color.size()) pj["color"] = labels.color[i] == engine::kBlack ? "black" : "white";
    if (p.mass) pj["mass"] = true;
    if (p.component < a.shapes().component_class.size()) pj["congruence_class"] = a.shapes().component_class[p.component];
    patches.push_back(std::move(pj));
  }
  j["patches"] = std::move(patches);
  json boundaries = json::array();
  for (size_t i = 0; i < g.boundaries.size(); ++i) {
    const auto& b = g.boundaries[i];
    json bj{{"id", i},           {"front", b.front},   {"back", b.back},
            {"length_px", b.length_px}, {"length", b.length}, {"depth_diff", b.depth_diff}};
    if (i < labels.halo.size()) bj["halo"] = labels.halo[i] != 0;
    boundaries.push_back(std::move(bj));
  }
  j["boundaries"] = std::move(boundaries);
  json inclusions = json::array();
  for (const auto& inc : g.inclusions) inclusions.push_back({{"encloser", inc[0]}, {"enclosed", inc[1]}});
  j["inclusions"] = std::move(inclusions);
  json lines = json::array();
  for (const auto& l : out.feature_lines)
    lines.push_back({{"patch", l.patch}, {"length_px", l.length_px}, {"kept", l.kept}});
  j["feature_lines"] = std::move(lines);
  j["energy"] = {{"total", labels.energy},
                 {"neighbor", labels.energy_neighbor},
                 {"consistency", labels.energy_consistency},
                 {"background", labels.energy_background}};
  j["solver"] = {{"name", labels.stats.solver},
                 {"variables", labels.stats.variables},
                 {"iterations", labels.stats.iterations},
                 {"converged", labels.stats.converged},
                 {"nodes_explored", labels.stats.nodes_explored}};
  json timings = timingsJson(a.timings);
  for (const auto& s : out.timings) timings[s.name] = s.ms;
  j["timings_ms"] = std::move(timings);
  return j;
}

}  // namespace bwthumb::api
