// SPDX-License-Identifier: GPL-3.0-or-later
// loadModel: the format by content (D-format-1), then the loader for it.
#include "bwthumb/core/load_model.h"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <string>

#include "format_loaders.h"

namespace bwthumb::engine {
namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

bool startsWith(std::span<const uint8_t> b, std::string_view prefix) {
  return b.size() >= prefix.size() && std::memcmp(b.data(), prefix.data(), prefix.size()) == 0;
}

uint32_t readLe32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 | static_cast<uint32_t>(p[2]) << 16 |
         static_cast<uint32_t>(p[3]) << 24;
}

bool isSpace(uint8_t c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

// The first `n` bytes as text (a NUL or most control bytes make it binary).
bool looksLikeText(std::span<const uint8_t> head) {
  size_t odd = 0;
  for (uint8_t c : head) {
    if (c == 0) return false;
    if (c < 0x20 && !isSpace(c)) ++odd;
  }
  return odd * 100 <= head.size();  // a few stray control bytes are tolerated
}

// First non-space token of `text` from `pos`; advances pos.
std::string_view nextWord(std::string_view text, size_t* pos) {
  size_t i = *pos;
  while (i < text.size() && isSpace(static_cast<uint8_t>(text[i]))) ++i;
  const size_t start = i;
  while (i < text.size() && !isSpace(static_cast<uint8_t>(text[i]))) ++i;
  *pos = i;
  return text.substr(start, i - start);
}

bool isOffKeyword(std::string_view w) {
  // [ST][C][N][4][n]OFF; only the 3D forms are read, but all are recognised.
  if (w.size() < 3 || w.substr(w.size() - 3) != "OFF") return false;
  std::string_view p = w.substr(0, w.size() - 3);
  if (p.starts_with("ST")) p.remove_prefix(2);
  if (p.starts_with("C")) p.remove_prefix(1);
  if (p.starts_with("N")) p.remove_prefix(1);
  if (p.starts_with("4")) p.remove_prefix(1);
  if (p.starts_with("n")) p.remove_prefix(1);
  return p.empty();
}

// OBJ: every non-blank line of the head starts with an OBJ statement, and one is a vertex.
bool looksLikeObj(std::string_view head, bool truncated) {
  static const char* kKeywords[] = {"v",   "vt",     "vn",     "vp", "f",      "l",     "p",    "g",
                                    "o",   "s",      "usemtl", "mtllib", "cstype", "deg", "curv", "parm",
                                    "end", "vw",     "t",      "bmat",   "step",  "surf", "trim", "hole",
                                    "lod", "shadow_obj", "trace_obj", "mg", "bevel", "c_interp", "d_interp"};
  bool vertex = false;
  size_t lines = 0;
  size_t pos = 0;
  while (pos < head.size()) {
    size_t end = head.find('\n', pos);
    const bool last = end == std::string_view::npos;
    if (last) end = head.size();
    std::string_view line = head.substr(pos, end - pos);
    pos = end + 1;
    if (last && truncated) break;  // a line cut by the head's end says nothing
    size_t p = 0;
    const std::string_view w = nextWord(line, &p);
    if (w.empty() || w[0] == '#') continue;
    ++lines;
    bool known = false;
    for (const char* k : kKeywords) known = known || w == k;
    if (!known) return false;
    vertex = vertex || w == "v";
  }
  return vertex && lines > 0;
}

}  // namespace

const char* modelFormatName(ModelFormat format) {
  switch (format) {
    case ModelFormat::kGltf: return "gltf";
    case ModelFormat::kGlb: return "glb";
    case ModelFormat::kStlBinary: return "stl-binary";
    case ModelFormat::kStlAscii: return "stl-ascii";
    case ModelFormat::kObj: return "obj";
    case ModelFormat::kPlyAscii: return "ply-ascii";
    case ModelFormat::kPlyBinary: return "ply-binary";
    case ModelFormat::kOff: return "off";
    case ModelFormat::k3mf: return "3mf";
    case ModelFormat::kUnknown: break;
  }
  return "unknown";
}

bool zUpByConvention(ModelFormat format) {
  return format == ModelFormat::kStlBinary || format == ModelFormat::kStlAscii || format == ModelFormat::k3mf;
}

ModelFormat modelFormatFromMediaType(std::string_view media_type) {
  std::string t = lower(media_type.substr(0, media_type.find(';')));
  while (!t.empty() && isSpace(static_cast<uint8_t>(t.back()))) t.pop_back();
  while (!t.empty() && isSpace(static_cast<uint8_t>(t.front()))) t.erase(t.begin());
  if (t == "model/gltf-binary") return ModelFormat::kGlb;
  if (t == "model/gltf+json") return ModelFormat::kGltf;
  if (t == "model/stl" || t == "model/x.stl-binary" || t == "model/x.stl-ascii" || t == "application/sla" ||
      t == "application/vnd.ms-pki.stl")
    return t == "model/x.stl-ascii" ? ModelFormat::kStlAscii : ModelFormat::kStlBinary;
  if (t == "model/obj") return ModelFormat::kObj;
  if (t == "model/3mf" || t == "application/vnd.ms-package.3dmanufacturing-3dmodel+xml") return ModelFormat::k3mf;
  if (t == "model/x-ply" || t == "application/ply" || t == "model/ply") return ModelFormat::kPlyBinary;
  if (t == "model/x-off" || t == "model/off") return ModelFormat::kOff;
  return ModelFormat::kUnknown;
}

ModelFormat modelFormatFromFileName(std::string_view file_name) {
  const size_t dot = file_name.rfind('.');
  if (dot == std::string_view::npos) return ModelFormat::kUnknown;
  const std::string ext = lower(file_name.substr(dot + 1));
  if (ext == "glb") return ModelFormat::kGlb;
  if (ext == "gltf") return ModelFormat::kGltf;
  if (ext == "stl") return ModelFormat::kStlBinary;
  if (ext == "obj") return ModelFormat::kObj;
  if (ext == "ply") return ModelFormat::kPlyBinary;
  if (ext == "off") return ModelFormat::kOff;
  if (ext == "3mf") return ModelFormat::k3mf;
  return ModelFormat::kUnknown;
}

ModelFormat sniffModelFormat(std::span<const uint8_t> b, ModelFormat hint) {
  // Magic numbers.
  if (startsWith(b, "glTF")) return ModelFormat::kGlb;
  if (startsWith(b, "PK\x03\x04")) return ModelFormat::k3mf;
  if (startsWith(b, "ply\n") || startsWith(b, "ply\r\n")) {
    const std::string_view head(reinterpret_cast<const char*>(b.data()), std::min<size_t>(b.size(), 4096));
    return head.find("format ascii") != std::string_view::npos ? ModelFormat::kPlyAscii : ModelFormat::kPlyBinary;
  }
  // Binary STL: the declared count matches the size exactly (whatever the header says; many
  // binary STL headers start with "solid").
  if (b.size() >= 84) {
    const uint64_t n = readLe32(b.data() + 80);
    if (84 + 50 * n == b.size()) return ModelFormat::kStlBinary;
  }
  const std::span<const uint8_t> head_bytes = b.first(std::min<size_t>(b.size(), 64 << 10));
  const bool text = looksLikeText(head_bytes);
  if (text) {
    std::string_view head(reinterpret_cast<const char*>(head_bytes.data()), head_bytes.size());
    if (head.starts_with("\xEF\xBB\xBF")) head.remove_prefix(3);  // UTF-8 byte order mark
    size_t pos = 0;
    const std::string_view first = nextWord(head, &pos);
    if (!first.empty() && first[0] == '{') return ModelFormat::kGltf;
    if (isOffKeyword(first)) return ModelFormat::kOff;
    if (first == "solid" && (head.find("facet") != std::string_view::npos ||
                             head.find("endsolid") != std::string_view::npos ||
                             head.size() < 256))
      return ModelFormat::kStlAscii;
    if (looksLikeObj(head, head_bytes.size() < b.size())) return ModelFormat::kObj;
  }
  // What the content leaves open, the hint decides: a binary STL whose count lies (the loader then
  // says so), a text file in a format named by its media type.
  switch (hint) {
    case ModelFormat::kStlBinary:
    case ModelFormat::kStlAscii:
      if (text && startsWith(b, "solid")) return ModelFormat::kStlAscii;
      return b.size() >= 84 || !text ? ModelFormat::kStlBinary : ModelFormat::kStlAscii;
    default:
      return hint;  // that format's loader then says what is wrong with the bytes
  }
}

Result<MeshSoup> loadModel(const ModelInput& input, const LoadOptions& options, const Limits& limits) {
  uint64_t input_bytes = input.model.size();
  for (const auto& [uri, bytes] : input.resources) input_bytes += bytes.size();
  if (input_bytes > limits.max_input_bytes)
    return makeError(ErrorCode::kInputTooLarge,
                     "input is larger than " + std::to_string(limits.max_input_bytes) + " bytes");
  const ModelFormat format = sniffModelFormat(input.model, options.format_hint);
  if (options.scene && format != ModelFormat::kGltf && format != ModelFormat::kGlb && *options.scene != 0)
    return makeError(ErrorCode::kInvalidParameter,
                     "scene " + std::to_string(*options.scene) + " does not exist (a " +
                         modelFormatName(format) + " file has one scene)");
  try {
    Result<MeshSoup> soup = makeError(ErrorCode::kInternal, "unreachable");
    switch (format) {
      case ModelFormat::kGltf:
      case ModelFormat::kGlb:
        soup = loadGltf(input, options, limits);
        if (soup) soup->report.format = format;
        return soup;
      case ModelFormat::kStlBinary:
      case ModelFormat::kStlAscii:
        return formats::loadStl(input.model, format, options, limits);
      case ModelFormat::kObj:
        return formats::loadObj(input.model, options, limits);
      case ModelFormat::kPlyAscii:
      case ModelFormat::kPlyBinary:
        return formats::loadPly(input.model, options, limits);
      case ModelFormat::kOff:
        return formats::loadOff(input.model, options, limits);
      case ModelFormat::k3mf:
        return formats::load3mf(input.model, options, limits);
      case ModelFormat::kUnknown:
        break;
    }
  } catch (const std::bad_alloc&) {
    return makeError(ErrorCode::kDecodedTooLarge, "model needs too much memory");
  }
  // kMalformedModel, as for bytes that are no glTF: clients see the same 400 as before other
  // formats were read (D-format-1).
  return makeError(ErrorCode::kMalformedModel,
                   "the model format is not recognised (glTF 2.0, STL, OBJ, PLY, OFF and 3MF are read)");
}

}  // namespace bwthumb::engine
