// SPDX-License-Identifier: GPL-3.0-or-later
// Writes fuzz seeds: make_fuzz_seeds OUT_DIR [CORPUS_DIR]
//   OUT_DIR/gltf/    synthetic scenes in every encoding (framed with their resources, fuzz_input.h)
//                    plus every corpus .glb/.gltf up to 1 MiB with the buffers it names
//   OUT_DIR/params/  query strings
//   OUT_DIR/upload/  whole HTTP requests: raw GLB bodies and multipart bodies with resources
//   OUT_DIR/prepass/    model files alone (synthetic .gltf/.glb, corpus files up to 64 KiB)
//   OUT_DIR/accessors/  accessor parameters + buffer (accessor_input.h)
//   OUT_DIR/draco/      declared counts + Draco bitstreams of the synthetic and corpus models
//   OUT_DIR/meshopt/    meshopt parameters + compressed bufferViews of the synthetic models
// Seeds are kept small (glTF seeds up to 64 KiB) so that every target runs thousands of inputs/s.
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "accessor_input.h"
#include "bwthumb/core/gltf_loader.h"
#include "fuzz_input.h"
#include "scenes.h"
#include "format_writers.h"
#include "synthetic_gltf.h"

namespace fs = std::filesystem;
using namespace bwthumb;

namespace {

constexpr uint64_t kMaxSeedBytes = 64u << 10;

std::string str(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

void put(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string request(const std::string& query, const std::string& ctype, const std::string& body) {
  return "POST /v1/thumbnails" + query + " HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: " + ctype +
         "\r\nContent-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
}

std::string multipart(const std::string& model, const std::map<std::string, std::string>& resources,
                      const std::string& boundary) {
  std::string b;
  auto part = [&](const std::string& name, const std::string& bytes) {
    b += "--" + boundary + "\r\nContent-Disposition: form-data; name=\"" + name + "\"; filename=\"" + name +
         "\"\r\nContent-Type: application/octet-stream\r\n\r\n" + bytes + "\r\n";
  };
  part("model", model);
  for (const auto& [n, v] : resources) part(n, v);
  return b + "--" + boundary + "--\r\n";
}

std::string u32le(uint64_t v) {
  std::string out;
  fuzz::appendU32(&out, static_cast<uint32_t>(v));
  return out;
}

// The bytes of bufferView `view` of a .gltf whose buffers are all in `res` (empty if not).
std::string viewBytes(const nlohmann::json& doc, const std::map<std::string, std::string>& res,
                      const nlohmann::json& view) {
  const auto& buffer = doc["buffers"][view.value("buffer", 0)];
  auto it = res.find(buffer.value("uri", std::string()));
  if (it == res.end()) return {};
  const size_t offset = view.value("byteOffset", size_t{0});
  const size_t length = view.value("byteLength", size_t{0});
  if (offset + length > it->second.size()) return {};
  return it->second.substr(offset, length);
}

// Draco and meshopt seeds from one .gltf + resources (fuzz_draco.cpp, fuzz_meshopt.cpp framing),
// at most kMaxSeedsPerModel of each (VC alone has 100+ Draco primitives).
constexpr int kMaxSeedsPerModel = 6;
int compressedSeeds(const fs::path& out, const std::string& base, const std::string& model,
                    const std::map<std::string, std::string>& res) {
  const auto doc = nlohmann::json::parse(model, nullptr, false);
  if (!doc.is_object()) return 0;
  int n = 0;
  for (const auto& mesh : doc.value("meshes", nlohmann::json::array())) {
    for (const auto& prim : mesh.value("primitives", nlohmann::json::array())) {
      if (n >= kMaxSeedsPerModel || !prim.contains("extensions") ||
          !prim["extensions"].contains("KHR_draco_mesh_compression"))
        continue;
      const auto& e = prim["extensions"]["KHR_draco_mesh_compression"];
      const std::string bytes = viewBytes(doc, res, doc["bufferViews"][e.value("bufferView", 0)]);
      if (bytes.empty() || !prim.contains("indices")) continue;
      const uint64_t points = doc["accessors"][prim["attributes"].value("POSITION", 0)].value("count", 0);
      const uint64_t faces = doc["accessors"][prim.value("indices", 0)].value("count", 0) / 3;
      const auto id = static_cast<char>(e["attributes"].value("POSITION", 0));
      put(out / "draco", base + "-" + std::to_string(n++), u32le(points) + u32le(faces) + id + bytes);
    }
  }
  const char* const modes[] = {"ATTRIBUTES", "TRIANGLES", "INDICES"};
  const char* const filters[] = {"NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL"};
  const int draco = n;
  for (const auto& view : doc.value("bufferViews", nlohmann::json::array())) {
    if (n - draco >= kMaxSeedsPerModel || !view.contains("extensions") ||
        !view["extensions"].contains("EXT_meshopt_compression"))
      continue;
    const auto& e = view["extensions"]["EXT_meshopt_compression"];
    const std::string bytes = viewBytes(doc, res, e);
    if (bytes.empty()) continue;
    std::string head(3, '\0');
    for (int m = 0; m < 3; ++m)
      if (e.value("mode", std::string()) == modes[m]) head[0] = static_cast<char>(m);
    for (int f = 0; f < 4; ++f)
      if (e.value("filter", std::string("NONE")) == filters[f]) head[1] = static_cast<char>(f);
    head[2] = static_cast<char>(e.value("byteStride", 0));
    put(out / "meshopt", base + "-" + std::to_string(n++), head + u32le(e.value("count", 0)) + bytes);
  }
  return n;
}

// Accessor seeds: a cube's 8 float positions and 36 indices in several parameter sets.
void accessorSeeds(const fs::path& out) {
  std::string buffer;
  const float corners[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                               {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  buffer.append(reinterpret_cast<const char*>(corners), sizeof(corners));  // 96 bytes
  const uint16_t faces[36] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                              2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 0, 4, 7, 0, 7, 3};
  buffer.append(reinterpret_cast<const char*>(faces), sizeof(faces));  // 72 bytes at 96
  fuzz::AccessorHeader h;
  h.position_type = 0;
  h.position_shape = 2;
  h.count = 8;
  h.flags = 2 | (4 << 4);
  h.index_type = 2;
  h.index_count = 36;
  h.index_offset = 96;
  put(out / "accessors", "cube-indexed", fuzz::encodeHeader(h) + buffer);
  h.flags = 4 << 4;
  h.count = 8;
  put(out / "accessors", "cube-soup", fuzz::encodeHeader(h) + buffer);
  h.flags = 2 | 4 | (4 << 4);
  h.sparse_count = 2;
  h.sparse_index_type = 2;
  h.sparse_index_offset = 96;
  h.sparse_value_offset = 0;
  put(out / "accessors", "cube-sparse", fuzz::encodeHeader(h) + buffer);
  h.flags = 2 | 4 | 8 | (4 << 4);
  put(out / "accessors", "cube-sparse-noview", fuzz::encodeHeader(h) + buffer);
  h.flags = 2 | (5 << 4) | 0x80;
  h.sparse_count = 0;
  put(out / "accessors", "cube-strip-morph", fuzz::encodeHeader(h) + buffer);
  h.flags = 1 | 2 | (6 << 4);
  h.position_type = 1;
  h.stride = 8;
  h.count = 12;
  put(out / "accessors", "short-normalized-fan", fuzz::encodeHeader(h) + buffer);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: make_fuzz_seeds OUT_DIR [CORPUS_DIR]\n";
    return 2;
  }
  const fs::path out = argv[1];
  accessorSeeds(out);
  int n = 0;
  const std::pair<const char*, test::SceneDesc> scenes[] = {
      {"cube", test::unitCube()}, {"boxonbox", test::boxOnBox()}, {"table", test::table()}, {"wheels", test::wheels(3)}};
  const std::pair<const char*, test::GltfEncoding> encodings[] = {
      {"separate", test::GltfEncoding::kSeparate}, {"embedded", test::GltfEncoding::kEmbedded},
      {"glb", test::GltfEncoding::kGlb},           {"quantized", test::GltfEncoding::kQuantized},
      {"draco", test::GltfEncoding::kDraco},       {"meshopt", test::GltfEncoding::kMeshopt},
      {"sparse", test::GltfEncoding::kSparse},     {"sparsenoview", test::GltfEncoding::kSparseNoView}};
  for (const auto& [sname, scene] : scenes) {
    for (const auto& [ename, enc] : encodings) {
      for (int variant = 0; variant < 3; ++variant) {
        test::GltfWriteOptions o;
        o.encoding = enc;
        if (variant == 1) {
          o.indices = test::GltfIndices::kU16;
          o.topology = test::GltfTopology::kStrips;
          o.matrices = true;
        } else if (variant == 2) {
          o.indices = test::GltfIndices::kNone;
          o.interleaved = enc != test::GltfEncoding::kDraco && enc != test::GltfEncoding::kMeshopt;
          o.gpu_instancing = true;
        }
        const auto file = test::writeGltf(scene, o);
        std::map<std::string, std::string> res;
        for (const auto& [k, v] : file.resources) res[k] = str(v);
        const std::string base = std::string(sname) + "-" + ename + "-" + std::to_string(variant);
        put(out / "gltf", base, res.empty() ? str(file.model) : fuzz::frame(str(file.model), res));
        ++n;
        put(out / "prepass", base, str(file.model));
        compressedSeeds(out, base, str(file.model), res);
        if (variant == 0) {
          const std::string mp = multipart(str(file.model), res, "bwfuzzboundary");
          put(out / "upload", base + "-multipart",
              request("?size=64&format=svg", "multipart/form-data; boundary=bwfuzzboundary", mp));
          if (res.empty())
            put(out / "upload", base + "-raw", request("?size=32,64&format=png,json", "model/gltf-binary", str(file.model)));
        }
      }
    }
  }
  // The other input formats: each synthetic scene's soup in every writer's form (format_writers.h).
  for (const auto& [sname, scene] : scenes) {
    test::GltfWriteOptions o;
    o.encoding = test::GltfEncoding::kGlb;
    const auto file = test::writeGltf(scene, o);
    auto soup = engine::loadGltf({engine::ByteView(file.model.data(), file.model.size()), {}}, {}, {});
    if (!soup) continue;
    const std::pair<const char*, std::vector<uint8_t>> forms[] = {
        {"stl", test::writeStlBinary(*soup)}, {"stl", test::writeStlAscii(*soup)},
        {"obj", test::writeObj(*soup)},       {"ply", test::writePly(*soup, false)},
        {"ply", test::writePly(*soup, true)}, {"ply", test::writePly(*soup, true, true)},
        {"off", test::writeOff(*soup)},       {"3mf", test::write3mf(*soup)},
        {"3mf", test::write3mf(*soup, true)}};
    int k = 0;
    for (const auto& [target, bytes] : forms) {
      const std::string name = std::string(sname) + "-" + std::to_string(k++);
      put(out / target, name, str(bytes));
      put(out / "model", std::string(target) + "-" + name, str(bytes));
    }
  }
  // Corpus models (skipping big ones: the fuzzer's time is better spent on mutations).
  if (argc > 2 && fs::is_directory(argv[2])) {
    for (const auto& e : fs::recursive_directory_iterator(argv[2])) {
      if (!e.is_regular_file()) continue;
      const auto ext = e.path().extension().string();
      if (ext != ".glb" && ext != ".gltf") continue;
      if (e.file_size() > (1u << 20)) continue;  // the Draco/meshopt views of up to 1 MiB files
      const std::string model = slurp(e.path());
      std::map<std::string, std::string> res;
      uint64_t total = model.size();
      auto uris = engine::externalBufferUris(engine::ByteView(reinterpret_cast<const uint8_t*>(model.data()), model.size()));
      if (uris.ok()) {
        for (const auto& uri : *uris) {
          const fs::path p = e.path().parent_path() / engine::percentDecode(uri);
          if (fs::is_regular_file(p)) {
            res[uri] = slurp(p);
            total += res[uri].size();
          }
        }
      }
      std::string name = fs::relative(e.path(), argv[2]).string();
      for (auto& c : name)
        if (c == '/' || c == ' ') c = '_';
      compressedSeeds(out, "corpus-" + name, model, res);
      if (model.size() <= kMaxSeedBytes) put(out / "prepass", "corpus-" + name, model);
      if (total > kMaxSeedBytes) continue;
      put(out / "gltf", "corpus-" + name, res.empty() ? model : fuzz::frame(model, res));
      ++n;
    }
  }
  const char* queries[] = {"size=256",
                           "size=64,128,256&format=png,svg",
                           "width=300&height=200&scale=0.3&min_feature=4",
                           "format=json&azimuth=60&elevation=20&roll=5&projection=orthographic",
                           "up=z&scene=0&background=transparent&invert=true",
                           "fix=0=black&fix=1=white,2=black",
                           "resolution=800&size=32&format=gray",
                           "size=99999999999999999999&scale=nan&azimuth=1e308",
                           "size=&format=&fix==&width=-1"};
  int q = 0;
  for (const char* s : queries) put(out / "params", "q" + std::to_string(q++), s);
  put(out / "upload", "get-health", "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n");
  put(out / "upload", "chunked",
      "POST /v1/thumbnails HTTP/1.1\r\nHost: x\r\nContent-Type: model/gltf-binary\r\nTransfer-Encoding: chunked\r\n\r\n"
      "4\r\nglTF\r\n0\r\n\r\n");
  const char* heads[] = {
      "POST /v1/thumbnails?size=64 HTTP/1.1\r\nHost: x\r\nContent-Type: model/gltf-binary\r\nContent-Length: 4\r\n\r\nglTF",
      "POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\nContent-Length: 3\r\n\r\n",
      "GET / HTTP/1.0\nConnection: close\nContent-Length: 5, 5\n\n",
      ("GET / HTTP/1.1\r\nAccept: image/svg+xml;q=0.1, image/png;q=0.9\r\nAccept-Encoding: gzip;q=0, br\r\n"
       "If-None-Match: W/\"x\", \"y\"\r\nAuthorization: bearer abc\r\n\r\n"),
      "/v1/thumbnails?fix=0=white&size=64,128&x=%41%zz+y"};
  int h = 0;
  for (const char* s : heads) put(out / "head", "h" + std::to_string(h++), s);
  std::cout << "make_fuzz_seeds: " << n << " glTF seeds, " << q << " parameter seeds in " << out << "\n";
  return 0;
}
