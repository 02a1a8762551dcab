// SPDX-License-Identifier: GPL-3.0-or-later
// 3MF -> MeshSoup (D-format-7). lib3mf 1.8 (Debian lib3mf-dev) reads the package from memory
// (lib3mf_reader_readfrombuffer), but neither its ZIP inflation nor its XML parse can be bounded
// from outside: it runs in an isolated child process (isolated_run.h, as the Draco decoder, D-load-11)
// with a CPU budget from the package's declared uncompressed size and a memory allowance; the
// parent first reads the ZIP central directory itself and refuses packages whose declared
// uncompressed size exceeds the decoded-bytes budget. The child walks the build items (through
// components objects, composing transforms) and writes every placed mesh's triangles, as local
// float positions plus vertex indices, into shared memory sized by the triangle and node limits;
// the parent validates the counts and indices, transforms and checks positions (SoupBuilder).
// The library is loaded on the first 3MF input, not at process start (D-format-8).
#include <Model/COM/NMR_DLLInterfaces.h>
#include <dlfcn.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <set>
#include <string>
#include <vector>

#include "format_loaders.h"
#include "isolated_run.h"
#include "soup_builder.h"

namespace bwthumb::engine::formats {
namespace {

constexpr ModelFormat kF = ModelFormat::k3mf;

enum ChildError : int32_t {
  kOk = 0,
  kReadFailed,
  kTooManyTriangles,
  kTooManyNodes,
  kTooDeep,
  kBadIndex,
  kOutOfMemory,
  kLibraryFailed,
};

struct Header {
  uint64_t done = 0;
  int32_t error = kOk;
  uint32_t library_error = 0;
  uint64_t instances = 0;
  uint64_t triangles = 0;
  uint64_t build_items = 0;
  uint64_t triangles_in_objects = 0;
};

struct InstanceRecord {
  uint32_t object_id = 0;
  uint32_t build_item = 0;
  uint64_t first_triangle = 0;
  uint64_t triangles = 0;
  uint64_t vertices = 0;
  double world[16];  // column-major, as Mat4
  char name[64];
};

struct TriangleRecord {
  float p[9];
  uint32_t v[3];
};

std::string hex(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%X", v);
  return buf;
}

uint32_t readLe(const uint8_t* p, int n) {
  uint32_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = v << 8 | p[i];
  return v;
}

// Sum of the uncompressed sizes the ZIP central directory declares; nullopt when there is no
// readable central directory. ZIP64 entries count as unbounded (UINT64_MAX).
std::optional<uint64_t> declaredUncompressed(ByteView b, uint64_t* entries) {
  if (b.size() < 22) return std::nullopt;
  const size_t lowest = b.size() > 22 + 65535 ? b.size() - 22 - 65535 : 0;
  for (size_t at = b.size() - 22 + 1; at-- > lowest;) {
    if (readLe(b.data() + at, 4) != 0x06054b50) continue;
    const uint64_t count = readLe(b.data() + at + 10, 2);
    const uint64_t size = readLe(b.data() + at + 12, 4);
    const uint64_t offset = readLe(b.data() + at + 16, 4);
    if (offset > at || size > at - offset) return std::nullopt;
    uint64_t total = 0;
    size_t p = static_cast<size_t>(offset);
    const size_t end = static_cast<size_t>(offset + size);
    for (uint64_t i = 0; i < count; ++i) {
      if (end - p < 46 || readLe(b.data() + p, 4) != 0x02014b50) return std::nullopt;
      const uint64_t usize = readLe(b.data() + p + 24, 4);
      const uint64_t more = readLe(b.data() + p + 28, 2) + readLe(b.data() + p + 30, 2) + readLe(b.data() + p + 32, 2);
      if (usize == 0xFFFFFFFFu) return UINT64_MAX;
      total += usize;
      if (end - p - 46 < more) return std::nullopt;
      p += 46 + static_cast<size_t>(more);
    }
    *entries = count;
    return total;
  }
  return std::nullopt;
}

// lib3mf's entry points, resolved from the shared library on the first 3MF input (D-format-8):
// lib3MF and what it loads (libzip, libcrypto, ...) hold about a third of the symbol relocations
// a process would otherwise do at start-up, for a format few inputs use.
#define BWTHUMB_LIB3MF_FUNCTIONS(X) X(builditem_getobjectresource) X(builditem_getobjecttransform) X(builditem_hasobjecttransform) X(builditemiterator_getcurrent) X(builditemiterator_movenext) X(component_getobjectresource) X(component_gettransform) X(component_hastransform) X(componentsobject_getcomponent) X(componentsobject_getcomponentcount) X(createmodel) X(getlasterror) X(meshobject_gettrianglecount) X(meshobject_gettriangleindices) X(meshobject_getvertexcount) X(meshobject_getvertices) X(model_getbuilditems) X(model_queryreader) X(object_getnameutf8) X(object_iscomponentsobject) X(object_ismeshobject) X(reader_readfrombuffer) X(resource_getresourceid)

struct Lib3mf {
#define BWTHUMB_LIB3MF_POINTER(name) decltype(&NMR::lib3mf_##name) name = nullptr;
  BWTHUMB_LIB3MF_FUNCTIONS(BWTHUMB_LIB3MF_POINTER)
#undef BWTHUMB_LIB3MF_POINTER
  bool loaded = false;
  std::string error;  // why not, when not loaded
};

// Loaded once per process (thread-safe static initialisation) and never unloaded; in the parent,
// before any fork, so that the child calls into an already mapped library.
const Lib3mf& lib3mf() {
  static const Lib3mf lib = [] {
    Lib3mf l;
    void* handle = dlopen(BWTHUMB_LIB3MF_SONAME, RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* why = dlerror();
      l.error = why != nullptr ? why : "dlopen failed";
      return l;
    }
    bool ok = true;
#define BWTHUMB_LIB3MF_RESOLVE(name)                                                     \
  if (ok) {                                                                             \
    l.name = reinterpret_cast<decltype(l.name)>(dlsym(handle, "lib3mf_" #name));         \
    if (l.name == nullptr) ok = false, l.error = "no symbol lib3mf_" #name;              \
  }
    BWTHUMB_LIB3MF_FUNCTIONS(BWTHUMB_LIB3MF_RESOLVE)
#undef BWTHUMB_LIB3MF_RESOLVE
    l.loaded = ok;
    return l;
  }();
  return lib;
}

// ---- The child: lib3mf reads, walks, writes. -------------------------------------------------

class Walker {
 public:
  Walker(const Lib3mf& lib, uint8_t* base, size_t instance_capacity, size_t triangle_capacity,
         const Limits& limits)
      : lib_(lib),
        header_(reinterpret_cast<Header*>(base)),
        instances_(reinterpret_cast<InstanceRecord*>(base + sizeof(Header))),
        triangles_(reinterpret_cast<TriangleRecord*>(base + sizeof(Header) + instance_capacity * sizeof(InstanceRecord))),
        instance_capacity_(instance_capacity),
        triangle_capacity_(triangle_capacity),
        limits_(limits) {}

  int32_t run(ByteView bytes) {
    using namespace NMR;
    PLib3MFModel* model = nullptr;
    if (lib_.createmodel(&model) != LIB3MF_OK) return kLibraryFailed;
    PLib3MFModelReader* reader = nullptr;
    if (lib_.model_queryreader(model, "3mf", &reader) != LIB3MF_OK) return kLibraryFailed;
    const LIB3MFRESULT read = lib_.reader_readfrombuffer(reader, const_cast<BYTE*>(bytes.data()), bytes.size());
    if (read != LIB3MF_OK) {
      DWORD code = static_cast<DWORD>(read);
      LPCSTR message = nullptr;
      lib_.getlasterror(reader, &code, &message);
      header_->library_error = code;
      return kReadFailed;
    }
    PLib3MFModelBuildItemIterator* items = nullptr;
    if (lib_.model_getbuilditems(model, &items) != LIB3MF_OK) return kLibraryFailed;
    BOOL next = false;
    uint32_t item_index = 0;
    while (lib_.builditemiterator_movenext(items, &next) == LIB3MF_OK && next) {
      PLib3MFModelBuildItem* item = nullptr;
      if (lib_.builditemiterator_getcurrent(items, &item) != LIB3MF_OK) return kLibraryFailed;
      ++header_->build_items;
      PLib3MFModelObjectResource* object = nullptr;
      if (lib_.builditem_getobjectresource(item, &object) != LIB3MF_OK) return kReadFailed;
      Mat4 world;
      BOOL has = false;
      if (lib_.builditem_hasobjecttransform(item, &has) == LIB3MF_OK && has) {
        MODELTRANSFORM t;
        if (lib_.builditem_getobjecttransform(item, &t) != LIB3MF_OK) return kReadFailed;
        world = toMat4(t);
      }
      if (int32_t e = visit(object, world, item_index, 0); e != kOk) return e;
      ++item_index;
    }
    return kOk;
  }

 private:
  // lib3mf 1.x: m_fFields[row][col] of the column-vector matrix; column 3 is the translation
  // (the XML's m30 m31 m32).
  static Mat4 toMat4(const NMR::MODELTRANSFORM& t) {
    Mat4 m;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) m(r, c) = t.m_fFields[r][c];
    return m;
  }

  int32_t visit(NMR::PLib3MFModelObjectResource* object, const Mat4& world, uint32_t item, int depth) {
    using namespace NMR;
    if (depth > 32) return kTooDeep;
    BOOL is_mesh = false, is_components = false;
    if (lib_.object_ismeshobject(object, &is_mesh) != LIB3MF_OK) return kLibraryFailed;
    if (is_mesh) return emitMesh(object, world, item);
    if (lib_.object_iscomponentsobject(object, &is_components) != LIB3MF_OK || !is_components) return kOk;
    DWORD count = 0;
    if (lib_.componentsobject_getcomponentcount(object, &count) != LIB3MF_OK) return kReadFailed;
    for (DWORD i = 0; i < count; ++i) {
      PLib3MFModelComponent* component = nullptr;
      if (lib_.componentsobject_getcomponent(object, i, &component) != LIB3MF_OK) return kReadFailed;
      PLib3MFModelObjectResource* child = nullptr;
      if (lib_.component_getobjectresource(component, &child) != LIB3MF_OK) return kReadFailed;
      Mat4 local;
      BOOL has = false;
      if (lib_.component_hastransform(component, &has) == LIB3MF_OK && has) {
        MODELTRANSFORM t;
        if (lib_.component_gettransform(component, &t) != LIB3MF_OK) return kReadFailed;
        local = toMat4(t);
      }
      if (int32_t e = visit(child, world * local, item, depth + 1); e != kOk) return e;
    }
    return kOk;
  }

  int32_t emitMesh(NMR::PLib3MFModelMeshObject* mesh, const Mat4& world, uint32_t item) {
    using namespace NMR;
    if (header_->instances >= instance_capacity_ || header_->instances >= limits_.max_nodes) return kTooManyNodes;
    DWORD nv = 0, nt = 0;
    if (lib_.meshobject_getvertexcount(mesh, &nv) != LIB3MF_OK ||
        lib_.meshobject_gettrianglecount(mesh, &nt) != LIB3MF_OK)
      return kReadFailed;
    if (nt > triangle_capacity_ - header_->triangles) return kTooManyTriangles;
    InstanceRecord& rec = instances_[header_->instances];
    DWORD id = 0;
    lib_.resource_getresourceid(mesh, &id);
    rec.object_id = id;
    rec.build_item = item;
    rec.first_triangle = header_->triangles;
    rec.triangles = nt;
    rec.vertices = nv;
    std::memcpy(rec.world, world.m.data(), sizeof(rec.world));
    ULONG needed = 0;
    std::memset(rec.name, 0, sizeof(rec.name));
    lib_.object_getnameutf8(mesh, rec.name, sizeof(rec.name), &needed);
    rec.name[sizeof(rec.name) - 1] = 0;
    if (nt > 0) {
      std::vector<MODELMESHVERTEX> vertices(nv);
      std::vector<MODELMESHTRIANGLE> indices(nt);
      DWORD got = 0;
      if (nv > 0 && lib_.meshobject_getvertices(mesh, vertices.data(), nv, &got) != LIB3MF_OK) return kReadFailed;
      if (lib_.meshobject_gettriangleindices(mesh, indices.data(), nt, &got) != LIB3MF_OK) return kReadFailed;
      TriangleRecord* out = triangles_ + header_->triangles;
      for (DWORD t = 0; t < nt; ++t) {
        for (int k = 0; k < 3; ++k) {
          const DWORD v = indices[t].m_nIndices[k];
          if (v >= nv) return kBadIndex;
          std::memcpy(out[t].p + 3 * k, vertices[v].m_fPosition, 12);
          out[t].v[k] = v;
        }
      }
    }
    header_->triangles += nt;
    if (seen_objects_.insert(id).second) header_->triangles_in_objects += nt;  // once per object
    ++header_->instances;
    return kOk;
  }

  const Lib3mf& lib_;
  Header* header_;
  InstanceRecord* instances_;
  TriangleRecord* triangles_;
  size_t instance_capacity_, triangle_capacity_;
  Limits limits_;
  std::set<uint32_t> seen_objects_;
};

}  // namespace

Result<MeshSoup> load3mf(ByteView bytes, const LoadOptions& options, const Limits& limits) {
  SoupBuilder soup(kF, limits, options.deadline);
  const Lib3mf& lib = lib3mf();
  if (!lib.loaded)
    return makeError(ErrorCode::kUnsupportedModel, "3mf: 3MF input is not available on this installation",
                     "cannot load " BWTHUMB_LIB3MF_SONAME ": " + lib.error);
  uint64_t entries = 0;
  const auto declared = declaredUncompressed(bytes, &entries);
  if (!declared) return malformed(kF, "not a ZIP package (no central directory)");
  if (*declared > limits.max_decoded_bytes)
    return makeError(ErrorCode::kDecodedTooLarge, "3mf: the package's parts are larger than allowed uncompressed (" +
                                                      std::to_string(limits.max_decoded_bytes) + " bytes)");
  // The shared region: header, one record per allowed instance, one per allowed triangle; only
  // the pages the child writes cost memory.
  const size_t instance_capacity = static_cast<size_t>(std::min<uint64_t>(limits.max_nodes, 1u << 24));
  const size_t triangle_capacity = static_cast<size_t>(std::min<uint64_t>(limits.max_triangles, 1u << 28));
  SharedBytes shared(sizeof(Header) + instance_capacity * sizeof(InstanceRecord) +
                     triangle_capacity * sizeof(TriangleRecord));
  if (shared.data() == nullptr) return makeError(ErrorCode::kDecodedTooLarge, "3mf: no memory for the decoded model");
  auto* header = new (shared.data()) Header();
  Walker walker(lib, shared.data(), instance_capacity, triangle_capacity, limits);
  auto child = [&]() -> int {
    int32_t e = kOutOfMemory;
    try {
      e = walker.run(bytes);
    } catch (const std::bad_alloc&) {
    }
    header->error = e;
    header->done = 1;
    return 0;
  };
  IsolationLimits isolation;
  // ~10x what lib3mf needs (D-format-7): 50 ms + 100 ns per compressed and per uncompressed byte.
  isolation.cpu_budget = std::chrono::milliseconds(50) + std::chrono::nanoseconds(100) * (bytes.size() + *declared);
  isolation.extra_data_bytes = (64ull << 20) + 24 * *declared + 4 * bytes.size();
  const IsolatedResult run = runIsolated(child, isolation, options.deadline);
  switch (run.outcome) {
    case IsolatedOutcome::kFinished: break;
    case IsolatedOutcome::kOverBudget:
      return malformed(kF, "the package costs more to read than its size allows (" +
                               std::to_string(isolation.cpu_budget.count() / 1000000) + " ms CPU budget)");
    case IsolatedOutcome::kDeadline:
      return makeError(ErrorCode::kDeadlineExceeded, "the thumbnail was not finished within the deadline",
                       "deadline passed while reading 3MF");
    case IsolatedOutcome::kCrashed: return malformed(kF, "corrupt package (the reader failed)");
    case IsolatedOutcome::kNotStarted:
      return makeError(ErrorCode::kInternal, "model could not be read", "fork for the 3MF reader failed");
  }
  if (run.exit_code != 0 || header->done != 1) return malformed(kF, "corrupt package");
  switch (header->error) {
    case kOk: break;
    case kReadFailed:
      return makeError(ErrorCode::kMalformedModel, "3mf: not a valid 3MF package",
                       "lib3mf error 0x" + hex(header->library_error));
    case kTooManyTriangles:
      return makeError(ErrorCode::kTooManyTriangles,
                       "the model has more triangles than allowed (" + std::to_string(limits.max_triangles) + ")");
    case kTooManyNodes:
      return makeError(ErrorCode::kTooManyNodes,
                       "too many mesh instances (more than " + std::to_string(limits.max_nodes) + ")");
    case kTooDeep: return malformed(kF, "components are nested more than 32 deep");
    case kBadIndex: return malformed(kF, "a triangle refers to a vertex that does not exist");
    case kOutOfMemory: return malformed(kF, "the package needs more memory to read than its size allows");
    default: return makeError(ErrorCode::kInternal, "model could not be read", "lib3mf call failed");
  }
  // The child's memory is not trusted blindly.
  if (header->instances > instance_capacity || header->triangles > triangle_capacity)
    return malformed(kF, "corrupt package");
  const auto* records = reinterpret_cast<const InstanceRecord*>(shared.data() + sizeof(Header));
  const auto* tris =
      reinterpret_cast<const TriangleRecord*>(shared.data() + sizeof(Header) + instance_capacity * sizeof(InstanceRecord));
  if (auto st = soup.expect(header->triangles); !st) return std::move(st).error();
  uint64_t next = 0;
  for (uint64_t i = 0; i < header->instances; ++i) {
    const InstanceRecord& r = records[i];
    if (r.first_triangle != next || r.triangles > header->triangles - next) return malformed(kF, "corrupt package");
    next += r.triangles;
    MeshInstance inst;
    inst.node = static_cast<int32_t>(r.build_item);
    inst.mesh = static_cast<int32_t>(std::min<uint32_t>(r.object_id, INT32_MAX));
    char name[sizeof(r.name) + 1] = {};
    std::memcpy(name, r.name, sizeof(r.name));
    inst.mesh_name = name;
    inst.node_name = "build item " + std::to_string(r.build_item);
    std::memcpy(inst.world.m.data(), r.world, sizeof(r.world));
    for (double d : inst.world.m)
      if (!std::isfinite(d)) return makeError(ErrorCode::kInvalidGeometry, "3mf: a build item has a non-finite transform");
    if (auto st = soup.beginInstance(std::move(inst), std::max<uint64_t>(r.vertices, 1)); !st) return std::move(st).error();
    for (uint64_t t = r.first_triangle; t < r.first_triangle + r.triangles; ++t) {
      Vec3 c[3];
      uint64_t ids[3];
      for (int k = 0; k < 3; ++k) {
        c[k] = Vec3(tris[t].p[3 * k], tris[t].p[3 * k + 1], tris[t].p[3 * k + 2]);
        ids[k] = tris[t].v[k];
        if (ids[k] >= r.vertices) return malformed(kF, "corrupt package");
      }
      if (auto st = soup.addTriangle(c, ids); !st) return std::move(st).error();
      if (auto st = soup.tick(); !st) return std::move(st).error();
    }
  }
  soup.report().nodes_in_file = header->build_items;
  soup.report().triangles_in_meshes = header->triangles_in_objects;
  return soup.finish();
}

}  // namespace bwthumb::engine::formats
