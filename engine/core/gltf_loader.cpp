// SPDX-License-Identifier: GPL-3.0-or-later Stage `load`: glTF 2.0 -> MeshSoup. tinygltf parses the
// (pre-checked, rewritten) JSON; every index, range and count it hands back is validated here
// before use. See gltf_loader.h for the contract and docs/decisions/load.md (D-load-*) for the
// tolerated spec violations.
#include "bwthumb/core/gltf_loader.h"

#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <set>
#include <tuple>

#include "gltf_internal.h"

namespace bwthumb::engine {
namespace {

using gltf::BufferSource;
using gltf::PreparedModel;

// World coordinates beyond this magnitude are rejected (D-load-3): squares and sums of squares of
// coordinate differences then stay finite even in float arithmetic in later stages.
constexpr double kMaxCoordinate = 1e16;
constexpr size_t kMaxWarnings = 32;

// ---- In-memory file callbacks: tinygltf never reaches the real filesystem. -------------------

struct FsContext {
  const ModelInput* input = nullptr;
  size_t buffer_count = 0;
};

const uint8_t kPlaceholderByte = 0;

std::optional<ByteView> serve(const std::string& path, const FsContext& ctx) {
  for (size_t i = 0; i < ctx.buffer_count; ++i)
    if (path == gltf::internalBufferName(i)) return ByteView(&kPlaceholderByte, 1);
  // Defence in depth: only caller-supplied resources, and only under a safe relative name.
  if (!gltf::forbiddenUriReason(path).empty()) return std::nullopt;
  if (auto it = ctx.input->resources.find(path); it != ctx.input->resources.end())
    return it->second;
  if (auto it = ctx.input->resources.find(percentDecode(path)); it != ctx.input->resources.end())
    return it->second;
  return std::nullopt;
}

bool fsFileExists(const std::string& path, void* user) {
  return serve(path, *static_cast<const FsContext*>(user)).has_value();
}
std::string fsExpandFilePath(const std::string& path, void*) {
  return path;
}
bool fsReadWholeFile(std::vector<unsigned char>* out, std::string* err, const std::string& path,
                     void* user) {
  auto bytes = serve(path, *static_cast<const FsContext*>(user));
  if (!bytes) {
    if (err) *err += "not supplied: " + path + "\n";
    return false;
  }
  out->assign(bytes->begin(), bytes->end());
  return true;
}
bool fsWriteWholeFile(std::string* err, const std::string&, const std::vector<unsigned char>&,
                      void*) {
  if (err) *err += "writing is disabled\n";
  return false;
}
bool ignoreImage(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                 const unsigned char*, int, void*) {
  return true;  // images are never decoded
}

// ---- Small helpers. ---------------------------------------------------------------------------

Error malformed(std::string msg) {
  return makeError(ErrorCode::kMalformedModel, std::move(msg));
}

std::string clip(const std::string& s) {
  std::string out = s.substr(0, 80);
  for (char& ch : out)
    if (static_cast<unsigned char>(ch) < 0x20) ch = '?';
  return s.size() > 80 ? out + "..." : out;
}

// a * b + c with overflow detection.
bool mulAdd(uint64_t a, uint64_t b, uint64_t c, uint64_t* out) {
  uint64_t prod = 0;
  if (__builtin_mul_overflow(a, b, &prod) || __builtin_add_overflow(prod, c, out)) return false;
  return true;
}

int componentSize(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return 0;
  }
}

int componentCount(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return 1;
    case TINYGLTF_TYPE_VEC2:
      return 2;
    case TINYGLTF_TYPE_VEC3:
      return 3;
    case TINYGLTF_TYPE_VEC4:
      return 4;
    case TINYGLTF_TYPE_MAT2:
      return 4;
    case TINYGLTF_TYPE_MAT3:
      return 9;
    case TINYGLTF_TYPE_MAT4:
      return 16;
    default:
      return 0;
  }
}

// One component as double; normalized integers map to [0,1] / [-1,1] (glTF 2.0 §3.11).
double readComponent(const uint8_t* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      int8_t v;
      std::memcpy(&v, p, 1);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return normalized ? p[0] / 255.0 : p[0];
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t v;
      std::memcpy(&v, p, 4);
      return normalized ? v / 4294967295.0 : v;
    }
    default: {
      float v;
      std::memcpy(&v, p, 4);
      return v;
    }
  }
}

// A non-negative integer tinygltf value.
bool valueUnsigned(const tinygltf::Value& v, uint64_t* out) {
  if (v.IsInt()) {
    if (v.GetNumberAsInt() < 0) return false;
    *out = static_cast<uint64_t>(v.GetNumberAsInt());
    return true;
  }
  if (v.IsReal()) {
    const double d = v.GetNumberAsDouble();
    if (!(d >= 0 && d < 9007199254740992.0) || d != std::floor(d)) return false;
    *out = static_cast<uint64_t>(d);
    return true;
  }
  return false;
}

// Non-negative integer member of a tinygltf extension object.
bool extUnsigned(const tinygltf::Value& obj, const char* key, uint64_t* out, bool required) {
  if (!obj.Has(key)) return !required;
  return valueUnsigned(obj.Get(key), out);
}

std::string extString(const tinygltf::Value& obj, const char* key, const std::string& def) {
  if (!obj.Has(key) || !obj.Get(key).IsString()) return def;
  return obj.Get(key).Get<std::string>();
}

bool allFinite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double d) { return std::isfinite(d); });
}

Mat4 trs(const double* t, const double* r, const double* s) {
  double x = r[0], y = r[1], z = r[2], w = r[3];
  const double n = std::sqrt(x * x + y * y + z * z + w * w);
  if (n > 0) {
    x /= n;
    y /= n;
    z /= n;
    w /= n;
  } else {
    x = y = z = 0;
    w = 1;
  }
  Mat4 m;
  const double rot[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                            {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                            {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) m(row, col) = rot[row][col] * s[col];
    m(row, 3) = t[row];
  }
  return m;
}

bool finiteMatrix(const Mat4& m) {
  return std::all_of(m.m.begin(), m.m.end(), [](double d) { return std::isfinite(d); });
}

// Required extensions that cannot change the triangles we draw (D-load-4).
bool geometryNeutral(const std::string& e) {
  static const char* const kPrefixes[] = {"KHR_materials_", "KHR_texture_",   "EXT_texture_",
                                          "MSFT_texture_",  "EXT_materials_", "ADOBE_materials_"};
  for (const char* p : kPrefixes)
    if (e.rfind(p, 0) == 0) return true;
  static const std::set<std::string> kNames = {"KHR_lights_punctual",    "EXT_lights_image_based",
                                               "KHR_xmp_json_ld",        "KHR_xmp",
                                               "KHR_techniques_webgl",   "KHR_interactivity",
                                               "KHR_node_selectability", "KHR_node_hoverability",
                                               "KHR_animation_pointer",  "MSFT_lod"};
  return kNames.count(e) > 0;
}

bool supportedExtension(const std::string& e) {
  return e == "KHR_draco_mesh_compression" || e == "KHR_mesh_quantization" ||
         e == "EXT_meshopt_compression" || e == "EXT_mesh_gpu_instancing" ||
         e == "KHR_node_visibility";  // D-quality-3
}

// ---- The loader proper. ------------------------------------------------------------------------

struct PrimitiveGeometry {
  std::vector<float> positions;   // local space, 3 per vertex (morph targets applied)
  std::vector<uint32_t> corners;  // 3 per triangle
};

struct PlannedInstance {
  MeshInstance instance;
  std::vector<double> weights;  // morph weights in effect
};

class Loader {
 public:
  Loader(const tinygltf::Model& model, const PreparedModel& prepared, const Limits& limits)
      : m_(model), prepared_(prepared), limits_(limits) {}

  Result<MeshSoup> run(const LoadOptions& options);

 private:
  void warn(const std::string& msg) {
    if (warned_.insert(msg).second && soup_.report.warnings.size() < kMaxWarnings)
      soup_.report.warnings.push_back(msg);
  }
  Status charge(uint64_t bytes, const std::string& what) {
    if (bytes > limits_.max_decoded_bytes || decoded_ > limits_.max_decoded_bytes - bytes)
      return makeError(ErrorCode::kDecodedTooLarge, what + ": decoded data exceeds the limit");
    decoded_ += bytes;
    return Ok{};
  }

  Status checkExtensions();
  Result<ByteView> bufferBytes(int index, const std::string& what);
  Result<ByteView> viewBytes(int index, const std::string& what);
  template <class T>
  Result<std::vector<T>> readAccessor(int index, int components, bool indices,
                                      const std::string& what);
  Result<uint64_t> declaredTriangles(int mesh, int prim);
  Result<const PrimitiveGeometry*> geometry(int mesh, int prim, const std::vector<double>& weights);
  Result<Mat4> localMatrix(int node);
  Status validateNodes();
  Result<std::vector<int>> sceneRoots(const LoadOptions& options,
                                      const std::vector<uint32_t>& parents);
  std::vector<uint8_t> belowRoots(const std::vector<int>& roots) const;
  Result<bool> nodePlacements(int index, const Mat4& world, std::vector<Mat4>* placements);
  Status planInstances(int index, const std::vector<Mat4>& placements, bool instanced,
                       uint64_t* triangles);
  Status plan(const LoadOptions& options);
  Status decodeDracoPrimitives(const Deadline& deadline);
  Status emit();

  const tinygltf::Model& m_;
  const PreparedModel& prepared_;
  const Limits& limits_;
  MeshSoup soup_;
  std::set<std::string> warned_;
  uint64_t decoded_ = 0;
  std::map<int, std::vector<uint8_t>> meshopt_views_;
  std::map<std::tuple<int, int, std::vector<double>>, PrimitiveGeometry> geometry_;
  std::vector<std::vector<uint64_t>> declared_;  // per mesh, per primitive
  std::vector<std::vector<int>> indices_;        // per mesh, per primitive: index accessor or -1
  std::vector<PlannedInstance> planned_;
  // Decoded KHR_draco_mesh_compression primitives by (mesh, primitive), taken by geometry().
  std::map<std::pair<int, int>, gltf::DracoMesh> draco_meshes_;
};

Status Loader::checkExtensions() {
  for (const std::string& e : m_.extensionsRequired) {
    if (supportedExtension(e)) continue;
    if (geometryNeutral(e)) {
      warn("ignoring required extension " + clip(e) + " (does not affect geometry)");
      continue;
    }
    return makeError(ErrorCode::kUnsupportedModel,
                     "required extension " + clip(e) + " is not supported");
  }
  return Ok{};
}

Result<ByteView> Loader::bufferBytes(int index, const std::string& what) {
  if (index < 0 || static_cast<size_t>(index) >= prepared_.buffers.size())
    return malformed(what + " refers to a missing buffer");
  const BufferSource& src = prepared_.buffers[static_cast<size_t>(index)];
  switch (src.kind) {
    case BufferSource::Kind::kResource:
    case BufferSource::Kind::kGlbBin:
      return src.bytes;
    case BufferSource::Kind::kDataUri: {
      const auto& data = m_.buffers[static_cast<size_t>(index)].data;
      if (data.size() < src.byte_length)
        return malformed("buffer " + std::to_string(index) + " is truncated");
      return ByteView(data.data(), static_cast<size_t>(src.byte_length));
    }
    case BufferSource::Kind::kAbsent:
      break;
  }
  return malformed(what + " reads buffer " + std::to_string(index) + ", which has no data");
}

Result<ByteView> Loader::viewBytes(int index, const std::string& what) {
  if (index < 0 || static_cast<size_t>(index) >= m_.bufferViews.size())
    return malformed(what + " refers to a missing bufferView");
  if (auto it = meshopt_views_.find(index); it != meshopt_views_.end())
    return ByteView(it->second.data(), it->second.size());
  const tinygltf::BufferView& bv = m_.bufferViews[static_cast<size_t>(index)];
  const std::string name = "bufferView " + std::to_string(index);
  if (auto ext = bv.extensions.find("EXT_meshopt_compression"); ext != bv.extensions.end()) {
    const tinygltf::Value& e = ext->second;
    uint64_t buffer = 0, offset = 0, length = 0, stride = 0, count = 0;
    if (!e.IsObject() || !extUnsigned(e, "buffer", &buffer, true) ||
        !extUnsigned(e, "byteOffset", &offset, false) ||
        !extUnsigned(e, "byteLength", &length, true) ||
        !extUnsigned(e, "byteStride", &stride, true) || !extUnsigned(e, "count", &count, true) ||
        buffer > static_cast<uint64_t>(std::numeric_limits<int>::max()))
      return malformed(name + " has an invalid EXT_meshopt_compression object");
    auto src = bufferBytes(static_cast<int>(buffer), name);
    if (!src) return std::move(src).error();
    uint64_t end = 0;
    if (!mulAdd(1, offset, length, &end) || end > src->size())
      return malformed(name + ": compressed range is outside its buffer");
    uint64_t out_bytes = 0;
    if (stride > 256 || count > (1ull << 40) || !mulAdd(count, stride, 0, &out_bytes))
      return malformed(name + ": invalid meshopt count or byteStride");
    if (auto st = charge(out_bytes, name); !st) return std::move(st).error();
    gltf::MeshoptView mv{src->subspan(static_cast<size_t>(offset), static_cast<size_t>(length)),
                         count, stride, extString(e, "mode", ""), extString(e, "filter", "NONE")};
    auto decoded = gltf::decodeMeshopt(mv, name);
    if (!decoded) return std::move(decoded).error();
    auto& stored = meshopt_views_[index] = std::move(decoded).value();
    return ByteView(stored.data(), stored.size());
  }
  auto buf = bufferBytes(bv.buffer, name);
  if (!buf) return std::move(buf).error();
  uint64_t end = 0;
  if (!mulAdd(1, bv.byteOffset, bv.byteLength, &end) || end > buf->size())
    return malformed(name + " is outside its buffer");
  return buf->subspan(bv.byteOffset, bv.byteLength);
}

// Reads an accessor (dense part, then sparse substitution) into count*components values of T.
// `indices`: only unsigned byte/short/int SCALAR data is accepted.
template <class T>
Result<std::vector<T>> Loader::readAccessor(int index, int components, bool indices,
                                            const std::string& what) {
  if (index < 0 || static_cast<size_t>(index) >= m_.accessors.size())
    return malformed(what + " refers to a missing accessor");
  const tinygltf::Accessor& a = m_.accessors[static_cast<size_t>(index)];
  const std::string name = "accessor " + std::to_string(index);
  const int csize = componentSize(a.componentType);
  if (csize == 0) return malformed(name + " has an invalid componentType");
  if (componentCount(a.type) != components)
    return malformed(name + " has the wrong type for " + what);
  if (indices && (a.componentType == TINYGLTF_COMPONENT_TYPE_BYTE ||
                  a.componentType == TINYGLTF_COMPONENT_TYPE_SHORT ||
                  a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT))
    return malformed(name + " has an invalid componentType for indices");
  const uint64_t count = a.count;
  const uint64_t elem = static_cast<uint64_t>(csize) * components;
  const bool normalized = a.normalized && !indices;
  // Dense part: the whole strided range must lie inside the bufferView (overflow-checked).
  ByteView view;
  uint64_t stride = elem;
  if (a.bufferView >= 0 && count > 0) {
    auto v = viewBytes(a.bufferView, name);
    if (!v) return std::move(v).error();
    view = *v;
    const uint64_t declared_stride = m_.bufferViews[static_cast<size_t>(a.bufferView)].byteStride;
    if (declared_stride) stride = declared_stride;
    if (stride < elem) return malformed(name + ": byteStride is smaller than an element");
    uint64_t last = 0, end = 0;
    if (!mulAdd(count - 1, stride, a.byteOffset, &last) || !mulAdd(1, last, elem, &end) ||
        end > view.size())
      return malformed(name + " extends past the end of its bufferView");
  }
  uint64_t out_bytes = 0;
  if (count > (1ull << 40) || !mulAdd(count * components, sizeof(T), 0, &out_bytes) ||
      out_bytes > limits_.max_decoded_bytes)
    return makeError(ErrorCode::kDecodedTooLarge, name + " is too large");
  if (a.bufferView < 0) {
    // Zero-initialised (sparse or not): no file bytes back it, so it counts as decoded data.
    if (auto st = charge(out_bytes, name); !st) return std::move(st).error();
  }
  std::vector<T> out(static_cast<size_t>(count * components), T{});
  if (a.bufferView >= 0 && count > 0) {
    const uint8_t* base = view.data() + a.byteOffset;
    for (uint64_t i = 0; i < count; ++i) {
      const uint8_t* p = base + i * stride;
      for (int c = 0; c < components; ++c)
        out[static_cast<size_t>(i * components + c)] =
            static_cast<T>(readComponent(p + c * csize, a.componentType, normalized));
    }
  }
  if (a.sparse.isSparse) {
    const auto& sp = a.sparse;
    if (sp.count < 1 || static_cast<uint64_t>(sp.count) > count || sp.indices.byteOffset < 0 ||
        sp.values.byteOffset < 0)
      return malformed(name + " has an invalid sparse count or offset");
    const int isize = componentSize(sp.indices.componentType);
    if (isize == 0 || sp.indices.componentType == TINYGLTF_COMPONENT_TYPE_BYTE ||
        sp.indices.componentType == TINYGLTF_COMPONENT_TYPE_SHORT ||
        sp.indices.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT)
      return malformed(name + " has invalid sparse indices");
    auto iview = viewBytes(sp.indices.bufferView, name + " sparse indices");
    if (!iview) return std::move(iview).error();
    auto vview = viewBytes(sp.values.bufferView, name + " sparse values");
    if (!vview) return std::move(vview).error();
    const uint64_t n = static_cast<uint64_t>(sp.count);
    uint64_t iend = 0, vend = 0;
    if (!mulAdd(n, isize, static_cast<uint64_t>(sp.indices.byteOffset), &iend) ||
        iend > iview->size() ||
        !mulAdd(n, elem, static_cast<uint64_t>(sp.values.byteOffset), &vend) ||
        vend > vview->size())
      return malformed(name + ": sparse data extends past its bufferView");
    const uint8_t* ip = iview->data() + sp.indices.byteOffset;
    const uint8_t* vp = vview->data() + sp.values.byteOffset;
    for (uint64_t k = 0; k < n; ++k) {
      const auto target =
          static_cast<uint64_t>(readComponent(ip + k * isize, sp.indices.componentType, false));
      if (target >= count) return malformed(name + ": sparse index out of range");
      for (int c = 0; c < components; ++c)
        out[static_cast<size_t>(target * components + c)] =
            static_cast<T>(readComponent(vp + k * elem + c * csize, a.componentType, normalized));
    }
  }
  return out;
}

Result<uint64_t> Loader::declaredTriangles(int mesh, int prim) {
  const tinygltf::Primitive& p =
      m_.meshes[static_cast<size_t>(mesh)].primitives[static_cast<size_t>(prim)];
  const std::string name = "mesh " + std::to_string(mesh) + " primitive " + std::to_string(prim);
  if (p.mode < 0 || p.mode > TINYGLTF_MODE_TRIANGLE_FAN)
    return malformed(name + " has an invalid mode");
  int indices = -1;
  if (auto e = p.extensions.find(gltf::kIndicesKey); e != p.extensions.end()) {
    uint64_t v = 0;
    if (!e->second.IsObject() || !extUnsigned(e->second, "accessor", &v, true) ||
        v >= m_.accessors.size())
      return malformed(name + " refers to a missing indices accessor");
    indices = static_cast<int>(v);
  }
  indices_[static_cast<size_t>(mesh)].push_back(indices);
  if (p.mode < TINYGLTF_MODE_TRIANGLES) return uint64_t{0};
  auto pos = p.attributes.find("POSITION");
  if (pos == p.attributes.end()) return uint64_t{0};
  const int acc = indices >= 0 ? indices : pos->second;
  if (acc < 0 || static_cast<size_t>(acc) >= m_.accessors.size())
    return malformed(name + " refers to a missing accessor");
  if (pos->second < 0 || static_cast<size_t>(pos->second) >= m_.accessors.size())
    return malformed(name + " refers to a missing accessor");
  const uint64_t n = m_.accessors[static_cast<size_t>(acc)].count;
  if (p.mode == TINYGLTF_MODE_TRIANGLES) return n / 3;
  return n >= 3 ? n - 2 : 0;
}

Result<const PrimitiveGeometry*> Loader::geometry(int mesh, int prim,
                                                  const std::vector<double>& weights) {
  const tinygltf::Primitive& p =
      m_.meshes[static_cast<size_t>(mesh)].primitives[static_cast<size_t>(prim)];
  const std::string name = "mesh " + std::to_string(mesh) + " primitive " + std::to_string(prim);
  const bool draco = p.extensions.count("KHR_draco_mesh_compression") > 0;
  if (draco && !p.targets.empty() &&
      std::any_of(weights.begin(), weights.end(), [](double w) { return w != 0; }))
    warn("morph targets of a Draco-compressed primitive are ignored (" + name + ")");
  // A Draco primitive ignores its morph targets, so its geometry does not depend on the weights
  // (and its decoded mesh, decoded once, is taken by the first call).
  auto key = std::make_tuple(mesh, prim, draco ? std::vector<double>{} : weights);
  if (auto it = geometry_.find(key); it != geometry_.end()) return &it->second;
  const int indices = indices_[static_cast<size_t>(mesh)][static_cast<size_t>(prim)];
  PrimitiveGeometry g;
  if (p.mode < TINYGLTF_MODE_TRIANGLES) {
    static const char* const kModes[] = {"points", "lines", "line loop", "line strip"};
    warn("skipped " + std::string(kModes[p.mode]) + " primitive (" + name + ")");
  } else if (p.attributes.find("POSITION") == p.attributes.end()) {
    warn("skipped primitive without POSITION (" + name + ")");
  } else if (draco) {
    auto dm = draco_meshes_.find({mesh, prim});
    if (dm == draco_meshes_.end())
      return makeError(ErrorCode::kInternal, "model could not be read",
                       name + ": Draco primitive was not decoded");
    g.positions = std::move(dm->second.positions);
    g.corners = std::move(dm->second.indices);
    draco_meshes_.erase(dm);
  } else {
    auto pos = readAccessor<float>(p.attributes.at("POSITION"), 3, false, name + " POSITION");
    if (!pos) return std::move(pos).error();
    g.positions = std::move(pos).value();
    for (size_t t = 0; t < p.targets.size() && t < weights.size(); ++t) {
      auto tp = p.targets[t].find("POSITION");
      if (tp == p.targets[t].end() || weights[t] == 0) continue;
      auto d = readAccessor<float>(tp->second, 3, false, name + " morph target POSITION");
      if (!d) return std::move(d).error();
      if (d->size() != g.positions.size())
        return malformed(name + ": morph target count differs from POSITION count");
      const auto w = static_cast<float>(weights[t]);
      for (size_t i = 0; i < d->size(); ++i) g.positions[i] += w * (*d)[i];
    }
    const uint64_t vertices = g.positions.size() / 3;
    std::vector<uint32_t> idx;
    if (indices >= 0) {
      auto r = readAccessor<uint32_t>(indices, 1, true, name + " indices");
      if (!r) return std::move(r).error();
      idx = std::move(r).value();
      for (uint32_t v : idx)
        if (v >= vertices)
          return malformed("accessor " + std::to_string(indices) + ": index out of range (" + name +
                           ")");
    } else {
      if (vertices > std::numeric_limits<uint32_t>::max())
        return malformed(name + " has too many vertices");
      idx.resize(static_cast<size_t>(vertices));
      for (uint32_t i = 0; i < idx.size(); ++i) idx[i] = i;
    }
    const size_t n = idx.size();
    if (p.mode == TINYGLTF_MODE_TRIANGLES) {
      if (n % 3 != 0) warn("ignored trailing indices of " + name);
      g.corners.assign(idx.begin(), idx.begin() + static_cast<std::ptrdiff_t>(n - n % 3));
    } else {
      g.corners.reserve(n >= 3 ? (n - 2) * 3 : 0);
      for (size_t i = 0; i + 2 < n; ++i) {
        if (p.mode == TINYGLTF_MODE_TRIANGLE_STRIP) {  // glTF 2.0 §3.7.2.1: keep orientation
          const bool odd = i % 2 != 0;
          g.corners.insert(g.corners.end(),
                           {idx[i], idx[odd ? i + 2 : i + 1], idx[odd ? i + 1 : i + 2]});
        } else {
          g.corners.insert(g.corners.end(), {idx[i + 1], idx[i + 2], idx[0]});
        }
      }
    }
  }
  if (auto st =
          charge(g.positions.size() * sizeof(float) + g.corners.size() * sizeof(uint32_t), name);
      !st)
    return std::move(st).error();
  auto [it, inserted] = geometry_.emplace(std::move(key), std::move(g));
  return &it->second;
}

Result<Mat4> Loader::localMatrix(int index) {
  const tinygltf::Node& n = m_.nodes[static_cast<size_t>(index)];
  const std::string name = "node " + std::to_string(index);
  if (!allFinite(n.matrix) || !allFinite(n.translation) || !allFinite(n.rotation) ||
      !allFinite(n.scale))
    return makeError(ErrorCode::kInvalidGeometry, name + " has a non-finite transform");
  if (n.matrix.size() == 16) {
    Mat4 m;
    std::copy(n.matrix.begin(), n.matrix.end(), m.m.begin());
    return m;
  }
  if (!n.matrix.empty() || (!n.translation.empty() && n.translation.size() != 3) ||
      (!n.rotation.empty() && n.rotation.size() != 4) || (!n.scale.empty() && n.scale.size() != 3))
    return malformed(name + " has a transform of the wrong size");
  const double t0[3] = {0, 0, 0}, r0[4] = {0, 0, 0, 1}, s0[3] = {1, 1, 1};
  return trs(n.translation.empty() ? t0 : n.translation.data(),
             n.rotation.empty() ? r0 : n.rotation.data(), n.scale.empty() ? s0 : n.scale.data());
}

Status Loader::validateNodes() {
  const size_t count = m_.nodes.size();
  for (size_t i = 0; i < count; ++i) {
    const tinygltf::Node& n = m_.nodes[i];
    for (int c : n.children)
      if (c < 0 || static_cast<size_t>(c) >= count)
        return malformed("node " + std::to_string(i) + " has a missing child");
    if (n.mesh < -1 || (n.mesh >= 0 && static_cast<size_t>(n.mesh) >= m_.meshes.size()))
      return malformed("node " + std::to_string(i) + " refers to a missing mesh");
  }
  // Cycle detection: iterative DFS, colour 1 = on the current path.
  std::vector<uint8_t> colour(count, 0);
  std::vector<std::pair<size_t, size_t>> stack;
  for (size_t root = 0; root < count; ++root) {
    if (colour[root]) continue;
    stack.push_back({root, 0});
    colour[root] = 1;
    while (!stack.empty()) {
      auto& [node, next] = stack.back();
      const auto& children = m_.nodes[node].children;
      if (next < children.size()) {
        const auto c = static_cast<size_t>(children[next++]);
        if (colour[c] == 1)
          return malformed("node " + std::to_string(c) + " is its own ancestor (cycle)");
        if (colour[c] == 0) {
          colour[c] = 1;
          stack.push_back({c, 0});
        }
      } else {
        colour[node] = 2;
        stack.pop_back();
      }
    }
  }
  return Ok{};
}

// plan(), step 1: the scene to draw (D-load-8) and its root nodes; sets report.scene.
Result<std::vector<int>> Loader::sceneRoots(const LoadOptions& options,
                                            const std::vector<uint32_t>& parents) {
  auto& report = soup_.report;
  std::vector<int> roots;
  if (options.scene) {
    if (*options.scene < 0 || static_cast<size_t>(*options.scene) >= m_.scenes.size())
      return makeError(ErrorCode::kInvalidParameter,
                       "scene " + std::to_string(*options.scene) + " does not exist");
    report.scene = *options.scene;
  } else if (m_.defaultScene >= 0) {
    if (static_cast<size_t>(m_.defaultScene) >= m_.scenes.size())
      return malformed("default scene " + std::to_string(m_.defaultScene) + " does not exist");
    report.scene = m_.defaultScene;
  } else {
    report.scene = 0;
  }
  if (m_.scenes.empty()) {
    warn("file has no scenes; drawing all root nodes");
    for (size_t i = 0; i < m_.nodes.size(); ++i)
      if (parents[i] == 0) roots.push_back(static_cast<int>(i));
  } else {
    for (int r : m_.scenes[static_cast<size_t>(report.scene)].nodes) {
      if (r < 0 || static_cast<size_t>(r) >= m_.nodes.size())
        return malformed("scene " + std::to_string(report.scene) + " refers to a missing node");
      roots.push_back(r);
    }
  }
  return roots;
}

// plan(), step 2 (D-load-1): which nodes are descendants of some root. A scene root that is also
// a descendant of another root is drawn under that parent only.
std::vector<uint8_t> Loader::belowRoots(const std::vector<int>& roots) const {
  std::vector<uint8_t> below(m_.nodes.size(), 0);
  std::vector<int> stack;
  for (int r : roots)
    for (int c : m_.nodes[static_cast<size_t>(r)].children) stack.push_back(c);
  while (!stack.empty()) {
    const int n = stack.back();
    stack.pop_back();
    if (below[static_cast<size_t>(n)]) continue;
    below[static_cast<size_t>(n)] = 1;
    for (int c : m_.nodes[static_cast<size_t>(n)].children) stack.push_back(c);
  }
  return below;
}

// plan(), step 3: the world matrices a node's mesh is drawn with, appended to `placements`, and
// the node's count against max_nodes (D-load-6): its EXT_mesh_gpu_instancing instances when it
// has any, else one placement (none without a mesh). Returns whether the node is GPU-instanced.
Result<bool> Loader::nodePlacements(int index, const Mat4& world, std::vector<Mat4>* placements) {
  auto& report = soup_.report;
  const tinygltf::Node& node = m_.nodes[static_cast<size_t>(index)];
  bool instanced = false;
  auto gi = node.extensions.find("EXT_mesh_gpu_instancing");
  if (node.mesh >= 0 && gi != node.extensions.end() && gi->second.IsObject() &&
      gi->second.Has("attributes") && gi->second.Get("attributes").IsObject()) {
    const tinygltf::Value& attrs = gi->second.Get("attributes");
    const std::string name = "node " + std::to_string(index) + " EXT_mesh_gpu_instancing";
    int acc[3] = {-1, -1, -1};
    const char* keys[3] = {"TRANSLATION", "ROTATION", "SCALE"};
    uint64_t count = 0;
    bool any = false;
    for (int k = 0; k < 3; ++k) {
      uint64_t v = 0;
      if (!attrs.Has(keys[k])) continue;
      if (!extUnsigned(attrs, keys[k], &v, true) || v >= m_.accessors.size())
        return malformed(name + " refers to a missing accessor");
      acc[k] = static_cast<int>(v);
      const uint64_t c = m_.accessors[v].count;
      if (any && c != count) return malformed(name + " accessors differ in count");
      count = c;
      any = true;
    }
    if (any) {
      instanced = true;
      if (count > limits_.max_nodes || report.node_instances > limits_.max_nodes - count)
        return makeError(ErrorCode::kTooManyNodes, "too many node instances");
      report.node_instances += count;
      std::vector<float> t, r, s;
      for (int k = 0; k < 3; ++k) {
        if (acc[k] < 0) continue;
        auto v = readAccessor<float>(acc[k], k == 1 ? 4 : 3, false, name + " " + keys[k]);
        if (!v) return std::move(v).error();
        (k == 0 ? t : k == 1 ? r : s) = std::move(v).value();
      }
      for (uint64_t i = 0; i < count; ++i) {
        double tt[3] = {0, 0, 0}, rr[4] = {0, 0, 0, 1}, ss[3] = {1, 1, 1};
        for (int c = 0; c < 3; ++c) {
          if (!t.empty()) tt[c] = t[i * 3 + c];
          if (!s.empty()) ss[c] = s[i * 3 + c];
        }
        for (int c = 0; c < 4 && !r.empty(); ++c) rr[c] = r[i * 4 + c];
        const Mat4 w = world * trs(tt, rr, ss);
        if (!finiteMatrix(w))
          return makeError(ErrorCode::kInvalidGeometry, name + " has a non-finite transform");
        placements->push_back(w);
      }
    } else {
      warn(name + " has no attributes; ignored");
    }
  }
  if (!instanced) {
    if (report.node_instances >= limits_.max_nodes)
      return makeError(ErrorCode::kTooManyNodes, "too many node instances");
    ++report.node_instances;
    if (node.mesh >= 0) placements->push_back(world);
  }
  return instanced;
}

// plan(), step 4: one PlannedInstance per placement of the node's mesh, with the morph weights in
// effect; adds the mesh's declared triangles to `triangles` and checks max_triangles (D-load-6).
Status Loader::planInstances(int index, const std::vector<Mat4>& placements, bool instanced,
                             uint64_t* triangles) {
  const tinygltf::Node& node = m_.nodes[static_cast<size_t>(index)];
  const auto& mesh = m_.meshes[static_cast<size_t>(node.mesh)];
  uint64_t mesh_tris = 0;
  for (uint64_t t : declared_[static_cast<size_t>(node.mesh)]) mesh_tris += t;
  for (size_t i = 0; i < placements.size(); ++i) {
    PlannedInstance p;
    p.instance.node = index;
    p.instance.mesh = node.mesh;
    p.instance.gpu_instance = instanced ? static_cast<int32_t>(i) : -1;
    p.instance.node_name = node.name;
    p.instance.mesh_name = mesh.name;
    p.instance.world = placements[i];
    p.weights = node.weights.empty() ? mesh.weights : node.weights;
    if (!allFinite(p.weights))
      return makeError(ErrorCode::kInvalidGeometry,
                       "node " + std::to_string(index) + " has non-finite morph weights");
    if (mesh_tris > limits_.max_triangles || *triangles > limits_.max_triangles - mesh_tris)
      return makeError(ErrorCode::kTooManyTriangles, "the scene has more triangles than allowed (" +
                                                         std::to_string(limits_.max_triangles) +
                                                         ")");
    *triangles += mesh_tris;
    planned_.push_back(std::move(p));
  }
  return Ok{};
}

// Chooses the scene, walks it and records every mesh placement; checks node and triangle limits
// before anything is decoded or emitted. Steps: sceneRoots, belowRoots, then a depth-first walk
// that calls nodePlacements and planInstances per drawn node.
Status Loader::plan(const LoadOptions& options) {
  auto& report = soup_.report;
  report.nodes_in_file = m_.nodes.size();
  report.scenes_in_file = m_.scenes.size();
  if (auto st = validateNodes(); !st) return st;

  std::vector<uint32_t> parents(m_.nodes.size(), 0);
  for (const auto& n : m_.nodes)
    for (int c : n.children) ++parents[static_cast<size_t>(c)];
  auto roots = sceneRoots(options, parents);
  if (!roots) return std::move(roots).error();
  // D-load-1: every node is drawn at most once. A scene root that is also a descendant of another
  // root is drawn under that parent only; a node with several parents under the first one reached.
  const std::vector<uint8_t> below = belowRoots(*roots);
  std::vector<uint8_t> drawn(m_.nodes.size(), 0);
  std::vector<std::pair<int, Mat4>> stack;
  for (auto r = roots->rbegin(); r != roots->rend(); ++r) {
    if (below[static_cast<size_t>(*r)]) {
      warn("node " + std::to_string(*r) +
           " is listed in the scene but is a child of another node; drawn once");
      continue;
    }
    if (parents[static_cast<size_t>(*r)] > 0)
      warn("node " + std::to_string(*r) +
           " is listed in the scene but is a child of another node; drawn as a root");
    stack.push_back({*r, Mat4::identity()});
  }
  uint64_t triangles = 0;
  while (!stack.empty()) {
    auto [index, parent] = stack.back();
    stack.pop_back();
    if (drawn[static_cast<size_t>(index)]) {
      warn("node " + std::to_string(index) + " is reached more than once; drawn once");
      // Every reference counts against max_nodes, drawn or not (D-load-12).
      if (report.node_instances >= limits_.max_nodes)
        return makeError(ErrorCode::kTooManyNodes, "too many node instances");
      ++report.node_instances;
      continue;
    }
    drawn[static_cast<size_t>(index)] = 1;
    const tinygltf::Node& node = m_.nodes[static_cast<size_t>(index)];
    // KHR_node_visibility: `visible: false` hides the node and its subtree (D-quality-3).
    if (auto v = node.extensions.find("KHR_node_visibility");
        v != node.extensions.end() && v->second.IsObject() && v->second.Has("visible") &&
        v->second.Get("visible").IsBool() && !v->second.Get("visible").Get<bool>()) {
      continue;
    }
    auto local = localMatrix(index);
    if (!local) return std::move(local).error();
    const Mat4 world = parent * *local;
    if (!finiteMatrix(world))
      return makeError(ErrorCode::kInvalidGeometry,
                       "node " + std::to_string(index) + " has a non-finite world transform");

    std::vector<Mat4> placements;  // world matrices of this node's mesh (gpu instances or one)
    auto instanced = nodePlacements(index, world, &placements);
    if (!instanced) return std::move(instanced).error();
    if (node.mesh >= 0)
      if (auto st = planInstances(index, placements, *instanced, &triangles); !st) return st;
    const auto& children = node.children;
    for (auto c = children.rbegin(); c != children.rend(); ++c) stack.push_back({*c, world});
  }
  // Soup memory (positions + sources) is decoded data too.
  if (auto st = charge(triangles * (3 * sizeof(Vec3f) + sizeof(TriangleSource)), "scene"); !st)
    return st;
  return Ok{};
}

// Decodes every Draco primitive the planned instances draw, all in one isolated child process
// (D-load-11), after checking the declared sizes against the decoded-bytes budget. A primitive
// drawn with several morph weight sets is decoded once (its morph targets are ignored).
Status Loader::decodeDracoPrimitives(const Deadline& deadline) {
  std::vector<gltf::DracoJob> jobs;
  std::vector<std::pair<int, int>> keys;
  std::set<std::pair<int, int>> seen;
  uint64_t declared_bytes = 0;
  for (const auto& planned : planned_) {
    const int mesh = planned.instance.mesh;
    const auto& prims = m_.meshes[static_cast<size_t>(mesh)].primitives;
    for (size_t k = 0; k < prims.size(); ++k) {
      const tinygltf::Primitive& p = prims[k];
      auto draco = p.extensions.find("KHR_draco_mesh_compression");
      auto position = p.attributes.find("POSITION");
      if (draco == p.extensions.end() || p.mode < TINYGLTF_MODE_TRIANGLES ||
          position == p.attributes.end() || !seen.insert({mesh, static_cast<int>(k)}).second)
        continue;
      const std::string name = "mesh " + std::to_string(mesh) + " primitive " + std::to_string(k);
      const tinygltf::Value& e = draco->second;
      uint64_t view = 0, pos_id = 0;
      if (!e.IsObject() || !extUnsigned(e, "bufferView", &view, true) || !e.Has("attributes") ||
          !e.Get("attributes").IsObject() ||
          !extUnsigned(e.Get("attributes"), "POSITION", &pos_id, true) ||
          view > static_cast<uint64_t>(std::numeric_limits<int>::max()) ||
          pos_id > static_cast<uint64_t>(std::numeric_limits<int>::max()))
        return malformed(name + " has an invalid KHR_draco_mesh_compression object");
      auto bytes = viewBytes(static_cast<int>(view), name);
      if (!bytes) return std::move(bytes).error();
      // The accessors declare what the Draco data decodes to: refuse before decoding when even
      // that does not fit (the decoder refuses data that declares or decodes to more).
      const uint64_t points = m_.accessors[static_cast<size_t>(position->second)].count;
      const uint64_t faces = declared_[static_cast<size_t>(mesh)][k];
      const uint64_t remaining = limits_.max_decoded_bytes - decoded_;
      const uint64_t need = points > remaining / 12 || faces > remaining / 12
                                ? remaining + 1
                                : points * 12 + faces * 12;
      if (need > remaining || declared_bytes > remaining - need)
        return makeError(ErrorCode::kDecodedTooLarge, name + ": decoded Draco mesh is too large");
      declared_bytes += need;
      jobs.push_back({*bytes, static_cast<int>(pos_id), points, faces, name});
      keys.emplace_back(mesh, static_cast<int>(k));
    }
  }
  if (jobs.empty()) return Ok{};
  auto meshes = gltf::decodeDraco(jobs, deadline);
  if (!meshes) return std::move(meshes).error();
  for (size_t i = 0; i < keys.size(); ++i) draco_meshes_[keys[i]] = std::move((*meshes)[i]);
  return Ok{};
}

Status Loader::emit() {
  uint64_t total = 0;
  for (const auto& p : planned_) {
    const auto& mesh = m_.meshes[static_cast<size_t>(p.instance.mesh)];
    for (size_t k = 0; k < mesh.primitives.size(); ++k)
      total += declared_[static_cast<size_t>(p.instance.mesh)][k];
  }
  soup_.positions.reserve(static_cast<size_t>(total * 3));
  soup_.corner_ids.reserve(static_cast<size_t>(total * 3));
  soup_.triangles.reserve(static_cast<size_t>(total));
  uint64_t next_id = 0;  // first vertex id of the current primitive
  for (const auto& p : planned_) {
    const auto id = static_cast<uint32_t>(soup_.instances.size());
    soup_.instances.push_back(p.instance);
    const Mat4& w = p.instance.world;
    const bool flip = w.det3() < 0;
    const auto& mesh = m_.meshes[static_cast<size_t>(p.instance.mesh)];
    for (size_t k = 0; k < mesh.primitives.size(); ++k) {
      auto g = geometry(p.instance.mesh, static_cast<int>(k), p.weights);
      if (!g) return std::move(g).error();
      const auto& pos = (*g)->positions;
      const auto& c = (*g)->corners;
      for (size_t t = 0; t + 2 < c.size(); t += 3) {
        const uint32_t tri[3] = {c[t], flip ? c[t + 2] : c[t + 1], flip ? c[t + 1] : c[t + 2]};
        for (uint32_t v : tri) {
          const Vec3 local{pos[v * 3ull], pos[v * 3ull + 1], pos[v * 3ull + 2]};
          const Vec3 world = w.transformPoint(local);
          if (!isFinite(world) || std::abs(world.x) > kMaxCoordinate ||
              std::abs(world.y) > kMaxCoordinate || std::abs(world.z) > kMaxCoordinate)
            return makeError(ErrorCode::kInvalidGeometry,
                             "mesh " + std::to_string(p.instance.mesh) +
                                 " has non-finite or out-of-range positions");
          soup_.positions.push_back(Vec3f::from(world));
          soup_.corner_ids.push_back(static_cast<uint32_t>(next_id + v));
        }
        soup_.triangles.push_back({id, static_cast<uint32_t>(k)});
      }
      next_id += pos.size() / 3;
      if (next_id >= UINT32_MAX) {
        soup_.corner_ids = {};  // ids would overflow: the weld hashes positions instead
        next_id = 0;
      }
    }
  }
  if (soup_.corner_ids.size() != soup_.positions.size()) soup_.corner_ids = {};
  soup_.report.triangles_in_scene = soup_.triangles.size();
  return Ok{};
}

Result<MeshSoup> Loader::run(const LoadOptions& options) {
  auto& report = soup_.report;
  report.extensions_used = m_.extensionsUsed;
  report.extensions_required = m_.extensionsRequired;
  for (const auto& w : prepared_.warnings) warn(w);
  if (prepared_.buffers.size() != m_.buffers.size())
    return makeError(ErrorCode::kInternal, "model could not be read",
                     "buffer count mismatch after pre-pass");
  if (auto st = checkExtensions(); !st) return std::move(st).error();
  declared_.resize(m_.meshes.size());
  indices_.resize(m_.meshes.size());
  for (size_t mi = 0; mi < m_.meshes.size(); ++mi) {
    for (size_t k = 0; k < m_.meshes[mi].primitives.size(); ++k) {
      auto n = declaredTriangles(static_cast<int>(mi), static_cast<int>(k));
      if (!n) return std::move(n).error();
      declared_[mi].push_back(*n);
      report.triangles_in_meshes += *n;
    }
  }
  if (auto st = plan(options); !st) return std::move(st).error();
  if (auto st = decodeDracoPrimitives(options.deadline); !st) return std::move(st).error();
  if (auto st = emit(); !st) return std::move(st).error();
  if (soup_.triangles.empty())
    return makeError(ErrorCode::kEmptyScene, "the scene has no triangles");
  return std::move(soup_);
}

}  // namespace

Result<MeshSoup> loadGltf(const ModelInput& input, const LoadOptions& options,
                          const Limits& limits) {
  uint64_t input_bytes = input.model.size();
  for (const auto& [uri, bytes] : input.resources) input_bytes += bytes.size();
  if (input_bytes > limits.max_input_bytes)
    return makeError(ErrorCode::kInputTooLarge,
                     "input is larger than " + std::to_string(limits.max_input_bytes) + " bytes");
  try {
    auto prepared = gltf::prepareModel(input, limits);
    if (!prepared) return std::move(prepared).error();
    if (prepared->json.size() > std::numeric_limits<unsigned int>::max())
      return makeError(ErrorCode::kInputTooLarge, "model JSON is too large");

    FsContext ctx{&input, prepared->buffers.size()};
    tinygltf::TinyGLTF parser;
    parser.SetFsCallbacks(
        {&fsFileExists, &fsExpandFilePath, &fsReadWholeFile, &fsWriteWholeFile, &ctx});
    parser.SetImageLoader(&ignoreImage, nullptr);
    tinygltf::Model model;
    std::string err, warn;
    if (!parser.LoadASCIIFromString(&model, &err, &warn, prepared->json.data(),
                                    static_cast<unsigned int>(prepared->json.size()), "")) {
      return makeError(ErrorCode::kMalformedModel, "model is not valid glTF 2.0", err);
    }
    Loader loader(model, *prepared, limits);
    return loader.run(options);
  } catch (const std::bad_alloc&) {
    return makeError(ErrorCode::kDecodedTooLarge, "model needs too much memory");
  } catch (const std::exception& e) {
    return makeError(ErrorCode::kMalformedModel, "model could not be read", e.what());
  }
}

}  // namespace bwthumb::engine
