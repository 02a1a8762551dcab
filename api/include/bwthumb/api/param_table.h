// SPDX-License-Identifier: GPL-3.0-or-later
// The one table of request parameters: name, type, range, default, the styles it applies to and
// its documentation. It drives the query parser (parseRenderParams), the CLI options and their
// usage text, the canonical form behind ETags and cache keys, and a test compares it with
// api/openapi.json both ways. Adding a parameter is one row here plus its use.
#pragma once

#include <array>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "bwthumb/core/result.h"

namespace bwthumb::api {

struct RenderParams;

// The styles of the product (engine::StyleRequest's alternatives, by query name).
enum class Style { kBw, kExoskeleton, kFill };
struct StyleInfo {
  Style style;
  std::string_view name;  // style=NAME
  std::string_view doc;
};
inline constexpr std::array<StyleInfo, 3> kStyles{{
    {Style::kBw, "bw",
     "black-and-white abstraction (Scale-aware Black-and-White Abstraction of 3D Shapes)"},
    {Style::kExoskeleton, "exoskeleton",
     "curve-network line drawing (EXOSKELETON: Curve network abstraction for 3D shapes)"},
    {Style::kFill, "fill",
     "a new 3D model of fill patterns, GLB, and its B&W thumbnail (Non-Realistic 3D Object "
     "Stylization)"},
}};
// nullopt for an unknown name.
std::optional<Style> styleByName(std::string_view name);
std::string_view styleName(Style style);
// "bw, ..." for error messages.
std::string styleList();

// Bit per style: ParamSpec::styles.
constexpr unsigned styleBit(Style s) { return 1u << static_cast<unsigned>(s); }
inline constexpr unsigned kAllStyles =
    styleBit(Style::kBw) | styleBit(Style::kExoskeleton) | styleBit(Style::kFill);

enum class ParamType {
  kInteger,  // decimal integer within [min, max]
  kNumber,   // finite decimal number within [min, max]
  kBoolean,  // true/false, 1/0, yes/no, on/off; empty means true
  kEnum,     // one of `values` (case-insensitive)
  kString,   // free-form text checked by the row's own parser (lists, pairs)
};

struct ParamSpec {
  std::string_view name;  // query key; CLI option --name with '_' as '-'
  ParamType type;
  bool list = false;      // comma list, and the key may be repeated
  double min = 0, max = 0;                 // kInteger/kNumber, also each kInteger list item
  std::vector<std::string_view> values;    // kEnum: accepted values, canonical spelling first
  std::string_view default_value;          // as documented ("" when derived: see doc)
  unsigned styles = kAllStyles;
  std::string_view metavar;                // CLI value placeholder (N, D, y|z, ...)
  // Limits member that bounds the value at render time (the OpenAPI maximum states its default);
  // empty when the range above is the only bound.
  std::string_view limit;
  std::string_view doc;  // one sentence or two; the OpenAPI description repeats it
  bool caseless = false; // value lower-cased before parsing (enums always are)
  // Stores one parsed value (lower-cased when caseless or an enum). For a list, called once per
  // item. Fails with kInvalidParameter naming the parameter.
  engine::Status (*apply)(RenderParams& params, const ParamSpec& spec, const std::string& value) =
      nullptr;
  // Appends this parameter's canonical value (defaults filled) to the canonical form.
  void (*canonical)(const RenderParams& params, std::ostream& os) = nullptr;
};

// Rows in documentation order. Immutable; thread-safe.
const std::vector<ParamSpec>& paramTable();
const ParamSpec* findParam(std::string_view name);

// Value parsers shared by the rows, each naming the parameter in its error.
engine::Result<long long> parseInteger(const ParamSpec& spec, const std::string& value);
engine::Result<double> parseNumber(const ParamSpec& spec, const std::string& value);
engine::Result<bool> parseBoolean(const ParamSpec& spec, const std::string& value);
// Index into spec.values (aliases map to their canonical value's index).
engine::Result<size_t> parseEnum(const ParamSpec& spec, const std::string& value);
engine::Error badParam(std::string_view name, const std::string& why);

// The CLI's render options, one line each, generated from the table.
std::string cliOptionsUsage();

}  // namespace bwthumb::api
