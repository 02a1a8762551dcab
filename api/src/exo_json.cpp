// SPDX-License-Identifier: GPL-3.0-or-later
// JSON of an exoskeleton network and drawing (api/include/bwthumb/api/exo_json.h).
#include "bwthumb/api/exo_json.h"

#include <algorithm>

namespace bwthumb::api {
namespace {

using nlohmann::json;
namespace exo = engine::exo;

json point(const engine::Model& model, const engine::Vec3& p) {
  const engine::Vec3 w = p / model.world_scale + model.world_center;
  return json::array({w.x, w.y, w.z});
}

const char* typeName(exo::CurveType t) {
  return t == exo::CurveType::kPerceptual ? "perceptual" : "normal-based";
}

}  // namespace

json exoJson(const engine::Model& model, const exo::Network& network, const exo::Drawing* drawing) {
  json out;
  out["style"] = "exoskeleton";
  json parts = json::array();
  for (const auto& p : network.parts)
    parts.push_back({{"component", p.component}, {"area", p.area}, {"order", p.order},
                     {"priors", p.priors}, {"neighbours", p.neighbours}});
  out["parts"] = std::move(parts);
  json patches = json::array();
  for (const auto& p : network.patches)
    patches.push_back({{"part", p.part},
                       {"normal", json::array({p.normal.x, p.normal.y, p.normal.z})},
                       {"area", p.area},
                       {"l21", p.distortion},
                       {"prior", p.prior}});
  out["patches"] = std::move(patches);
  json curves = json::array();
  for (const auto& c : network.curves) {
    json beziers = json::array();
    for (const auto& b : c.beziers) {
      json cp = json::array();
      for (const auto& p : b.curve.p) cp.push_back(point(model, p));
      beziers.push_back(std::move(cp));
    }
    auto sidesOf = [](const std::array<uint32_t, 2>& pair) {
      json sides = json::array();
      for (uint32_t p : pair) sides.push_back(p == exo::kNone ? json(nullptr) : json(p));
      return sides;
    };
    // D-exo-21: a curve is a stroke through tangent-continuous junctions; each span between two
    // junctions keeps its own patches and lists the Bézier pieces covering it (first, last).
    json spans = json::array();
    for (const auto& span : c.spans) {
      size_t first = c.beziers.size(), last = 0;
      for (size_t k = 0; k < c.beziers.size(); ++k)
        if (c.beziers[k].first_sample >= span.first_vertex && c.beziers[k].last_sample <= span.last_vertex) {
          first = std::min(first, k);
          last = k;
        }
      spans.push_back({{"patches", sidesOf(span.patches)},
                       {"beziers", first <= last ? json::array({first, last}) : json::array()}});
    }
    curves.push_back({{"type", typeName(c.type)},
                      {"closed", c.closed},
                      {"patches", sidesOf(c.patches)},
                      {"spans", std::move(spans)},
                      {"component", c.component},
                      {"length", c.length / model.world_scale},
                      {"beziers", std::move(beziers)}});
  }
  out["curves"] = std::move(curves);
  // D-exo-24: which level of the network this is: the full network (curve_budget 0) or the one cut
  // to network_curves, with the curve count of the full one.
  out["level"] = {{"curve_budget", network.curve_budget},
                  {"full_curves", network.full_curves},
                  {"curves", network.curves.size()}};
  json timings = json::array();
  for (const auto& t : network.timings) timings.push_back({{"stage", t.name}, {"ms", t.ms}});
  out["timings"] = std::move(timings);
  if (drawing) {
    json d;
    d["width"] = drawing->width;
    d["height"] = drawing->height;
    d["curves_considered"] = drawing->curves_considered;
    json drawn = json::array();
    for (const auto& c : drawing->curves) {
      json pieces = json::array();
      for (const auto& piece : c.pieces) {
        json cubics = json::array();
        for (const auto& cu : piece.cubics) {
          json cp = json::array();
          for (const auto& p : cu.p) cp.push_back(json::array({p[0], p[1]}));
          cubics.push_back(std::move(cp));
        }
        pieces.push_back({{"visible", piece.visible}, {"cubics", std::move(cubics)}});
      }
      drawn.push_back({{"curve", c.curve}, {"type", typeName(c.type)}, {"width_px", c.width_px},
                       {"visible_share", c.visible_share}, {"pieces", std::move(pieces)}});
    }
    d["curves"] = std::move(drawn);
    json outlines = json::array();
    for (const auto& outline : drawing->silhouette) {
      json pts = json::array();
      for (const auto& p : outline) pts.push_back(json::array({p[0], p[1]}));
      outlines.push_back(std::move(pts));
    }
    d["silhouette"] = std::move(outlines);
    d["silhouette_width_px"] = drawing->silhouette_width_px;
    json dt = json::array();
    for (const auto& t : drawing->timings) dt.push_back({{"stage", t.name}, {"ms", t.ms}});
    d["timings"] = std::move(dt);
    out["drawing"] = std::move(d);
  }
  return out;
}

}  // namespace bwthumb::api
