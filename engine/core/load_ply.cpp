// SPDX-License-Identifier: GPL-3.0-or-later
// PLY (ASCII, binary little- and big-endian) -> MeshSoup (D-format-5). Own bounded code: the
// header declares every element's count and layout, which is checked against the bytes before
// anything is allocated. Reads the `vertex` element's x, y, z and the `face` element's
// vertex_indices (or vertex_index) list, fanning polygons; every other element and property is
// skipped.
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "format_loaders.h"
#include "soup_builder.h"

namespace bwthumb::engine::formats {
namespace {

enum class Type { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64, kInvalid };

Type parseType(std::string_view t) {
  if (t == "char" || t == "int8") return Type::kInt8;
  if (t == "uchar" || t == "uint8") return Type::kUint8;
  if (t == "short" || t == "int16") return Type::kInt16;
  if (t == "ushort" || t == "uint16") return Type::kUint16;
  if (t == "int" || t == "int32") return Type::kInt32;
  if (t == "uint" || t == "uint32") return Type::kUint32;
  if (t == "float" || t == "float32") return Type::kFloat32;
  if (t == "double" || t == "float64") return Type::kFloat64;
  return Type::kInvalid;
}

int typeSize(Type t) {
  switch (t) {
    case Type::kInt8:
    case Type::kUint8: return 1;
    case Type::kInt16:
    case Type::kUint16: return 2;
    case Type::kInt32:
    case Type::kUint32:
    case Type::kFloat32: return 4;
    case Type::kFloat64: return 8;
    case Type::kInvalid: break;
  }
  return 0;
}

struct Property {
  std::string name;
  bool list = false;
  Type count_type = Type::kInvalid;  // list only
  Type type = Type::kInvalid;        // scalar type, or list item type
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> properties;
};

constexpr ModelFormat kF = ModelFormat::kPlyBinary;

Error bad(const std::string& what) {
  return makeError(ErrorCode::kMalformedModel, "ply: " + what);
}

// Reads values of either encoding, never past the end.
class Reader {
 public:
  Reader(ByteView b, size_t pos, bool ascii, bool big_endian)
      : b_(b), pos_(pos), ascii_(ascii), big_(big_endian),
        text_(std::string_view(reinterpret_cast<const char*>(b.data()), b.size())) {
    text_.seek(pos);
  }
  size_t remaining() const { return b_.size() - (ascii_ ? text_.pos() : pos_); }
  bool read(Type t, double* out) {
    if (ascii_) return text_.number(out);
    const int n = typeSize(t);
    if (b_.size() - pos_ < static_cast<size_t>(n)) return false;
    uint8_t raw[8];
    std::memcpy(raw, b_.data() + pos_, static_cast<size_t>(n));
    pos_ += static_cast<size_t>(n);
    if (big_)
      for (int i = 0; i < n / 2; ++i) std::swap(raw[i], raw[n - 1 - i]);
    switch (t) {
      case Type::kInt8: { int8_t v; std::memcpy(&v, raw, 1); *out = v; break; }
      case Type::kUint8: *out = raw[0]; break;
      case Type::kInt16: { int16_t v; std::memcpy(&v, raw, 2); *out = v; break; }
      case Type::kUint16: { uint16_t v; std::memcpy(&v, raw, 2); *out = v; break; }
      case Type::kInt32: { int32_t v; std::memcpy(&v, raw, 4); *out = v; break; }
      case Type::kUint32: { uint32_t v; std::memcpy(&v, raw, 4); *out = v; break; }
      case Type::kFloat32: { float v; std::memcpy(&v, raw, 4); *out = v; break; }
      case Type::kFloat64: { double v; std::memcpy(&v, raw, 8); *out = v; break; }
      case Type::kInvalid: return false;
    }
    return true;
  }
  // Skips `n` fixed-size binary records of `size` bytes.
  bool skip(uint64_t n, uint64_t size) {
    if (size != 0 && n > (b_.size() - pos_) / size) return false;
    pos_ += static_cast<size_t>(n * size);
    return true;
  }
  size_t line() const { return text_.line(); }

 private:
  ByteView b_;
  size_t pos_;
  bool ascii_, big_;
  TextCursor text_;
};

bool asIndex(double v, uint64_t limit, uint64_t* out) {
  if (!(v >= 0) || v >= static_cast<double>(limit) || v != std::floor(v)) return false;
  *out = static_cast<uint64_t>(v);
  return true;
}

}  // namespace

Result<MeshSoup> loadPly(ByteView bytes, const LoadOptions& options, const Limits& limits) {
  TextCursor head(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  if (head.restOfLine() != "ply") return bad("missing 'ply' magic line");
  bool ascii = false, big = false, format_seen = false;
  std::vector<Element> elements;
  bool ended = false;
  // The header is at most 1 MiB and 4096 elements (D-format-5): a "huge header" is refused early.
  constexpr size_t kMaxHeaderBytes = 1 << 20;
  constexpr size_t kMaxElements = 4096, kMaxProperties = 4096;
  while (!head.atEnd()) {
    if (head.pos() > kMaxHeaderBytes) return bad("header is longer than 1 MiB");
    const std::string_view line = head.restOfLine();
    TextCursor words(line);
    const std::string_view key = words.token();
    if (key.empty() || key == "comment" || key == "obj_info") continue;
    if (key == "end_header") {
      ended = true;
      break;
    }
    if (key == "format") {
      const std::string_view f = words.token();
      const std::string_view version = words.token();
      if (version != "1.0") return makeError(ErrorCode::kUnsupportedModel, "ply: format version is not 1.0");
      if (f == "ascii") ascii = true;
      else if (f == "binary_little_endian") big = false;
      else if (f == "binary_big_endian") big = true;
      else return bad("unknown format '" + std::string(f.substr(0, 32)) + "'");
      format_seen = true;
    } else if (key == "element") {
      if (elements.size() >= kMaxElements) return bad("more than 4096 elements");
      Element e;
      e.name = std::string(words.token().substr(0, 256));
      if (!words.unsignedInt(&e.count)) return bad("element '" + e.name + "' has no count");
      elements.push_back(std::move(e));
    } else if (key == "property") {
      if (elements.empty()) return bad("property before any element");
      auto& props = elements.back().properties;
      if (props.size() >= kMaxProperties) return bad("more than 4096 properties in an element");
      Property p;
      std::string_view t = words.token();
      if (t == "list") {
        p.list = true;
        p.count_type = parseType(words.token());
        t = words.token();
        if (p.count_type == Type::kInvalid || p.count_type == Type::kFloat32 || p.count_type == Type::kFloat64)
          return bad("list count type is not an integer type");
      }
      p.type = parseType(t);
      if (p.type == Type::kInvalid) return bad("unknown property type '" + std::string(t.substr(0, 32)) + "'");
      p.name = std::string(words.token().substr(0, 256));
      props.push_back(std::move(p));
    } else {
      return bad("unknown header line '" + std::string(key.substr(0, 32)) + "'");
    }
  }
  if (!ended) return bad("missing 'end_header'");
  if (!format_seen) return bad("missing 'format' line");
  const ModelFormat format = ascii ? ModelFormat::kPlyAscii : ModelFormat::kPlyBinary;
  SoupBuilder soup(format, limits, options.deadline);

  // Every element instance takes at least its minimal size (ASCII: 2 bytes per value): counts
  // the bytes cannot hold (a header claiming 2^40 vertices) are refused before any allocation.
  const uint64_t body = bytes.size() - head.pos();
  uint64_t need = 0;
  const Element* vertex = nullptr;
  const Element* face = nullptr;
  int xyz[3] = {-1, -1, -1};
  int indices = -1;
  for (const auto& e : elements) {
    uint64_t min = 0;
    for (const auto& p : e.properties) min += ascii ? 2 : static_cast<uint64_t>(typeSize(p.list ? p.count_type : p.type));
    if (e.count > body || (min > 0 && e.count > (body - std::min(need, body)) / min))
      return bad("element '" + e.name + "' declares " + std::to_string(e.count) + " entries, more than the file holds");
    need += e.count * min;
    if (e.name == "vertex" && !vertex) {
      vertex = &e;
      for (size_t i = 0; i < e.properties.size(); ++i) {
        const auto& p = e.properties[i];
        const int axis = p.name == "x" ? 0 : p.name == "y" ? 1 : p.name == "z" ? 2 : -1;
        if (axis >= 0 && !p.list && xyz[axis] < 0) xyz[axis] = static_cast<int>(i);
      }
    }
    if (e.name == "face" && !face) {
      face = &e;
      for (size_t i = 0; i < e.properties.size(); ++i) {
        const auto& p = e.properties[i];
        if (p.list && (p.name == "vertex_indices" || p.name == "vertex_index") && indices < 0)
          indices = static_cast<int>(i);
      }
    }
  }
  if (!vertex || xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0) return bad("no 'vertex' element with x, y and z");
  if (!face || indices < 0)
    return makeError(ErrorCode::kUnsupportedModel, "ply: no 'face' element with vertex_indices (point clouds are not drawn)");
  const Type index_type = face->properties[static_cast<size_t>(indices)].type;
  if (index_type == Type::kFloat32 || index_type == Type::kFloat64) return bad("vertex indices are not integers");

  const uint64_t nv = vertex->count;
  if (auto st = soup.charge(nv * sizeof(Vec3), "the vertex table"); !st) return std::move(st).error();
  if (auto st = soup.expect(std::min(face->count, limits.max_triangles)); !st) return std::move(st).error();
  std::vector<Vec3> vertices;
  vertices.reserve(static_cast<size_t>(nv));
  bool have_instance = false;
  uint64_t skipped = 0;
  Reader in(bytes, head.pos(), ascii, big);
  std::vector<uint64_t> poly;
  for (const auto& e : elements) {
    const bool is_vertex = &e == vertex, is_face = &e == face;
    if (is_face && !have_instance) {
      MeshInstance inst;
      inst.node = 0;
      inst.mesh = 0;
      if (auto st = soup.beginInstance(std::move(inst), std::max<uint64_t>(nv, 1)); !st) return std::move(st).error();
      have_instance = true;
    }
    bool fixed = !ascii;
    uint64_t size = 0;
    for (const auto& p : e.properties) {
      fixed = fixed && !p.list;
      size += static_cast<uint64_t>(typeSize(p.type));
    }
    if (e.properties.empty()) continue;
    if (!is_vertex && !is_face && fixed) {
      if (!in.skip(e.count, size)) return bad("element '" + e.name + "' is truncated");
      continue;
    }
    if (is_face && vertices.size() != nv) return bad("faces come before the vertices");
    for (uint64_t i = 0; i < e.count; ++i) {
      Vec3 v;
      for (size_t k = 0; k < e.properties.size(); ++k) {
        const auto& p = e.properties[k];
        double value = 0;
        if (!p.list) {
          if (!in.read(p.type, &value)) return bad("element '" + e.name + "' is truncated or not numeric");
          if (is_vertex)
            for (int a = 0; a < 3; ++a)
              if (xyz[a] == static_cast<int>(k)) v[a] = value;
          continue;
        }
        double count_value = 0;
        uint64_t count = 0;
        if (!in.read(p.count_type, &count_value) || !asIndex(count_value, in.remaining() + 1, &count))
          return bad("element '" + e.name + "' has a bad list count");
        const bool wanted = is_face && static_cast<int>(k) == indices;
        if (wanted) poly.clear();
        for (uint64_t j = 0; j < count; ++j) {
          if (!in.read(p.type, &value)) return bad("element '" + e.name + "' is truncated or not numeric");
          if (wanted) {
            uint64_t idx = 0;
            if (!asIndex(value, nv, &idx))
              return bad("face " + std::to_string(i) + " refers to a vertex that does not exist");
            poly.push_back(idx);  // bounded by the bytes read
          }
        }
        if (wanted) {
          if (poly.size() < 3) ++skipped;
          for (size_t j = 2; j < poly.size(); ++j) {
            const uint64_t ids[3] = {poly[0], poly[j - 1], poly[j]};
            const Vec3 c[3] = {vertices[poly[0]], vertices[poly[j - 1]], vertices[poly[j]]};
            if (auto st = soup.addTriangle(c, ids); !st) return std::move(st).error();
          }
        }
      }
      if (is_vertex) vertices.push_back(v);
      if (auto st = soup.tick(); !st) return std::move(st).error();
    }
  }
  if (skipped) soup.warn("ply: " + std::to_string(skipped) + " faces with fewer than 3 vertices ignored");
  soup.report().nodes_in_file = 1;
  (void)kF;
  return soup.finish();
}

}  // namespace bwthumb::engine::formats
