// SPDX-License-Identifier: GPL-3.0-or-later
// The parameter table (api/param_table.h) against api/openapi.json, both ways, and the table's own
// consistency: every row parses its documented default, rejects values outside its range, and
// changes the canonical form when its value changes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "bwthumb/api/param_table.h"
#include "bwthumb/api/params.h"

namespace bwthumb::api {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json openApi() {
  std::ifstream in(fs::path(BWTHUMB_SOURCE_DIR) / "api" / "openapi.json");
  std::stringstream ss;
  ss << in.rdbuf();
  return json::parse(ss.str());
}

std::string typeName(const ParamSpec& spec) {
  if (spec.list) return "string";  // comma lists travel as text
  switch (spec.type) {
    case ParamType::kInteger: return "integer";
    case ParamType::kNumber: return "number";
    case ParamType::kBoolean: return "boolean";
    case ParamType::kEnum:
    case ParamType::kString: return "string";
  }
  return "?";
}

// The documented default as the table spells it.
std::string defaultText(const json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  std::ostringstream os;
  os << v.get<double>();
  return os.str();
}

TEST(ParamTable, MatchesOpenApiBothWays) {
  const json doc = openApi();
  const json& components = doc["components"]["parameters"];
  std::set<std::string> documented, tabled;
  for (const auto& [name, p] : components.items()) {
    if (p.value("in", "") != "query") continue;
    documented.insert(name);
    EXPECT_EQ(p.value("name", ""), name);
  }
  for (const auto& spec : paramTable()) {
    const std::string name(spec.name);
    tabled.insert(name);
    ASSERT_TRUE(components.contains(name)) << name << " is in the table but not in openapi.json";
    const json& p = components[name];
    const json& schema = p["schema"];
    EXPECT_EQ(schema.value("type", ""), typeName(spec)) << name;
    EXPECT_EQ(p.value("description", "").rfind(std::string(spec.doc), 0), 0u)
        << name << ": the OpenAPI description must start with the table's documentation";
    if (!spec.list && (spec.type == ParamType::kInteger || spec.type == ParamType::kNumber)) {
      EXPECT_EQ(schema.value("minimum", -1e300), spec.min) << name;
      // A row bounded by a Limits member documents that limit's default instead of the parse bound.
      const double max = spec.limit.empty() ? spec.max : 4096.0;
      if (schema.contains("maximum")) EXPECT_EQ(schema["maximum"].get<double>(), max) << name;
      else EXPECT_EQ(spec.name, "scene") << "only scene has no documented maximum";
    }
    if (spec.type == ParamType::kEnum && !spec.list) {
      std::vector<std::string> values(spec.values.begin(), spec.values.end());
      EXPECT_EQ(schema["enum"].get<std::vector<std::string>>(), values) << name;
    }
    if (!spec.default_value.empty() && schema.contains("default"))
      EXPECT_EQ(defaultText(schema["default"]), spec.default_value) << name;
    else if (schema.contains("default"))
      ADD_FAILURE() << name << ": openapi.json has a default the table does not state";
  }
  EXPECT_EQ(documented, tabled);
  // Every route that renders takes exactly the table's parameters, by reference.
  for (const auto& [path, method] : {std::pair{"/v1/thumbnails", "post"}, {"/v1/jobs", "post"},
                                     {"/v1/models/{sha256}/thumbnail.{ext}", "get"}}) {
    std::set<std::string> refs;
    for (const auto& p : doc["paths"][path][method]["parameters"])
      if (p.contains("$ref")) refs.insert(p["$ref"].get<std::string>().substr(24));
    EXPECT_EQ(refs, tabled) << path;
  }
}

// The first style a row applies to, as a style= pair (rows of one style are tried with it).
KeyValues styleFor(const ParamSpec& spec) {
  if (spec.name == "style") return {};
  for (const auto& s : kStyles)
    if (spec.styles & styleBit(s.style)) return {{"style", std::string(s.name)}};
  return {};
}

KeyValues with(KeyValues kv, const std::string& key, const std::string& value) {
  kv.emplace_back(key, value);
  return kv;
}

TEST(ParamTable, EveryRowParsesItsDefaultAndRejectsGarbage) {
  for (const auto& spec : paramTable()) {
    const std::string name(spec.name);
    const KeyValues style = styleFor(spec);
    if (!spec.default_value.empty()) {
      auto p = parseRenderParams(with(style, name, std::string(spec.default_value)));
      EXPECT_TRUE(p.ok()) << name << "=" << spec.default_value << ": "
                          << (p.ok() ? "" : p.error().public_message);
    }
    auto bad = parseRenderParams(with(style, name, "%bogus"));
    if (spec.type == ParamType::kBoolean) continue;  // empty-or-word booleans: "%bogus" fails too
    ASSERT_FALSE(bad.ok()) << name;
    EXPECT_NE(bad.error().public_message.find(name), std::string::npos) << bad.error().public_message;
    if (spec.type == ParamType::kInteger || spec.type == ParamType::kNumber) {
      std::ostringstream above;
      above << spec.max * 2 + 1;
      EXPECT_FALSE(parseRenderParams(with(style, name, above.str())).ok()) << name << " accepts " << above.str();
    }
  }
}

TEST(ParamTable, EveryRowReachesTheCanonicalForm) {
  const std::string base = canonicalParams(*parseRenderParams({}));
  EXPECT_EQ(base.rfind(std::string(kParamsVersion) + ";style=bw;", 0), 0u) << base;
  // One non-default value per row (width and height go together); each changes the canonical text.
  const std::vector<std::pair<std::string, KeyValues>> changed = {
      {"style", {{"style", "exoskeleton"}}},
      {"size", {{"size", "64"}}},
      {"width", {{"width", "300"}, {"height", "256"}}},
      {"height", {{"width", "256"}, {"height", "300"}}},
      {"scale", {{"scale", "0.5"}}},
      {"min_feature", {{"min_feature", "3"}}},
      {"format", {{"format", "svg"}}},
      {"view", {{"view", "auto"}}},
      {"azimuth", {{"azimuth", "10"}}},
      {"elevation", {{"elevation", "5"}}},
      {"roll", {{"roll", "1"}}},
      {"projection", {{"projection", "ortho"}}},
      {"up", {{"up", "z"}}},
      {"scene", {{"scene", "1"}}},
      {"background", {{"background", "transparent"}}},
      {"invert", {{"invert", "true"}}},
      {"fix", {{"fix", "1=black"}}},
      {"resolution", {{"resolution", "800"}}},
      {"order", {{"style", "exoskeleton"}, {"order", "core"}}},
      {"hidden", {{"style", "exoskeleton"}, {"hidden", "dashed"}}},
      {"part_patches", {{"style", "exoskeleton"}, {"part_patches", "2"}}},
      {"patch_budget", {{"style", "exoskeleton"}, {"patch_budget", "40"}}},
      {"max_curves", {{"style", "exoskeleton"}, {"max_curves", "30"}}},
      {"network_curves", {{"style", "exoskeleton"}, {"network_curves", "100"}}},
      {"pattern", {{"style", "fill"}, {"pattern", "rings"}}},
      {"segment_pattern", {{"style", "fill"}, {"segment_pattern", "2=voronoi"}}},
      {"seed", {{"style", "fill"}, {"seed", "7"}}},
      {"printable", {{"style", "fill"}, {"printable", "true"}}},
      {"spacing", {{"style", "fill"}, {"spacing", "0.1"}}},
      {"thickness", {{"style", "fill"}, {"thickness", "0.02"}}},
      {"epsilon", {{"style", "fill"}, {"epsilon", "0.03"}}},
      {"min_wall", {{"style", "fill"}, {"min_wall", "0.01"}}},
      {"voxels", {{"style", "fill"}, {"voxels", "96"}}},
      {"max_segments", {{"style", "fill"}, {"max_segments", "4"}}}};
  std::set<std::string> covered;
  std::set<std::string> seen_forms{base, canonicalParams(*parseRenderParams({{"style", "fill"}}))};
  for (const auto& [name, kv] : changed) {
    covered.insert(name);
    auto p = parseRenderParams(kv);
    ASSERT_TRUE(p.ok()) << name << ": " << p.error().public_message;
    EXPECT_TRUE(seen_forms.insert(canonicalParams(*p)).second)
        << name << " does not reach the canonical form on its own";
  }
  for (const auto& spec : paramTable())
    EXPECT_TRUE(covered.count(std::string(spec.name))) << spec.name << " has no case in this test";
}

TEST(ParamTable, UnknownStyleIsRejectedWithTheList) {
  auto p = parseRenderParams({{"style", "watercolour"}});
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().code, engine::ErrorCode::kInvalidParameter);
  EXPECT_NE(p.error().public_message.find(styleList()), std::string::npos) << p.error().public_message;
  EXPECT_TRUE(parseRenderParams({{"style", "BW"}}).ok());
}

TEST(ParamTable, CliUsageHasOneLinePerRow) {
  const std::string usage = cliOptionsUsage();
  for (const auto& spec : paramTable()) {
    std::string flag = "--" + std::string(spec.name);
    for (char& c : flag)
      if (c == '_') c = '-';
    EXPECT_NE(usage.find("  " + flag), std::string::npos) << flag;
  }
}

}  // namespace
}  // namespace bwthumb::api

namespace bwthumb::api {
namespace {

// A parameter of another style is refused by name, not silently ignored.
TEST(ParamTable, ParametersOfAnotherStyleAreRefused) {
  for (const auto& spec : paramTable()) {
    if (spec.styles == kAllStyles || spec.default_value.empty()) continue;
    for (const auto& style : kStyles) {
      if (spec.styles & styleBit(style.style)) continue;
      auto p = parseRenderParams({{"style", std::string(style.name)}, {std::string(spec.name), std::string(spec.default_value)}});
      ASSERT_FALSE(p.ok()) << spec.name << " with style " << style.name;
      EXPECT_NE(p.error().public_message.find("does not apply to style"), std::string::npos);
    }
  }
  EXPECT_FALSE(parseRenderParams({{"style", "exoskeleton"}, {"invert", "true"}}).ok());
  EXPECT_FALSE(parseRenderParams({{"pattern", "rings"}}).ok());  // bw has no fill pattern
  EXPECT_TRUE(parseRenderParams({{"style", "fill"}, {"pattern", "rings"}, {"invert", "true"}}).ok());
  EXPECT_TRUE(parseRenderParams({{"style", "exoskeleton"}, {"size", "64"}, {"azimuth", "10"}}).ok());
}

}  // namespace
}  // namespace bwthumb::api

namespace bwthumb::api {
namespace {

// The exoskeleton's own parameters reach RenderParams::exo; glb is an exoskeleton format too.
TEST(ParamTable, ExoskeletonParametersAndGlb) {
  auto p = parseRenderParams({{"style", "exoskeleton"}, {"order", "CORE"}, {"hidden", "dashed"},
                              {"part_patches", "3"}, {"patch_budget", "50"}, {"max_curves", "20"},
                              {"format", "png,glb"}});
  ASSERT_TRUE(p.ok()) << p.error().public_message;
  EXPECT_EQ(p->exo.order, engine::exo::Order::kCore);
  EXPECT_EQ(p->exo.hidden, engine::exo::Hidden::kDashed);
  EXPECT_EQ(p->exo.part_patches, 3u);
  EXPECT_EQ(p->exo.patch_budget, 50u);
  EXPECT_EQ(p->exo.max_curves, 20u);
  EXPECT_EQ(p->formats, (std::vector<engine::Format>{engine::Format::kPng, engine::Format::kGlb}));
  auto defaults = parseRenderParams({{"style", "exoskeleton"}});
  ASSERT_TRUE(defaults.ok());
  EXPECT_EQ(defaults->exo.order, engine::exo::Order::kExtremities);
  EXPECT_EQ(defaults->exo.hidden, engine::exo::Hidden::kOmit);
  EXPECT_EQ(defaults->exo.part_patches, 6u);
  EXPECT_EQ(defaults->exo.part_patches, static_cast<uint32_t>(engine::exo::SvsaOptions{}.max_patches));
  EXPECT_FALSE(parseRenderParams({{"style", "exoskeleton"}, {"part_patches", "0"}}).ok());
  EXPECT_FALSE(parseRenderParams({{"style", "exoskeleton"}, {"order", "middle"}}).ok());
  EXPECT_FALSE(parseRenderParams({{"order", "core"}}).ok());  // style bw
  auto glb = parseRenderParams({{"format", "glb"}});
  ASSERT_FALSE(glb.ok());
  EXPECT_NE(glb.error().public_message.find("format"), std::string::npos) << glb.error().public_message;
}

// glb is the fill style's format (and the exoskeleton's); fill's parameters land in FillOptions.
TEST(ParamTable, FillParametersAndGlb) {
  auto bw = parseRenderParams({{"format", "glb"}});
  ASSERT_FALSE(bw.ok());
  EXPECT_NE(bw.error().public_message.find("style=fill"), std::string::npos) << bw.error().public_message;
  auto p = parseRenderParams({{"style", "fill"}, {"format", "glb,png"}, {"pattern", "Voronoi"},
                              {"segment_pattern", "0=rings,3=tubes"}, {"seed", "9"},
                              {"printable", "yes"}, {"voxels", "64"}, {"spacing", "0.05"}});
  ASSERT_TRUE(p.ok()) << p.error().public_message;
  EXPECT_EQ(p->fill.pattern, engine::fill::Pattern::kVoronoi);
  ASSERT_EQ(p->fill.segment_pattern.size(), 2u);
  EXPECT_EQ(p->fill.segment_pattern.at(3), engine::fill::Pattern::kTubes);
  EXPECT_EQ(p->fill.seed, 9u);
  EXPECT_TRUE(p->fill.printable);
  EXPECT_EQ(p->fill.resolution, 64u);
  EXPECT_DOUBLE_EQ(p->fill.spacing, 0.05);
  EXPECT_TRUE(engine::fill::validate(p->fill).empty());
  // Size-independent outputs once; thumbnails per box.
  p->sizes = {64, 128};
  const auto outputs = outputRequests(*p, internalLongSide(*p));
  ASSERT_EQ(outputs.size(), 3u);
  EXPECT_EQ(outputs[0].format, engine::Format::kGlb);
  EXPECT_EQ(outputs[1].format, engine::Format::kPng);
  EXPECT_EQ(outputs[2].format, engine::Format::kPng);
  EXPECT_EQ(outputs[2].width, 128);
  for (const KeyValues& bad : {KeyValues{{"style", "fill"}, {"segment_pattern", "1"}},
                               KeyValues{{"style", "fill"}, {"segment_pattern", "x=rings"}},
                               KeyValues{{"style", "fill"}, {"segment_pattern", "1=cubes"}},
                               KeyValues{{"style", "fill"}, {"pattern", "cubes"}},
                               KeyValues{{"style", "fill"}, {"voxels", "8"}}}) {
    auto r = parseRenderParams(bad);
    ASSERT_FALSE(r.ok()) << bad.back().first << "=" << bad.back().second;
    EXPECT_NE(r.error().public_message.find(bad.back().first), std::string::npos) << r.error().public_message;
  }
}

}  // namespace
}  // namespace bwthumb::api
