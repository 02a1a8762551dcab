// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/api/param_table.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>

#include "bwthumb/api/params.h"

namespace bwthumb::api {

using engine::ErrorCode;
using engine::makeError;
using engine::Ok;
using engine::Status;

std::optional<Style> styleByName(std::string_view name) {
  for (const auto& s : kStyles)
    if (s.name == name) return s.style;
  return std::nullopt;
}

std::string_view styleName(Style style) {
  for (const auto& s : kStyles)
    if (s.style == style) return s.name;
  return "bw";
}

std::string styleList() {
  std::string out;
  for (const auto& s : kStyles) out += (out.empty() ? "" : ", ") + std::string(s.name);
  return out;
}

engine::Error badParam(std::string_view name, const std::string& why) {
  return makeError(ErrorCode::kInvalidParameter, "parameter '" + std::string(name) + "': " + why);
}

namespace {

std::string shown(const std::string& value, size_t n = 32) { return value.substr(0, n); }

std::string rangeText(double lo, double hi) {
  std::ostringstream os;
  os << "must be within [" << lo << ", " << hi << "]";
  return os.str();
}

std::string listOf(const std::vector<std::string_view>& values) {
  std::string out;
  for (size_t i = 0; i < values.size(); ++i) out += (i ? ", " : "") + std::string(values[i]);
  return out;
}

// "must be A or B" for two values, else "'x' is not one of A, B, C".
std::string enumError(const ParamSpec& spec, const std::string& value) {
  if (spec.values.size() == 2)
    return "must be " + std::string(spec.values[0]) + " or " + std::string(spec.values[1]);
  return "'" + value.substr(0, 16) + "' is not one of " + listOf(spec.values);
}

// Spellings accepted besides a canonical enum value.
struct Alias {
  std::string_view param, alias, canonical;
};
constexpr Alias kAliases[] = {
    {"format", "grey", "gray"}, {"projection", "ortho", "orthographic"},
    {"up", "+y", "y"},          {"up", "+z", "z"},
};

}  // namespace

engine::Result<long long> parseInteger(const ParamSpec& spec, const std::string& value) {
  long long v = 0;
  if (value.empty() || value.size() > 18) return badParam(spec.name, "'" + shown(value) + "' is not an integer");
  auto [p, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
  if (ec != std::errc() || p != value.data() + value.size())
    return badParam(spec.name, "'" + shown(value) + "' is not an integer");
  if (static_cast<double>(v) < spec.min || static_cast<double>(v) > spec.max)
    return badParam(spec.name, "must be within [" + std::to_string(static_cast<long long>(spec.min)) + ", " +
                                   std::to_string(static_cast<long long>(spec.max)) + "]");
  return v;
}

engine::Result<double> parseNumber(const ParamSpec& spec, const std::string& value) {
  double v = 0;
  if (value.empty() || value.size() > 32) return badParam(spec.name, "'" + shown(value) + "' is not a number");
  auto [p, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
  if (ec != std::errc() || p != value.data() + value.size() || !std::isfinite(v))
    return badParam(spec.name, "'" + shown(value) + "' is not a number");
  if (v < spec.min || v > spec.max) return badParam(spec.name, rangeText(spec.min, spec.max));
  return v;
}

engine::Result<bool> parseBoolean(const ParamSpec& spec, const std::string& value) {
  if (value.empty() || value == "1" || value == "true" || value == "yes" || value == "on") return true;
  if (value == "0" || value == "false" || value == "no" || value == "off") return false;
  return badParam(spec.name, "must be true or false (also 1/0, yes/no, on/off; empty means true)");
}

engine::Result<size_t> parseEnum(const ParamSpec& spec, const std::string& value) {
  std::string_view v = value;
  for (const auto& a : kAliases)
    if (a.param == spec.name && a.alias == v) v = a.canonical;
  for (size_t i = 0; i < spec.values.size(); ++i)
    if (spec.values[i] == v) return i;
  return badParam(spec.name, enumError(spec, value));
}

namespace {

// Row helpers: the typed value of one item, then a plain store.
template <class F>
Status withInteger(const ParamSpec& spec, const std::string& value, F store) {
  auto v = parseInteger(spec, value);
  if (!v) return std::move(v).error();
  store(*v);
  return Ok{};
}
template <class F>
Status withNumber(const ParamSpec& spec, const std::string& value, F store) {
  auto v = parseNumber(spec, value);
  if (!v) return std::move(v).error();
  store(*v);
  return Ok{};
}
template <class F>
Status withEnum(const ParamSpec& spec, const std::string& value, F store) {
  auto v = parseEnum(spec, value);
  if (!v) return std::move(v).error();
  store(*v);
  return Ok{};
}

constexpr double kMaxSide = 16384;

// The style row's values: kStyles in order (its apply maps the index back to kStyles).
std::vector<std::string_view> styleNames() {
  std::vector<std::string_view> names;
  for (const auto& s : kStyles) names.push_back(s.name);
  return names;
}  // parse bound; Limits bound the render (ParamSpec::limit)

// The fill style's rows (engine::fill::FillOptions; lengths are fractions of the model's longest
// side, styles/fill/fill.h).
std::vector<std::string_view> patternValues() {
  std::vector<std::string_view> names{"auto"};
  for (auto pattern : engine::fill::kAllPatterns) names.push_back(engine::fill::patternName(pattern));
  return names;
}

// A length option of FillOptions in [0, max].
template <double engine::fill::FillOptions::*kMember>
ParamSpec fillLength(std::string_view name, std::string_view default_value, double max,
                     std::string_view doc) {
  return {
      .name = name, .type = ParamType::kNumber, .min = 0, .max = max, .default_value = default_value,
      .styles = styleBit(Style::kFill), .metavar = "F", .doc = doc,
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withNumber(s, v, [&](double x) { p.fill.*kMember = x; });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.fill.*kMember; },
  };
}

void addFillRows(std::vector<ParamSpec>* t) {
  constexpr unsigned kFill = styleBit(Style::kFill);
  t->push_back({
      .name = "pattern", .type = ParamType::kEnum, .values = patternValues(), .default_value = "auto",
      .styles = kFill, .metavar = "auto|PATTERN",
      .doc = "Fill pattern of every segment: auto (the top-ranked pattern per segment, §5.3) or one of "
             "parallel_planes, crossed_planes, rings, tubes, splines, spirals, voronoi, branches.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withEnum(s, v, [&](size_t i) {
          if (i == 0) p.fill.pattern.reset();
          else p.fill.pattern = engine::fill::kAllPatterns[i - 1];
        });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) {
        os << (p.fill.pattern ? engine::fill::patternName(*p.fill.pattern) : "auto");
      },
  });
  t->push_back({
      .name = "segment_pattern", .type = ParamType::kString, .list = true, .styles = kFill,
      .metavar = "SEGMENT=PATTERN",
      .doc = "Pattern of one segment, overriding pattern: SEGMENT=PATTERN, comma list or repeated; "
             "segment indices and their ranking from format=json.",
      .caseless = true,
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& item) {
        const auto eq = item.find('=');
        if (eq == std::string::npos) return Status(badParam(s.name, "must be SEGMENT=PATTERN"));
        ParamSpec id_spec = s;
        id_spec.min = 0;
        id_spec.max = 1023;
        auto id = parseInteger(id_spec, item.substr(0, eq));
        if (!id) return Status(std::move(id).error());
        const auto pattern = engine::fill::patternByName(item.substr(eq + 1));
        if (!pattern)
          return Status(badParam(s.name, "'" + item.substr(eq + 1, 16) + "' is not a pattern"));
        p.fill.segment_pattern[static_cast<uint32_t>(*id)] = *pattern;
        return Status(Ok{});
      },
      .canonical = [](const RenderParams& p, std::ostream& os) {
        for (const auto& [seg, pattern] : p.fill.segment_pattern)
          os << seg << '=' << engine::fill::patternName(pattern) << ',';
      },
  });
  t->push_back({
      .name = "seed", .type = ParamType::kInteger, .min = 0, .max = 4294967295.0, .default_value = "1",
      .styles = kFill, .metavar = "N",
      .doc = "Random seed of every random choice (RANSAC, samples, Voronoi seeds); equal seeds give "
             "equal bytes.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.fill.seed = static_cast<uint64_t>(n); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.fill.seed; },
  });
  t->push_back({
      .name = "printable", .type = ParamType::kBoolean, .default_value = "false", .styles = kFill,
      .doc = "One closed, manifold piece for 3D printing: the pattern pieces joined by connectors "
             "(docs/decisions/fill.md D-fill-6).",
      .caseless = true,
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        auto b = parseBoolean(s, v);
        if (!b) return Status(std::move(b).error());
        p.fill.printable = *b;
        return Status(Ok{});
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.fill.printable; },
  });
  using engine::fill::FillOptions;
  t->push_back(fillLength<&FillOptions::spacing>(
      "spacing", "0", 1,
      "Pattern spacing along the main axis, as a fraction of the model's longest side; 0: from the "
      "segment's PCA eigenvalues (§5.1)."));
  t->push_back(fillLength<&FillOptions::thickness>(
      "thickness", "0", 0.5,
      "Wall and tube diameter, as a fraction of the model's longest side; 0: 2.5 voxels."));
  t->push_back(fillLength<&FillOptions::epsilon>(
      "epsilon", "0.01", 0.5,
      "Depth of the growth band below the surface (ε of §6.1), as a fraction of the model's longest "
      "side."));
  t->push_back(fillLength<&FillOptions::min_wall>(
      "min_wall", "0.008", 0.1,
      "With printable: minimum wall and connector diameter, as a fraction of the model's longest "
      "side."));
  t->push_back({
      .name = "voxels", .type = ParamType::kInteger, .min = 16, .max = 512, .default_value = "192",
      .styles = kFill, .metavar = "N",
      .doc = "Grid resolution: voxels along the longest side of the model's bounding box (the "
             "requested detail; time and memory grow with its cube). The server's max_fill_voxels "
             "bounds it (384 by default).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.fill.resolution = static_cast<uint32_t>(n); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.fill.resolution; },
  });
  t->push_back({
      .name = "max_segments", .type = ParamType::kInteger, .min = 1, .max = 1024, .default_value = "48",
      .styles = kFill, .metavar = "N",
      .doc = "At most this many segments (connected components by area; smaller ones join the "
             "nearest kept segment, §4).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.fill.max_segments = static_cast<uint32_t>(n); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.fill.max_segments; },
  });
}

std::vector<ParamSpec> makeTable() {
  std::vector<ParamSpec> t;
  t.push_back({
      .name = "style", .type = ParamType::kEnum, .values = styleNames(), .default_value = "bw",
      .metavar = "bw|exoskeleton|fill",
      .doc = "Abstraction style: bw (black-and-white masses, the default), exoskeleton (a line "
             "drawing of the model's curve network: part boundaries and normal-based features) or "
             "fill (a new 3D model made of fill patterns: format=glb, or its B&W thumbnail).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withEnum(s, v, [&](size_t i) { p.style = kStyles[i].style; });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << styleName(p.style); },
  });
  t.push_back({
      .name = "size", .type = ParamType::kInteger, .list = true, .min = 1, .max = kMaxSide,
      .default_value = "256", .metavar = "N[,N..]", .limit = "max_output_side",
      .doc = "Output size N (square N×N box), or a comma list of sizes sharing one analysis (e.g. "
             "64,256). Default 256.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.sizes.push_back(static_cast<int>(n)); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) {
        for (int s : p.sizes) os << s << ',';
      },
  });
  for (std::string_view side : {"width", "height"}) {
    const bool is_width = side == "width";
    t.push_back({
        .name = side, .type = ParamType::kInteger, .min = 1, .max = kMaxSide, .metavar = is_width ? "W" : "H",
        .limit = "max_output_side",
        .doc = is_width ? "Output box width in pixels (with height)." : "Output box height in pixels (with width).",
        .apply = is_width ? +[](RenderParams& p, const ParamSpec& s, const std::string& v) {
                   return withInteger(s, v, [&](long long n) { p.width = static_cast<int>(n); });
                 }
                          : +[](RenderParams& p, const ParamSpec& s, const std::string& v) {
                   return withInteger(s, v, [&](long long n) { p.height = static_cast<int>(n); });
                 },
        .canonical = is_width ? +[](const RenderParams& p, std::ostream& os) {
                       if (p.width) os << *p.width;
                     }
                              : +[](const RenderParams& p, std::ostream& os) {
                       if (p.height) os << *p.height;
                     },
    });
  }
  t.push_back({
      .name = "scale", .type = ParamType::kNumber, .min = 0, .max = 1, .styles = styleBit(Style::kBw), .metavar = "S",
      .doc = "Scale s in [0,1] (paper §6.3): Width = 35 − 30·s analysis pixels; without size, the "
             "output size is 5·1600/Width.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withNumber(s, v, [&](double x) { p.scale = x; });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) {
        if (p.scale) os << *p.scale;
      },
  });
  t.push_back({
      .name = "min_feature", .type = ParamType::kNumber, .min = 0.5, .max = 64, .metavar = "PX",
      .doc = "Minimum recognisable width in output pixels. Default: the size policy (docs/decisions/quality.md "
             "D-quality-1: 2 "
             "up to 160 px, 2.5 up to 384, 4 up to 768, 5 above; with closed outline, chained feature "
             "lines, white bases and congruent colours); 5 with scale or resolution (the paper).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withNumber(s, v, [&](double x) {
          p.min_feature = x;
          p.min_feature_given = true;
        });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) {
        if (p.min_feature_given || p.scale || p.resolution) os << p.min_feature;
        else os << "policy";
      },
  });
  t.push_back({
      .name = "format", .type = ParamType::kEnum, .list = true, .values = {"png", "gray", "svg", "json", "glb"},
      .metavar = "png|gray|svg|json|glb[,..]",
      .doc = "Output format(s): png (1-bit), gray (8-bit anti-aliased), svg (Potrace), json (patch graph "
             "and labels; style=fill: segments, evidence, ranking and parameters), glb (style=fill: the "
             "stylized model; style=exoskeleton: the coarse mesh of its patches). Comma list allowed. "
             "Default: from Accept, else png.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        auto f = parseFormat(v);
        if (!f) return Status(badParam(s.name, enumError(s, v)));
        if (*f == engine::Format::kGlb && p.style != Style::kFill && p.style != Style::kExoskeleton)
          return Status(badParam(s.name, "glb is made only by style=fill and style=exoskeleton"));
        if (std::find(p.formats.begin(), p.formats.end(), *f) == p.formats.end()) p.formats.push_back(*f);
        return Status(Ok{});
      },
      .canonical = [](const RenderParams& p, std::ostream& os) {
        for (auto f : p.formats) os << engine::formatName(f) << ',';
      },
  });
  t.push_back({
      .name = "view", .type = ParamType::kEnum, .values = {"fixed", "auto"}, .default_value = "fixed",
      .metavar = "fixed|auto",
      .doc = "fixed: azimuth and elevation as given (default 35°, 25°); auto: chosen per model among "
             "32 views of the upper hemisphere by low-resolution ray casts (docs/decisions/camera-render.md "
             "D-camera-8); an explicit azimuth or elevation still wins. The angles used are returned in "
             "X-Bwthumb-View.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withEnum(s, v, [&](size_t i) { p.auto_view = i == 1; });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << (p.auto_view ? "auto" : "fixed"); },
  });
  t.push_back({
      .name = "azimuth", .type = ParamType::kNumber, .min = -360, .max = 360, .default_value = "35",
      .metavar = "D", .doc = "Camera azimuth in degrees around the up axis; 0 looks at the model's front (+Z).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withNumber(s, v, [&](double x) {
          p.view.azimuth_deg = x;
          p.azimuth_given = true;
        });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) {
        if (p.auto_view && !p.azimuth_given) os << "auto";
        else os << p.view.azimuth_deg;
      },
  });
  t.push_back({
      .name = "elevation", .type = ParamType::kNumber, .min = -90, .max = 90, .default_value = "25",
      .metavar = "D", .doc = "Camera elevation in degrees above the horizon.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withNumber(s, v, [&](double x) {
          p.view.elevation_deg = x;
          p.elevation_given = true;
        });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) {
        if (p.auto_view && !p.elevation_given) os << "auto";
        else os << p.view.elevation_deg;
      },
  });
  t.push_back({
      .name = "roll", .type = ParamType::kNumber, .min = -360, .max = 360, .default_value = "0",
      .metavar = "D", .doc = "Image roll in degrees about the view direction.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withNumber(s, v, [&](double x) { p.view.roll_deg = x; });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.view.roll_deg; },
  });
  t.push_back({
      .name = "projection", .type = ParamType::kEnum, .values = {"perspective", "orthographic"},
      .default_value = "perspective", .metavar = "perspective|orthographic",
      .doc = "perspective (distance 5, 60° field of view, paper §5.2) or orthographic.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withEnum(s, v, [&](size_t i) {
          p.view.projection = i == 0 ? engine::Projection::kPerspective : engine::Projection::kOrthographic;
        });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << static_cast<int>(p.view.projection); },
  });
  t.push_back({
      .name = "up", .type = ParamType::kEnum, .values = {"format", "y", "z", "auto"}, .default_value = "format",
      .metavar = "format|y|z|auto",
      .doc = "Up axis of the model: format (the input format's convention: z for STL and 3MF, y for glTF, "
             "OBJ, PLY and OFF), y, z, or auto (detected from the geometry: the most stable resting pose, "
             "docs/decisions/camera-render.md D-camera-7). The axis used is returned in X-Bwthumb-View.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withEnum(s, v, [&](size_t i) {
          constexpr engine::UpAxis kAxes[] = {engine::UpAxis::kFromFormat, engine::UpAxis::kY,
                                              engine::UpAxis::kZ, engine::UpAxis::kAuto};
          p.view.up = kAxes[i];
        });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << static_cast<int>(p.view.up); },
  });
  t.push_back({
      .name = "scene", .type = ParamType::kInteger, .min = 0, .max = 1 << 20, .metavar = "N",
      .doc = "glTF scene index (default: the file's scene).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.scene = static_cast<int>(n); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << (p.scene ? *p.scene : -1); },
  });
  t.push_back({
      .name = "background", .type = ParamType::kEnum, .values = {"white", "transparent"},
      .default_value = "white", .styles = styleBit(Style::kBw) | styleBit(Style::kFill),
      .metavar = "white|transparent", .doc = "white or transparent.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withEnum(s, v, [&](size_t i) {
          p.background = i == 0 ? engine::Background::kWhite : engine::Background::kTransparent;
        });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << static_cast<int>(p.background); },
  });
  t.push_back({
      .name = "invert", .type = ParamType::kBoolean, .default_value = "false",
      .styles = styleBit(Style::kBw) | styleBit(Style::kFill), .doc = "Swap black and white of the shape.",
      .caseless = true,
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        auto b = parseBoolean(s, v);
        if (!b) return Status(std::move(b).error());
        p.invert = *b;
        return Status(Ok{});
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.invert; },
  });
  t.push_back({
      .name = "fix", .type = ParamType::kString, .list = true, .styles = styleBit(Style::kBw), .metavar = "COMPONENT=black|white",
      .doc = "Colour constraints (§6.4): COMPONENT=black|white, comma list or repeated; component ids "
             "from the json format or `bwthumb inspect`.",
      .caseless = true,
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& item) {
        auto eq = item.find('=');
        if (eq == std::string::npos) return Status(badParam(s.name, "must be COMPONENT=black|white"));
        ParamSpec id_spec = s;
        id_spec.min = 0;
        id_spec.max = 1 << 30;
        auto id = parseInteger(id_spec, item.substr(0, eq));
        if (!id) return Status(std::move(id).error());
        const std::string colour = item.substr(eq + 1);
        if (colour == "black") p.fix[static_cast<uint32_t>(*id)] = engine::kBlack;
        else if (colour == "white") p.fix[static_cast<uint32_t>(*id)] = engine::kWhite;
        else return Status(badParam(s.name, "colour must be black or white"));
        return Status(Ok{});
      },
      .canonical = [](const RenderParams& p, std::ostream& os) {
        for (const auto& [c, col] : p.fix) os << c << '=' << static_cast<int>(col) << ',';
      },
  });
  t.push_back({
      .name = "resolution", .type = ParamType::kInteger, .min = 64, .max = kMaxSide,
      .styles = styleBit(Style::kBw) | styleBit(Style::kFill), .metavar = "PX",
      .limit = "max_internal_side",
      .doc = "Analysis long side in pixels (default: the output-size policy of docs/decisions/camera-render.md D-camera-5, "
             "e.g. 640 for a 256-px output; 1600 as in §5.2 with scale=; resolution=1600 restores the paper everywhere).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.resolution = static_cast<uint32_t>(n); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << internalLongSide(p); },
  });
  // style=exoskeleton only (docs/decisions/exoskeleton.md D-exo-13): the paper's GUI choices.
  t.push_back({
      .name = "order", .type = ParamType::kEnum, .values = {"extremities", "core"},
      .default_value = "extremities", .styles = styleBit(Style::kExoskeleton), .metavar = "extremities|core",
      .doc = "Select-and-propagate order of the parts (paper §4.2, Figure 4): extremities (roots at the "
             "extremity parts, breadth first inwards) or core (from the most central part outwards).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withEnum(s, v, [&](size_t i) {
          p.exo.order = i == 0 ? engine::exo::Order::kExtremities : engine::exo::Order::kCore;
        });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << static_cast<int>(p.exo.order); },
  });
  t.push_back({
      .name = "hidden", .type = ParamType::kEnum, .values = {"none", "dashed"}, .default_value = "none",
      .styles = styleBit(Style::kExoskeleton), .metavar = "none|dashed",
      .doc = "Curve pieces hidden behind the model: none (omitted) or dashed (thinner, mid grey, dashed).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withEnum(s, v, [&](size_t i) {
          p.exo.hidden = i == 0 ? engine::exo::Hidden::kOmit : engine::exo::Hidden::kDashed;
        });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << static_cast<int>(p.exo.hidden); },
  });
  t.push_back({
      .name = "part_patches", .type = ParamType::kInteger, .min = 1, .max = 64, .default_value = "6",
      .styles = styleBit(Style::kExoskeleton), .metavar = "N",
      .doc = "Patches per part up to which S-VSA inserts new ones (paper §4.3, Algorithm 1: the paper's "
             "per-part count); the patches of prior arcs count and are always kept. Fewer patches give "
             "fewer normal-based curves.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.exo.part_patches = static_cast<uint32_t>(n); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.exo.part_patches; },
  });
  t.push_back({
      .name = "patch_budget", .type = ParamType::kInteger, .min = 0, .max = 1 << 20, .default_value = "0",
      .styles = styleBit(Style::kExoskeleton), .metavar = "N",
      .doc = "Patches of the whole model after greedy merging within parts (Algorithm 1 line 14); 0 "
             "keeps every patch.",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.exo.patch_budget = static_cast<uint32_t>(n); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.exo.patch_budget; },
  });
  t.push_back({
      .name = "max_curves", .type = ParamType::kInteger, .min = 0, .max = 100000, .default_value = "0",
      .styles = styleBit(Style::kExoskeleton), .metavar = "N",
      .doc = "Most curves drawn per output, the most important first (perceptual, long and sharp); 0: "
             "the size policy (docs/decisions/exoskeleton.md D-exo-9).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.exo.max_curves = static_cast<uint32_t>(n); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.exo.max_curves; },
  });
  t.push_back({
      .name = "network_curves", .type = ParamType::kInteger, .min = 0, .max = 100000,
      .default_value = "0", .styles = styleBit(Style::kExoskeleton), .metavar = "N",
      .doc = "Most curves in the network itself (D-exo-24: adjacent patches merged in the paper's greedy "
             "order, boundaries without sharp edges first, then the cut that loses the least sharp and "
             "boundary length; the paper's abstractions have 10-100); the json's level states the budget "
             "and the full network's curve count; 0: the full network, only max_curves' drawing budget "
             "(the default, D-exo-20).",
      .apply = [](RenderParams& p, const ParamSpec& s, const std::string& v) {
        return withInteger(s, v, [&](long long n) { p.exo.network_curves = static_cast<uint32_t>(n); });
      },
      .canonical = [](const RenderParams& p, std::ostream& os) { os << p.exo.network_curves; },
  });
  addFillRows(&t);
  return t;
}

}  // namespace

const std::vector<ParamSpec>& paramTable() {
  static const std::vector<ParamSpec> kTable = makeTable();
  return kTable;
}

const ParamSpec* findParam(std::string_view name) {
  for (const auto& spec : paramTable())
    if (spec.name == name) return &spec;
  return nullptr;
}

std::string cliOptionsUsage() {
  std::string out;
  for (const auto& spec : paramTable()) {
    std::string flag = "--" + std::string(spec.name);
    for (char& c : flag)
      if (c == '_') c = '-';
    std::string line = "  " + flag;
    if (spec.type != ParamType::kBoolean) line += " " + std::string(spec.metavar);
    if (line.size() < 34) line.resize(34, ' ');
    else line += "  ";
    std::string_view doc = spec.doc;
    if (auto dot = doc.find(". "); dot != std::string_view::npos) doc = doc.substr(0, dot + 1);
    out += line + std::string(doc) + "\n";
  }
  return out;
}

}  // namespace bwthumb::api
