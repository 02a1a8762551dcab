// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/api/params.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <set>
#include <utility>
#include <sstream>

namespace bwthumb::api {

using engine::ErrorCode;
using engine::makeError;

namespace {

std::vector<std::string> splitList(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

std::string lowerCase(std::string s) {
  for (char& c : s)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return s;
}

}  // namespace

std::optional<engine::Format> parseFormat(const std::string& name) {
  return engine::formatByName(name);
}

std::string formatExtension(engine::Format f) {
  return "." + std::string(engine::fileExtension(f));
}

const std::vector<std::string>& renderParamNames() {
  static const std::vector<std::string> kNames = [] {
    std::vector<std::string> names;
    for (const auto& spec : paramTable()) names.emplace_back(spec.name);
    return names;
  }();
  return kNames;
}

engine::Result<RenderParams> parseRenderParams(const KeyValues& kv) {
  RenderParams p;
  std::set<std::string> seen;
  // The style first: it decides which parameters apply.
  for (const auto& [key, value] : kv)
    if (key == "style") {
      auto style = styleByName(lowerCase(value));
      if (!style)
        return badParam("style", "'" + value.substr(0, 16) + "' is not one of " + styleList());
      p.style = *style;
    }
  for (const auto& [key, raw_value] : kv) {
    const ParamSpec* spec = findParam(key);
    if (!spec) return makeError(ErrorCode::kInvalidParameter, "unknown parameter '" + key.substr(0, 40) + "'");
    if (!spec->list && !seen.insert(key).second) return badParam(key, "given more than once");
    if (raw_value.size() > 4096) return badParam(key, "value too long");
    if (!(spec->styles & styleBit(p.style)))
      return badParam(key, "does not apply to style " + std::string(styleName(p.style)));
    const bool caseless = spec->caseless || spec->type == ParamType::kEnum;
    const std::string value = caseless ? lowerCase(raw_value) : raw_value;
    if (spec->list) {
      for (const auto& item : splitList(value))
        if (auto ok = spec->apply(p, *spec, item); !ok) return std::move(ok).error();
    } else if (auto ok = spec->apply(p, *spec, value); !ok) {
      return std::move(ok).error();
    }
  }
  if (p.width.has_value() != p.height.has_value())
    return makeError(ErrorCode::kInvalidParameter, "parameters 'width' and 'height' go together");
  if (p.width && !p.sizes.empty())
    return makeError(ErrorCode::kInvalidParameter, "use either 'size' or 'width'/'height', not both");
  if (p.sizes.size() > 16) return badParam("size", "at most 16 sizes");
  return p;
}

uint32_t defaultInternalLongSide(uint32_t output_long_side) {
  // {largest output long side, analysis long side}, from the agreement table of D-camera-5.
  static constexpr std::pair<uint32_t, uint32_t> kTable[] = {
      {64, 320}, {128, 640}, {256, 640}, {512, 640}, {1024, 1024},
  };
  for (const auto& [out, internal] : kTable)
    if (output_long_side <= out) return internal;
  return kPaperInternalLongSide;
}

uint32_t internalLongSide(const RenderParams& p) {
  if (p.resolution) return *p.resolution;
  if (p.scale) return kPaperInternalLongSide;
  int longest = 0;
  if (p.width) longest = std::max(*p.width, *p.height);
  for (int s : p.sizes) longest = std::max(longest, s);
  if (longest <= 0) longest = 256;
  return defaultInternalLongSide(static_cast<uint32_t>(longest));
}

double defaultMinFeature(uint32_t output_long_side) {
  // {largest output long side, min_feature}: D-quality-1, from the quality table
  // (docs/perf/quality.md) over the corpus.
  static constexpr std::pair<uint32_t, double> kTable[] = {
      {160, 2.0}, {384, 2.5}, {768, 4.0},
  };
  for (const auto& [out, mf] : kTable)
    if (output_long_side <= out) return mf;
  return 5.0;
}

double defaultOutlineWidth(double min_feature) {
  return min_feature;
}

std::vector<engine::OutputRequest> outputRequests(const RenderParams& p, uint32_t internal_long_side) {
  struct Box {
    int w, h;
  };
  std::vector<Box> boxes;
  std::optional<double> width_from_scale;
  if (p.scale) width_from_scale = engine::widthForScale(*p.scale, p.min_feature, internal_long_side);
  if (p.width) {
    boxes.push_back({*p.width, *p.height});
  } else if (!p.sizes.empty()) {
    for (int s : p.sizes) boxes.push_back({s, s});
  } else if (width_from_scale) {
    int n = static_cast<int>(engine::sizeForWidth(*width_from_scale, internal_long_side, p.min_feature));
    boxes.push_back({n, n});
  } else {
    boxes.push_back({256, 256});
  }
  std::vector<engine::OutputRequest> out;
  for (const Box& b : boxes)
    for (engine::Format f : p.formats) {
      if (p.style == Style::kFill && &b != &boxes.front() &&
          (f == engine::Format::kGlb || f == engine::Format::kJson))
        continue;  // the stylized model and its structures do not depend on the box
      engine::OutputRequest r;
      r.format = f;
      r.width = b.w;
      r.height = b.h;
      const uint32_t long_side = static_cast<uint32_t>(std::max(b.w, b.h));
      if (width_from_scale) {
        r.width_px = *width_from_scale;
      } else if (p.resolution) {  // the paper's path at a chosen analysis resolution
        r.width_px = engine::widthForSize(long_side, internal_long_side, p.min_feature);
      } else {  // D-quality-1/-2: the size policy
        const double mf = p.min_feature_given ? p.min_feature : defaultMinFeature(long_side);
        r.width_px = engine::widthForSize(long_side, internal_long_side, mf);
        r.outline_px = engine::widthForSize(long_side, internal_long_side, defaultOutlineWidth(mf));
        // D-quality-4: runs within 3 analysis px (across the 1-px clearance either side of a
        // patch boundary, junctions, small breaks) are one line for the length test.
        r.feature_lines.chain_gap_px = 3;
        r.feature_lines.alike_congruent = true;  // D-quality-8
        // D-quality-9 up to 3-px strokes (the default at sizes <= 384 px); wider strokes only for
        // an explicit min_feature, with D-quality-12's guards (at the default 1024 px they cost
        // +6-21% CPU per thumbnail even after D-quality-14).
        r.clean_stroke_px = mf < 4 || p.min_feature_given ? mf : 0;
        r.clean_keep_parts = mf >= 4;
        r.separate_bases = true;       // D-quality-5
        r.layout.tie_congruent = true;  // D-quality-6
        r.alike_halo_tolerance = 0.2;   // D-quality-10
        r.alike_pixels_tolerance = 0.2;             // D-quality-13
        r.feature_lines.non_manifold_edges = true;  // D-sharp-2
        r.masses = true;                            // D-quality-20
        // D-sharp-3: a bevel narrower than one output pixel is a sharp edge at this size.
        r.feature_lines.bevel_px = engine::widthForSize(long_side, internal_long_side, 1.0);
      }
      r.background = p.background;
      r.invert = p.invert;
      r.fixed = p.fix;
      out.push_back(r);
    }
  return out;
}

engine::AnalysisOptions analysisOptions(const RenderParams& p) {
  engine::AnalysisOptions o;
  o.load.scene = p.scene;
  o.view = p.view;
  o.view.auto_azimuth = p.auto_view && !p.azimuth_given;
  o.view.auto_elevation = p.auto_view && !p.elevation_given;
  o.internal_long_side = internalLongSide(p);
  if (p.width) o.aspect = static_cast<double>(*p.width) / *p.height;
  return o;
}

std::string canonicalParams(const RenderParams& p) {
  std::ostringstream os;
  os.precision(10);
  os << kParamsVersion;
  for (const auto& spec : paramTable()) {
    if (!(spec.styles & styleBit(p.style))) continue;
    os << ';' << spec.name << '=';
    spec.canonical(p, os);
  }
  return os.str();
}

}  // namespace bwthumb::api
