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

constexpr int kMaxSide = 16384;

engine::Error bad(const std::string& name, const std::string& why) {
  return makeError(ErrorCode::kInvalidParameter, "parameter '" + name + "': " + why);
}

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

std::optional<double> toDouble(const std::string& s) {
  if (s.empty() || s.size() > 32) return std::nullopt;
  double v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<long long> toInt(const std::string& s) {
  if (s.empty() || s.size() > 18) return std::nullopt;
  long long v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) return std::nullopt;
  return v;
}

engine::Result<double> number(const std::string& name, const std::string& value, double lo, double hi) {
  auto v = toDouble(value);
  if (!v) return bad(name, "'" + value.substr(0, 32) + "' is not a number");
  if (*v < lo || *v > hi) {
    std::ostringstream os;
    os << "must be within [" << lo << ", " << hi << "]";
    return bad(name, os.str());
  }
  return *v;
}

engine::Result<int> integer(const std::string& name, const std::string& value, long long lo, long long hi) {
  auto v = toInt(value);
  if (!v) return bad(name, "'" + value.substr(0, 32) + "' is not an integer");
  if (*v < lo || *v > hi)
    return bad(name, "must be within [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return static_cast<int>(*v);
}

// Booleans and enumerations are case-insensitive (the caller lower-cases them).
engine::Result<bool> boolean(const std::string& name, const std::string& value) {
  if (value.empty() || value == "1" || value == "true" || value == "yes" || value == "on") return true;
  if (value == "0" || value == "false" || value == "no" || value == "off") return false;
  return bad(name, "must be true or false (also 1/0, yes/no, on/off; empty means true)");
}

std::string lowerCase(std::string s) {
  for (char& c : s)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return s;
}

}  // namespace

std::optional<engine::Format> parseFormat(const std::string& name) {
  auto f = engine::formatByName(name);
  if (f == engine::Format::kGlb) return std::nullopt;  // the B&W style draws no 3D model
  return f;
}

const char* formatName(engine::Format f) { return engine::formatName(f).data(); }

std::string formatExtension(engine::Format f) {
  return "." + std::string(engine::fileExtension(f));
}

const std::vector<std::string>& renderParamNames() {
  static const std::vector<std::string> kNames{
      "size",      "width",   "height",     "scale", "min_feature", "format", "azimuth",
      "elevation", "roll",    "projection", "up",    "scene",       "background",
      "invert",    "fix",     "resolution"};
  return kNames;
}

engine::Result<RenderParams> parseRenderParams(const KeyValues& kv) {
  RenderParams p;
  std::set<std::string> seen;
  static const std::set<std::string> kLists{"size", "format", "fix"};
  const auto& names = renderParamNames();
  static const std::set<std::string> kCaseless{"format", "projection", "up", "background", "invert", "fix"};
  for (const auto& [key, raw_value] : kv) {
    const std::string value = kCaseless.count(key) ? lowerCase(raw_value) : raw_value;
    if (std::find(names.begin(), names.end(), key) == names.end()) {
      std::string shown = key.substr(0, 40);
      return makeError(ErrorCode::kInvalidParameter, "unknown parameter '" + shown + "'");
    }
    if (!kLists.count(key) && !seen.insert(key).second) return bad(key, "given more than once");
    if (value.size() > 4096) return bad(key, "value too long");

    if (key == "size") {
      for (const auto& item : splitList(value)) {
        auto v = integer(key, item, 1, kMaxSide);
        if (!v) return std::move(v).error();
        p.sizes.push_back(*v);
      }
    } else if (key == "width" || key == "height") {
      auto v = integer(key, value, 1, kMaxSide);
      if (!v) return std::move(v).error();
      (key == "width" ? p.width : p.height) = *v;
    } else if (key == "scale") {
      auto v = number(key, value, 0, 1);
      if (!v) return std::move(v).error();
      p.scale = *v;
    } else if (key == "min_feature") {
      auto v = number(key, value, 0.5, 64);
      if (!v) return std::move(v).error();
      p.min_feature = *v;
      p.min_feature_given = true;
    } else if (key == "format") {
      for (const auto& item : splitList(value)) {
        auto f = parseFormat(item);
        if (!f) return bad(key, "'" + item.substr(0, 16) + "' is not one of png, gray, svg, json");
        if (std::find(p.formats.begin(), p.formats.end(), *f) == p.formats.end()) p.formats.push_back(*f);
      }
    } else if (key == "azimuth" || key == "roll") {
      auto v = number(key, value, -360, 360);
      if (!v) return std::move(v).error();
      (key == "azimuth" ? p.view.azimuth_deg : p.view.roll_deg) = *v;
    } else if (key == "elevation") {
      auto v = number(key, value, -90, 90);
      if (!v) return std::move(v).error();
      p.view.elevation_deg = *v;
    } else if (key == "projection") {
      if (value == "perspective") p.view.projection = engine::Projection::kPerspective;
      else if (value == "orthographic" || value == "ortho") p.view.projection = engine::Projection::kOrthographic;
      else return bad(key, "must be perspective or orthographic");
    } else if (key == "up") {
      if (value == "y" || value == "+y") p.view.up = engine::UpAxis::kY;
      else if (value == "z" || value == "+z") p.view.up = engine::UpAxis::kZ;
      else return bad(key, "must be y or z");
    } else if (key == "scene") {
      auto v = integer(key, value, 0, 1 << 20);
      if (!v) return std::move(v).error();
      p.scene = *v;
    } else if (key == "background") {
      if (value == "white") p.background = engine::Background::kWhite;
      else if (value == "transparent") p.background = engine::Background::kTransparent;
      else return bad(key, "must be white or transparent");
    } else if (key == "invert") {
      auto v = boolean(key, value);
      if (!v) return std::move(v).error();
      p.invert = *v;
    } else if (key == "fix") {
      for (const auto& item : splitList(value)) {
        auto eq = item.find('=');
        if (eq == std::string::npos) return bad(key, "must be COMPONENT=black|white");
        auto id = integer(key, item.substr(0, eq), 0, 1 << 30);
        if (!id) return std::move(id).error();
        std::string colour = item.substr(eq + 1);
        if (colour == "black") p.fix[static_cast<uint32_t>(*id)] = engine::kBlack;
        else if (colour == "white") p.fix[static_cast<uint32_t>(*id)] = engine::kWhite;
        else return bad(key, "colour must be black or white");
      }
    } else if (key == "resolution") {
      auto v = integer(key, value, 64, kMaxSide);
      if (!v) return std::move(v).error();
      p.resolution = static_cast<uint32_t>(*v);
    }
  }
  if (p.width.has_value() != p.height.has_value())
    return makeError(ErrorCode::kInvalidParameter, "parameters 'width' and 'height' go together");
  if (p.width && !p.sizes.empty())
    return makeError(ErrorCode::kInvalidParameter, "use either 'size' or 'width'/'height', not both");
  if (p.sizes.size() > 16) return bad("size", "at most 16 sizes");
  return p;
}

uint32_t defaultInternalLongSide(uint32_t output_long_side) {
  // {largest output long side, analysis long side}, from the agreement table of D-perf-1.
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
        r.separate_bases = true;       // D-quality-5
        r.layout.tie_congruent = true;  // D-quality-6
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
  o.internal_long_side = internalLongSide(p);
  if (p.width) o.aspect = static_cast<double>(*p.width) / *p.height;
  return o;
}

std::string canonicalParams(const RenderParams& p) {
  std::ostringstream os;
  os.precision(10);
  os << "v1";
  os << ";size=";
  for (int s : p.sizes) os << s << ',';
  if (p.width) os << ";box=" << *p.width << 'x' << *p.height;
  if (p.scale) os << ";scale=" << *p.scale;
  os << ";min_feature=";
  if (p.min_feature_given || p.scale || p.resolution) os << p.min_feature;
  else os << "policy";
  os << ";format=";
  for (auto f : p.formats) os << api::formatName(f) << ',';
  os << ";az=" << p.view.azimuth_deg << ";el=" << p.view.elevation_deg << ";roll=" << p.view.roll_deg
     << ";proj=" << static_cast<int>(p.view.projection) << ";up=" << static_cast<int>(p.view.up)
     << ";scene=" << (p.scene ? *p.scene : -1) << ";bg=" << static_cast<int>(p.background)
     << ";invert=" << p.invert << ";res=" << internalLongSide(p) << ";fix=";
  for (const auto& [c, col] : p.fix) os << c << '=' << static_cast<int>(col) << ',';
  return os.str();
}

}  // namespace bwthumb::api
