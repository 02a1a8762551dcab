// SPDX-License-Identifier: GPL-3.0-or-later
// Writes fuzz seeds: make_fuzz_seeds OUT_DIR [CORPUS_DIR]
//   OUT_DIR/gltf/    synthetic scenes in every encoding (framed with their resources, fuzz_input.h)
//                    plus every corpus .glb/.gltf up to 1 MiB with the buffers it names
//   OUT_DIR/params/  query strings
//   OUT_DIR/upload/  whole HTTP requests: raw GLB bodies and multipart bodies with resources
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "bwthumb/gltf_loader.h"
#include "fuzz_input.h"
#include "scenes.h"
#include "synthetic_gltf.h"

namespace fs = std::filesystem;
using namespace bwthumb;

namespace {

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

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: make_fuzz_seeds OUT_DIR [CORPUS_DIR]\n";
    return 2;
  }
  const fs::path out = argv[1];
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
  // Corpus models (skipping big ones: the fuzzer's time is better spent on mutations).
  if (argc > 2 && fs::is_directory(argv[2])) {
    for (const auto& e : fs::recursive_directory_iterator(argv[2])) {
      if (!e.is_regular_file()) continue;
      const auto ext = e.path().extension().string();
      if (ext != ".glb" && ext != ".gltf") continue;
      if (e.file_size() > (1u << 20)) continue;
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
      if (total > (1u << 20)) continue;
      std::string name = fs::relative(e.path(), argv[2]).string();
      for (auto& c : name)
        if (c == '/' || c == ' ') c = '_';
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
  std::cout << "make_fuzz_seeds: " << n << " glTF seeds, " << q << " parameter seeds in " << out << "\n";
  return 0;
}
