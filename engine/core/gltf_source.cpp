// SPDX-License-Identifier: GPL-3.0-or-later
// Pre-pass of the glTF loader: GLB container, JSON nesting depth, buffer URIs and resources.
// Runs before tinygltf so that no URI ever reaches a code path that could touch disk or network.
#include <algorithm>
#include <cctype>
#include <cstring>
#include <nlohmann/json.hpp>

#include "gltf_internal.h"

namespace bwthumb::engine {
namespace gltf {
namespace {

using nlohmann::json;

constexpr uint32_t kGlbMagic = 0x46546C67;   // "glTF"
constexpr uint32_t kChunkJson = 0x4E4F534A;  // "JSON"
constexpr uint32_t kChunkBin = 0x004E4942;   // "BIN\0"
constexpr int kMaxJsonDepth = 128;           // glTF needs < 10; extras get generous room

uint32_t readU32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}

Error malformed(std::string public_message, std::string internal = {}) {
  return makeError(ErrorCode::kMalformedModel, std::move(public_message), std::move(internal));
}

struct Container {
  std::string_view json;
  std::optional<ByteView> bin;
  bool glb = false;
};

bool isGlb(ByteView bytes) {
  return bytes.size() >= 4 && readU32(bytes.data()) == kGlbMagic;
}

Result<Container> splitContainer(ByteView bytes) {
  Container c;
  if (!isGlb(bytes)) {
    c.json = std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    return c;
  }
  c.glb = true;
  if (bytes.size() < 12) return malformed("GLB header is truncated");
  const uint32_t version = readU32(bytes.data() + 4);
  const uint64_t length = readU32(bytes.data() + 8);
  if (version != 2) return malformed("GLB version " + std::to_string(version) + " is not 2");
  if (length > bytes.size() || length < 12) return malformed("GLB length does not match the data");
  uint64_t pos = 12;
  bool have_json = false;
  while (pos < length) {
    if (length - pos < 8) return malformed("GLB chunk header is truncated");
    const uint64_t chunk_len = readU32(bytes.data() + pos);
    const uint32_t type = readU32(bytes.data() + pos + 4);
    pos += 8;
    if (chunk_len > length - pos) return malformed("GLB chunk extends past the end of the file");
    ByteView data = bytes.subspan(pos, chunk_len);
    if (!have_json) {
      if (type != kChunkJson) return malformed("GLB does not start with a JSON chunk");
      c.json = std::string_view(reinterpret_cast<const char*>(data.data()), data.size());
      have_json = true;
    } else if (type == kChunkBin) {
      if (c.bin) return malformed("GLB has more than one BIN chunk");
      c.bin = data;
    } else if (type == kChunkJson) {
      return malformed("GLB has more than one JSON chunk");
    }  // other chunk types are skipped, as the specification requires
    pos += chunk_len;
  }
  if (!have_json) return malformed("GLB has no JSON chunk");
  return c;
}

// Rejects JSON nested deeper than kMaxJsonDepth (recursive parsers would exhaust the stack).
bool depthWithinLimit(std::string_view text) {
  int depth = 0;
  bool in_string = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char ch = text[i];
    if (in_string) {
      if (ch == '\\')
        ++i;
      else if (ch == '"')
        in_string = false;
    } else if (ch == '"') {
      in_string = true;
    } else if (ch == '[' || ch == '{') {
      if (++depth > kMaxJsonDepth) return false;
    } else if (ch == ']' || ch == '}') {
      --depth;
    }
  }
  return true;
}

// What the streaming pass counts before any document is built (D-load-12).
struct JsonCounts {
  uint64_t node_references = 0;  // entries of scenes[*].nodes and nodes[*].children
  uint64_t nodes = 0;
  uint64_t model_bytes = 0;  // estimated size of the objects tinygltf keeps (kObjectCosts)
};

// sizeof() of tinygltf 2.7's structs on x86-64 (rounded up): what one JSON object of each
// top-level array (or one primitive) costs once tinygltf holds it, however short its text.
struct ObjectCost {
  std::string_view array;
  uint64_t bytes;
};
constexpr ObjectCost kObjectCosts[] = {{"nodes", 464},     {"meshes", 352}, {"accessors", 416},
                                       {"bufferViews", 352}, {"buffers", 352}, {"scenes", 320}};
constexpr uint64_t kPrimitiveCost = 352;

// nlohmann SAX handler: counts without storing anything but the current key of each object.
// Stops (returns false) as soon as a count passes its limit.
class CountingSax : public nlohmann::json_sax<json> {
 public:
  CountingSax(uint64_t max_nodes, uint64_t max_model_bytes)
      : max_nodes_(max_nodes), max_model_bytes_(max_model_bytes) {}
  const JsonCounts& counts() const { return counts_; }
  bool overLimit() const { return over_; }

  bool null() override { return value(); }
  bool boolean(bool) override { return value(); }
  bool number_integer(number_integer_t) override { return value(); }
  bool number_unsigned(number_unsigned_t) override { return value(); }
  bool number_float(number_float_t, const string_t&) override { return value(); }
  bool string(string_t&) override { return value(); }
  bool binary(binary_t&) override { return value(); }
  bool start_object(std::size_t) override {
    if (!value()) return false;
    Kind kind = Kind::kOther;
    if (stack_.empty()) {
      kind = Kind::kRoot;
    } else if (stack_.back().kind == Kind::kTopArray) {
      if (stack_.back().name == "scenes") kind = Kind::kScene;
      if (stack_.back().name == "nodes") kind = Kind::kNode;
      if (stack_.back().name == "meshes") kind = Kind::kMesh;
    }
    stack_.push_back({kind, 0, {}});
    return true;
  }
  bool key(string_t& k) override {
    Frame& f = stack_.back();
    if (f.kind == Kind::kRoot || f.kind == Kind::kScene || f.kind == Kind::kNode ||
        f.kind == Kind::kMesh)
      f.name = k;
    return true;
  }
  bool end_object() override {
    stack_.pop_back();
    return true;
  }
  bool start_array(std::size_t) override {
    if (!value()) return false;
    Kind kind = Kind::kOther;
    uint64_t cost = 0;
    std::string name;
    if (!stack_.empty()) {
      const Frame& parent = stack_.back();
      if (parent.kind == Kind::kRoot) {
        kind = Kind::kTopArray;
        name = parent.name;
        for (const ObjectCost& c : kObjectCosts)
          if (c.array == name) cost = c.bytes;
      } else if ((parent.kind == Kind::kScene && parent.name == "nodes") ||
                 (parent.kind == Kind::kNode && parent.name == "children")) {
        kind = Kind::kReferences;
      } else if (parent.kind == Kind::kMesh && parent.name == "primitives") {
        kind = Kind::kPrimitives;
        cost = kPrimitiveCost;
      }
    }
    stack_.push_back({kind, cost, std::move(name)});
    return true;
  }
  bool end_array() override {
    stack_.pop_back();
    return true;
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;  // the document parse reports it
  }

 private:
  enum class Kind { kOther, kRoot, kTopArray, kScene, kNode, kMesh, kReferences, kPrimitives };
  struct Frame {
    Kind kind;
    uint64_t element_cost;  // model bytes per element (top-level arrays, primitives)
    std::string name;       // objects: the current key; top-level arrays: their key
  };

  // Called for every value, before containers push their frame.
  bool value() {
    if (stack_.empty()) return true;
    const Frame& f = stack_.back();
    if (f.kind == Kind::kReferences) ++counts_.node_references;
    if (f.kind == Kind::kTopArray && f.name == "nodes") ++counts_.nodes;
    counts_.model_bytes += f.element_cost;
    over_ = counts_.node_references > max_nodes_ || counts_.nodes > max_nodes_ ||
            counts_.model_bytes > max_model_bytes_;
    return !over_;
  }

  uint64_t max_nodes_;
  uint64_t max_model_bytes_;
  JsonCounts counts_;
  std::vector<Frame> stack_;
  bool over_ = false;
};

// Members and extensions the loader reads; everything else is dropped before tinygltf, which
// would otherwise hold each one (a material is 2 KiB there however short its text).
constexpr std::string_view kKeptExtensions[] = {"KHR_draco_mesh_compression",
                                                "EXT_meshopt_compression",
                                                "EXT_mesh_gpu_instancing",
                                                "KHR_node_visibility",  // D-quality-3
                                                kIndicesKey};
constexpr std::string_view kDroppedMembers[] = {"images",   "animations", "materials",
                                                "textures", "samplers",   "cameras",
                                                "skins",    "extensions"};

// Removes unread extensions from every `extensions` object (`extras` were skipped while
// parsing). Recursion depth is bounded by kMaxJsonDepth (checked before parsing).
void stripUnread(json& j) {
  if (j.is_array()) {
    for (json& e : j) stripUnread(e);
    return;
  }
  if (!j.is_object()) return;
  if (auto ext = j.find("extensions"); ext != j.end() && ext->is_object()) {
    for (auto it = ext->begin(); it != ext->end();) {
      const bool kept = std::find(std::begin(kKeptExtensions), std::end(kKeptExtensions),
                                  it.key()) != std::end(kKeptExtensions);
      it = kept ? std::next(it) : ext->erase(it);
    }
  }
  for (auto& [key, value] : j.items()) stripUnread(value);
}

// Whether the object member `key` at nesting `depth` (1: the document's own members) is kept.
using MemberFilter = bool (*)(int depth, const std::string& key);

// Builds the document from SAX events, skipping the members `keep_` refuses and everything inside
// them without storing anything. Linear in the text: nlohmann's own parser callback rescans the
// parent container at every object end (quadratic in an array of objects, e.g. 50,000 nodes).
class FilteringBuilder : public nlohmann::json_sax<json> {
 public:
  explicit FilteringBuilder(MemberFilter keep) : keep_(keep) {}
  json& document() { return root_; }

  bool null() override { return put(nullptr); }
  bool boolean(bool v) override { return put(v); }
  bool number_integer(number_integer_t v) override { return put(v); }
  bool number_unsigned(number_unsigned_t v) override { return put(v); }
  bool number_float(number_float_t v, const string_t&) override { return put(v); }
  bool string(string_t& v) override { return put(std::move(v)); }
  bool binary(binary_t&) override { return false; }  // never produced by JSON text
  bool start_object(std::size_t) override { return open(json::object()); }
  bool key(string_t& k) override {
    if (skipping_ > 0) return true;
    if (keep_ != nullptr && !keep_(static_cast<int>(stack_.size()), k)) {
      skip_next_ = true;
    } else {
      key_ = k;
    }
    return true;
  }
  bool end_object() override { return close(); }
  bool start_array(std::size_t) override { return open(json::array()); }
  bool end_array() override { return close(); }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;
  }

 private:
  // Stores `v` at the root, at the end of the current array or under the current key. Pointers to
  // open containers stay valid: nothing is added to a container while one of its children is open.
  json* place(json&& v) {
    if (stack_.empty()) {
      root_ = std::move(v);
      return &root_;
    }
    json& top = *stack_.back();
    if (top.is_array()) {
      top.push_back(std::move(v));
      return &top.back();
    }
    return &(top[key_] = std::move(v));
  }
  template <class V>
  bool put(V&& v) {
    if (skipping_ > 0) return true;
    if (skip_next_) {
      skip_next_ = false;
      return true;
    }
    place(json(std::forward<V>(v)));
    return true;
  }
  bool open(json&& container) {
    if (skipping_ > 0 || skip_next_) {
      skip_next_ = false;
      ++skipping_;
      return true;
    }
    stack_.push_back(place(std::move(container)));
    return true;
  }
  bool close() {
    if (skipping_ > 0) {
      --skipping_;
    } else {
      stack_.pop_back();
    }
    return true;
  }

  MemberFilter keep_;
  json root_;
  std::vector<json*> stack_;
  std::string key_;
  bool skip_next_ = false;
  int skipping_ = 0;  // depth inside a skipped member
};

// Parses the document. Members `keep` refuses are skipped while parsing (never stored), so that
// memory follows the size of what is kept, not of the document.
Result<json> parseJson(std::string_view text, MemberFilter keep = nullptr) {
  if (!depthWithinLimit(text)) return malformed("model JSON is nested too deeply");
  FilteringBuilder builder(keep);
  if (!json::sax_parse(text.begin(), text.end(), &builder))
    return malformed("model is not valid JSON");
  json doc = std::move(builder.document());
  if (!doc.is_object()) return malformed("model JSON is not an object");
  return doc;
}

bool getUnsigned(const json& j, uint64_t* out) {
  if (j.is_number_unsigned()) {
    *out = j.get<uint64_t>();
    return true;
  }
  if (j.is_number_integer() && j.get<int64_t>() >= 0) {
    *out = static_cast<uint64_t>(j.get<int64_t>());
    return true;
  }
  return false;
}

bool startsWithNoCase(std::string_view s, std::string_view prefix) {
  if (s.size() < prefix.size()) return false;
  for (size_t i = 0; i < prefix.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[i])) != prefix[i]) return false;
  return true;
}

// The data: URI prefixes tinygltf decodes (base64 only).
constexpr std::string_view kDataPrefixes[] = {
    "data:application/octet-stream;base64,",
    "data:application/gltf-buffer;base64,",
    "data:text/plain;base64,",
};

bool isMeshoptFallback(const json& buffer) {
  auto ext = buffer.find("extensions");
  if (ext == buffer.end() || !ext->is_object()) return false;
  auto m = ext->find("EXT_meshopt_compression");
  if (m == ext->end() || !m->is_object()) return false;
  auto f = m->find("fallback");
  return f != m->end() && f->is_boolean() && f->get<bool>();
}

std::string shortUri(std::string_view uri) {
  std::string s(uri.substr(0, 120));
  for (char& ch : s)
    if (static_cast<unsigned char>(ch) < 0x20) ch = '?';
  return uri.size() > 120 ? s + "..." : s;
}

const ByteView* findResource(const ModelInput& input, const std::string& uri) {
  if (auto it = input.resources.find(uri); it != input.resources.end()) return &it->second;
  if (auto it = input.resources.find(percentDecode(uri)); it != input.resources.end())
    return &it->second;
  return nullptr;
}

}  // namespace

std::string internalBufferName(size_t index) {
  return "bwthumb-internal-buffer-" + std::to_string(index) + ".bin";
}

std::string forbiddenUriReason(std::string_view uri) {
  const std::string decoded = percentDecode(uri);
  for (std::string_view s : {uri, std::string_view(decoded)}) {
    if (s.empty()) return "empty URI";
    if (s.find('\0') != std::string_view::npos) return "URI contains a NUL byte";
    if (s[0] == '/' || s[0] == '\\') return "absolute path";
    // A ':' in the first path segment is a scheme ("file:", "http:", a drive letter "C:") or,
    // per RFC 3986 §4.2, not a valid relative reference at all.
    const size_t colon = s.find(':');
    if (colon != std::string_view::npos && colon < s.find_first_of("/\\"))
      return "URI scheme is not allowed";
    // ".." as a path segment (either separator).
    size_t start = 0;
    while (start <= s.size()) {
      size_t end = s.find_first_of("/\\", start);
      if (end == std::string_view::npos) end = s.size();
      if (s.substr(start, end - start) == "..") return "parent-relative path";
      start = end + 1;
    }
  }
  return {};
}

Result<PreparedModel> prepareModel(const ModelInput& input, const Limits& limits) {
  auto container = splitContainer(input.model);
  if (!container) return std::move(container).error();
  if (!depthWithinLimit(container->json)) return malformed("model JSON is nested too deeply");
  {
    const uint64_t max_model_bytes = (64ull << 20) + 8 * container->json.size();
    CountingSax counter(limits.max_nodes, max_model_bytes);
    json::sax_parse(container->json.begin(), container->json.end(), &counter);
    const JsonCounts& c = counter.counts();
    if (c.node_references > limits.max_nodes || c.nodes > limits.max_nodes)
      return makeError(ErrorCode::kTooManyNodes,
                       "the model has more node references than allowed (" +
                           std::to_string(limits.max_nodes) + ")");
    if (counter.overLimit())
      return makeError(ErrorCode::kDecodedTooLarge,
                       "the model declares more objects than its size allows");
  }
  auto parsed = parseJson(container->json, [](int depth, const std::string& key) {
    if (key == "extras") return false;
    return depth != 1 || std::find(std::begin(kDroppedMembers), std::end(kDroppedMembers), key) ==
                             std::end(kDroppedMembers);
  });
  if (!parsed) return std::move(parsed).error();
  json& doc = *parsed;

  PreparedModel out;
  if (auto it = doc.find("buffers"); it != doc.end()) {
    if (!it->is_array()) return malformed("'buffers' is not an array");
    for (size_t i = 0; i < it->size(); ++i) {
      json& b = (*it)[i];
      const std::string name = "buffer " + std::to_string(i);
      if (!b.is_object()) return malformed(name + " is not an object");
      BufferSource src;
      auto len = b.find("byteLength");
      if (len == b.end() || !getUnsigned(*len, &src.byte_length))
        return malformed(name + " has no valid byteLength");
      src.meshopt_fallback = isMeshoptFallback(b);
      auto uri_it = b.find("uri");
      const bool has_uri = uri_it != b.end();
      if (has_uri && !uri_it->is_string()) return malformed(name + " has a non-string uri");
      if (has_uri) src.uri = uri_it->get<std::string>();

      if (has_uri && startsWithNoCase(src.uri, "data:")) {
        bool known = false;
        size_t payload = 0;
        for (auto prefix : kDataPrefixes)
          if (std::string_view(src.uri).starts_with(prefix)) {
            known = true;
            payload = src.uri.size() - prefix.size();
          }
        if (!known) return malformed(name + " has an unsupported data URI (only base64 buffers)");
        // Decoded size is at most 3/4 of the payload: a declared length above that is a lie
        // (and must not make anything allocate it).
        if (src.byte_length > payload / 4 * 3 + 3)
          return malformed(name + " declares more bytes than its data URI holds");
        src.kind = BufferSource::Kind::kDataUri;
      } else if (has_uri) {
        if (std::string why = forbiddenUriReason(src.uri); !why.empty())
          return makeError(ErrorCode::kForbiddenUri,
                           "forbidden buffer URI '" + shortUri(src.uri) + "' (" + why + ")");
        const ByteView* res = findResource(input, src.uri);
        if (res == nullptr && !src.meshopt_fallback)
          return makeError(ErrorCode::kMissingResource,
                           "missing resource for buffer URI '" + shortUri(src.uri) + "'");
        if (res != nullptr) {
          if (res->size() < src.byte_length)
            return malformed("resource '" + shortUri(src.uri) + "' is shorter than " + name +
                             "'s byteLength");
          src.kind = BufferSource::Kind::kResource;
          src.bytes = res->subspan(0, src.byte_length);
        }
      } else if (container->glb && i == 0 && container->bin) {
        if (container->bin->size() < src.byte_length)
          return malformed("GLB BIN chunk is shorter than buffer 0's byteLength");
        src.kind = BufferSource::Kind::kGlbBin;
        src.bytes = container->bin->subspan(0, src.byte_length);
      } else if (!src.meshopt_fallback) {
        return malformed(name + " has no data (no uri and no GLB BIN chunk)");
      }
      if (src.kind != BufferSource::Kind::kDataUri) {
        // tinygltf only gets a one-byte placeholder; the loader reads `bytes` directly.
        b["uri"] = internalBufferName(i);
        b["byteLength"] = 1;
      }
      out.buffers.push_back(std::move(src));
    }
  }
  // tinygltf 2.7 rejects index accessors without a bufferView (Draco primitives, sparse-only
  // indices); the index accessor travels in a reserved extension entry instead.
  if (auto it = doc.find("meshes"); it != doc.end() && it->is_array()) {
    for (auto& mesh : *it) {
      if (!mesh.is_object()) continue;
      auto prims = mesh.find("primitives");
      if (prims == mesh.end() || !prims->is_array()) continue;
      for (auto& prim : *prims) {
        if (!prim.is_object()) continue;
        auto idx = prim.find("indices");
        if (idx == prim.end()) continue;
        json value = *idx;
        prim.erase(idx);
        auto ext = prim.find("extensions");
        if (ext != prim.end() && !ext->is_object())
          return malformed("primitive extensions is not an object");
        prim["extensions"][kIndicesKey] = json{{"accessor", std::move(value)}};
      }
    }
  }
  // Never needed for geometry (kDroppedMembers and extras were skipped while parsing): dropping
  // them keeps tinygltf from decoding or fetching anything, and from holding objects whose text
  // is short but whose tinygltf form is not.
  stripUnread(doc);
  out.json = doc.dump(-1, ' ', false, json::error_handler_t::replace);
  return out;
}

}  // namespace gltf

std::string percentDecode(std::string_view uri) {
  auto hex = [](char ch) -> int {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
  };
  std::string out;
  out.reserve(uri.size());
  for (size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && hex(uri[i + 1]) >= 0 && hex(uri[i + 2]) >= 0) {
      out.push_back(static_cast<char>(hex(uri[i + 1]) * 16 + hex(uri[i + 2])));
      i += 2;
    } else {
      out.push_back(uri[i]);
    }
  }
  return out;
}

Result<std::vector<std::string>> externalBufferUris(ByteView model) {
  auto container = gltf::splitContainer(model);
  if (!container) return std::move(container).error();
  auto parsed = gltf::parseJson(container->json, [](int depth, const std::string& key) {
    return depth != 1 || key == "buffers";
  });
  if (!parsed) return std::move(parsed).error();
  std::vector<std::string> uris;
  auto it = parsed->find("buffers");
  if (it == parsed->end()) return uris;
  if (!it->is_array()) return gltf::malformed("'buffers' is not an array");
  for (const auto& b : *it) {
    if (!b.is_object()) return gltf::malformed("a buffer is not an object");
    auto u = b.find("uri");
    if (u == b.end()) continue;
    if (!u->is_string()) return gltf::malformed("a buffer has a non-string uri");
    const std::string uri = u->get<std::string>();
    if (gltf::startsWithNoCase(uri, "data:")) continue;
    if (std::string why = gltf::forbiddenUriReason(uri); !why.empty())
      return makeError(ErrorCode::kForbiddenUri,
                       "forbidden buffer URI '" + gltf::shortUri(uri) + "' (" + why + ")");
    if (gltf::isMeshoptFallback(b)) continue;  // never read: the meshopt data replaces it
    uris.push_back(uri);
  }
  return uris;
}

}  // namespace bwthumb::engine
