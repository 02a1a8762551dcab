// SPDX-License-Identifier: GPL-3.0-or-later
// Every output format of every style, with its media type and file extension: the one table the
// encoders, api/ (Accept negotiation, Content-Type), the CLI (file names) and the docs agree on.
#pragma once

#include <array>
#include <optional>
#include <string_view>

namespace bwthumb::engine {

enum class Format {
  kPng,   // 1-bit black and white (B&W style) or anti-aliased lines (exoskeleton), 8-bit PNG
  kGray,  // compressed 8-bit grayscale PNG
  kSvg,   // vector drawing
  kJson,  // the structures behind the picture; serialised by api/ (the engine has no JSON)
  kGlb,   // a 3D model, binary glTF 2.0 (the fill style's stylized model)
};

struct FormatInfo {
  Format format;
  std::string_view name;        // query/CLI spelling: format=png
  std::string_view media_type;  // Content-Type
  std::string_view extension;   // file name suffix without the dot
};

inline constexpr std::array<FormatInfo, 5> kFormats{{
    {Format::kPng, "png", "image/png", "png"},
    {Format::kGray, "gray", "image/png", "gray.png"},
    {Format::kSvg, "svg", "image/svg+xml", "svg"},
    {Format::kJson, "json", "application/json", "json"},
    {Format::kGlb, "glb", "model/gltf-binary", "glb"},
}};

constexpr const FormatInfo& formatInfo(Format f) {
  for (const auto& info : kFormats)
    if (info.format == f) return info;
  return kFormats[0];  // unreachable for a valid enumerator
}
constexpr std::string_view mediaType(Format f) { return formatInfo(f).media_type; }
constexpr std::string_view formatName(Format f) { return formatInfo(f).name; }
constexpr std::string_view fileExtension(Format f) { return formatInfo(f).extension; }
// By query spelling (also "grey"); nullopt for an unknown name.
constexpr std::optional<Format> formatByName(std::string_view name) {
  if (name == "grey") return Format::kGray;
  for (const auto& info : kFormats)
    if (info.name == name) return info.format;
  return std::nullopt;
}

}  // namespace bwthumb::engine
