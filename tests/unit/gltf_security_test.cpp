// SPDX-License-Identifier: GPL-3.0-or-later
// Hostile input: URIs that must never reach the filesystem, lying lengths, overflowing ranges,
// broken references, cycles, bad numbers, limits, and seeded random corruption.
#include <gtest/gtest.h>
#include <sys/inotify.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>

#include "bwthumb/core/gltf_loader.h"
#include "scenes.h"
#include "synthetic_gltf.h"
#include "test_paths.h"

namespace bwthumb::engine {
namespace {

using nlohmann::json;

// One triangle: positions (3 x float3, 36 bytes) then u16 indices (6 bytes) in buffer 0.
struct HandMade {
  json doc;
  std::vector<uint8_t> bin;
  std::map<std::string, std::vector<uint8_t>> files;
  std::vector<uint8_t> text;

  ModelInput input() {
    const std::string s = doc.dump();
    text.assign(s.begin(), s.end());
    ModelInput in{ByteView(text.data(), text.size()), {}};
    for (const auto& [uri, bytes] : files) in.resources[uri] = ByteView(bytes.data(), bytes.size());
    return in;
  }
};

HandMade triangle(const std::vector<float>& positions = {0, 0, 0, 1, 0, 0, 0, 1, 0}) {
  HandMade h;
  h.bin.resize(positions.size() * 4);
  std::memcpy(h.bin.data(), positions.data(), h.bin.size());
  const uint16_t idx[4] = {0, 1, 2, 0};
  const size_t at = h.bin.size();
  h.bin.resize(at + 8);
  std::memcpy(h.bin.data() + at, idx, 8);
  h.doc = {
      {"asset", {{"version", "2.0"}}},
      {"buffers", {{{"uri", "tri.bin"}, {"byteLength", h.bin.size()}}}},
      {"bufferViews",
       {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", at}},
        {{"buffer", 0}, {"byteOffset", at}, {"byteLength", 6}}}},
      {"accessors",
       {{{"bufferView", 0},
         {"componentType", 5126},
         {"count", positions.size() / 3},
         {"type", "VEC3"}},
        {{"bufferView", 1}, {"componentType", 5123}, {"count", 3}, {"type", "SCALAR"}}}},
      {"meshes",
       {{{"name", "tri"}, {"primitives", {{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}}}}}},
      {"nodes", {{{"name", "n"}, {"mesh", 0}}}},
      {"scenes", {{{"nodes", {0}}}}},
      {"scene", 0}};
  h.files["tri.bin"] = h.bin;
  return h;
}

Result<MeshSoup> load(HandMade& h, const Limits& limits = {}) {
  return loadGltf(h.input(), {}, limits);
}

void expectError(const Result<MeshSoup>& r, ErrorCode code, const std::string& in_message = {}) {
  ASSERT_FALSE(r.ok()) << "loaded, expected " << errorCodeName(code);
  EXPECT_EQ(errorCodeName(r.error().code), std::string(errorCodeName(code)))
      << r.error().public_message;
  if (!in_message.empty()) {
    EXPECT_NE(r.error().public_message.find(in_message), std::string::npos)
        << r.error().public_message;
  }
}

TEST(GltfSecurity, HandMadeTriangleLoads) {
  HandMade h = triangle();
  auto r = load(h);
  ASSERT_TRUE(r.ok()) << r.error().public_message << r.error().internal_message;
  EXPECT_EQ(r->triangleCount(), 1u);
  EXPECT_EQ(r->instances[0].node_name, "n");
  EXPECT_EQ(r->instances[0].mesh_name, "tri");
}

// Watches a real file for any open/read while the loader runs.
class FileWatch {
 public:
  explicit FileWatch(const std::filesystem::path& p) {
    fd_ = inotify_init1(IN_NONBLOCK);
    if (fd_ >= 0) inotify_add_watch(fd_, p.c_str(), IN_OPEN | IN_ACCESS);
  }
  ~FileWatch() {
    if (fd_ >= 0) close(fd_);
  }
  bool touched() const {
    alignas(inotify_event) char buf[4096];
    return fd_ >= 0 && read(fd_, buf, sizeof buf) > 0;
  }
  bool ok() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

TEST(GltfSecurity, ForbiddenUrisAreRefusedWithoutFileAccess) {
  const auto dir = test::outputDir("gltf_security");
  const auto secret = dir / "secret.bin";
  test::writeFileBytes(secret, triangle().bin);
  const std::string abs = secret.string();
  const std::vector<std::string> uris = {"../../etc/passwd",
                                         "../secret.bin",
                                         "a/../../secret.bin",
                                         "%2e%2e/secret.bin",
                                         "..\\secret.bin",
                                         abs,
                                         "file://" + abs,
                                         "file:secret.bin",
                                         "http://example.com/tri.bin",
                                         "https://example.com/tri.bin",
                                         "C:/secret.bin",
                                         "c:secret.bin",
                                         "\\\\server\\share\\x.bin",
                                         "//server/x.bin",
                                         "%2Fetc%2Fpasswd",
                                         ":"};
  for (const auto& uri : uris) {
    SCOPED_TRACE(uri);
    FileWatch watch(secret);
    ASSERT_TRUE(watch.ok());
    HandMade h = triangle();
    h.doc["buffers"][0]["uri"] = uri;
    h.files[uri] = h.bin;  // even when the caller supplies it
    auto r = load(h);
    expectError(r, ErrorCode::kForbiddenUri, uri.substr(0, 20));
    EXPECT_FALSE(watch.touched()) << "the loader opened a file";
    auto listed = externalBufferUris(h.input().model);
    ASSERT_FALSE(listed.ok());
    EXPECT_EQ(listed.error().code, ErrorCode::kForbiddenUri);
  }
  FileWatch control(secret);  // the watch does see a real read
  (void)test::readFileBytes(secret);
  EXPECT_TRUE(control.touched());
}

TEST(GltfSecurity, ImageUrisAreNeverOpened) {
  const auto dir = test::outputDir("gltf_security");
  const auto secret = dir / "image.png";
  test::writeFileBytes(secret, {1, 2, 3});
  FileWatch watch(secret);
  ASSERT_TRUE(watch.ok());
  HandMade h = triangle();
  h.doc["images"] = {
      {{"uri", secret.string()}}, {{"uri", "../../etc/passwd"}}, {{"uri", "missing.png"}}};
  h.doc["textures"] = {{{"source", 0}}};
  auto r = load(h);
  ASSERT_TRUE(r.ok()) << r.error().public_message;
  EXPECT_FALSE(watch.touched());
}

TEST(GltfSecurity, MissingAndPercentDecodedResources) {
  HandMade h = triangle();
  h.doc["buffers"][0]["uri"] = "not%20here.bin";
  h.files.clear();
  expectError(load(h), ErrorCode::kMissingResource, "not%20here.bin");
  h.files["not here.bin"] = h.bin;  // decoded form accepted
  EXPECT_TRUE(load(h).ok());
  auto uris = externalBufferUris(h.input().model);
  ASSERT_TRUE(uris.ok());
  EXPECT_EQ(*uris, std::vector<std::string>{"not%20here.bin"});
  EXPECT_EQ(percentDecode("Box%20With%20Spaces.bin"), "Box With Spaces.bin");
}

TEST(GltfSecurity, ShortResourceIsMalformed) {
  HandMade h = triangle();
  h.files["tri.bin"].resize(10);
  expectError(load(h), ErrorCode::kMalformedModel);
}

TEST(GltfSecurity, DataUriDeclaringHugeLength) {
  HandMade h = triangle();
  h.doc["buffers"][0] = {
      {"uri", "data:application/octet-stream;base64," + test::base64Encode(h.bin)},
      {"byteLength", 1ull << 50}};
  expectError(load(h), ErrorCode::kMalformedModel, "buffer 0");
  h.doc["buffers"][0]["byteLength"] = h.bin.size();
  EXPECT_TRUE(load(h).ok());
  h.doc["buffers"][0]["uri"] = "data:application/x-unknown;base64,AAAA";
  expectError(load(h), ErrorCode::kMalformedModel);
}

TEST(GltfSecurity, CountTimesStrideOverflow) {
  HandMade h = triangle();
  h.doc["accessors"][0]["count"] = 0x2000000000000001ull;
  h.doc["bufferViews"][0]["byteStride"] = 16;
  expectError(load(h), ErrorCode::kMalformedModel, "accessor 0");
  h.doc["accessors"][0]["count"] = std::numeric_limits<uint64_t>::max() / 4;
  expectError(load(h), ErrorCode::kMalformedModel);
}

TEST(GltfSecurity, RangesOutsideTheirBuffer) {
  {
    HandMade h = triangle();
    h.doc["accessors"][0]["byteOffset"] = 4;  // 4 + 36 > 36
    expectError(load(h), ErrorCode::kMalformedModel, "accessor 0");
  }
  {
    HandMade h = triangle();
    h.doc["bufferViews"][1]["byteOffset"] = 40;  // 40 + 6 > 44
    expectError(load(h), ErrorCode::kMalformedModel, "bufferView 1");
  }
  {
    HandMade h = triangle();
    h.doc["bufferViews"][0]["byteOffset"] = std::numeric_limits<uint64_t>::max() - 8;
    expectError(load(h), ErrorCode::kMalformedModel);
  }
  {
    HandMade h = triangle();
    h.doc["accessors"][1]["bufferView"] = 7;
    expectError(load(h), ErrorCode::kMalformedModel);
  }
  {
    HandMade h = triangle();
    h.doc["meshes"][0]["primitives"][0]["indices"] = 9;
    expectError(load(h), ErrorCode::kMalformedModel);
  }
  {
    HandMade h = triangle();
    h.doc["bufferViews"][0]["buffer"] = 3;
    expectError(load(h), ErrorCode::kMalformedModel);
  }
}

TEST(GltfSecurity, IndexOutOfRangeNamesAccessor) {
  HandMade h = triangle();
  const uint16_t bad[3] = {0, 1, 3};
  std::memcpy(h.files["tri.bin"].data() + 36, bad, 6);
  expectError(load(h), ErrorCode::kMalformedModel, "accessor 1");
}

TEST(GltfSecurity, SparseIndexOutOfRange) {
  HandMade h = triangle();
  // Sparse substitution of vertex 7 (of 3) using the index view as both indices and values.
  h.doc["accessors"][0]["sparse"] = {{"count", 1},
                                     {"indices", {{"bufferView", 1}, {"componentType", 5123}}},
                                     {"values", {{"bufferView", 0}}}};
  const uint16_t seven = 7;
  std::memcpy(h.files["tri.bin"].data() + 36, &seven, 2);
  expectError(load(h), ErrorCode::kMalformedModel);
}

TEST(GltfSecurity, CyclicNodes) {
  {
    HandMade h = triangle();
    h.doc["nodes"] = {{{"children", {1}}}, {{"children", {0}}, {"mesh", 0}}};
    expectError(load(h), ErrorCode::kMalformedModel, "cycle");
  }
  {
    HandMade h = triangle();
    h.doc["nodes"] = {{{"children", {0}}, {"mesh", 0}}};
    expectError(load(h), ErrorCode::kMalformedModel, "cycle");
  }
  {
    HandMade h = triangle();  // a cycle not reachable from the scene is still malformed
    h.doc["nodes"] = {{{"mesh", 0}}, {{"children", {2}}}, {{"children", {1}}}};
    expectError(load(h), ErrorCode::kMalformedModel, "cycle");
  }
}

TEST(GltfSecurity, SharedChildAndRootIsDrawnOnce) {
  HandMade h = triangle();
  h.doc["nodes"] = {{{"children", {1}}, {"translation", {5, 0, 0}}}, {{"mesh", 0}}};
  h.doc["scenes"] = {{{"nodes", {0, 1}}}};
  auto r = load(h);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->triangleCount(), 1u);
  EXPECT_FLOAT_EQ(r->positions[0].x, 5.0f);  // drawn under its parent (D-load-1)
  EXPECT_FALSE(r->report.warnings.empty());
  // A node with two parents is drawn once, too.
  h.doc["nodes"] = {{{"children", {2}}}, {{"children", {2}}}, {{"mesh", 0}}};
  h.doc["scenes"] = {{{"nodes", {0, 1}}}};
  auto r2 = load(h);
  ASSERT_TRUE(r2.ok());
  EXPECT_EQ(r2->triangleCount(), 1u);
}

TEST(GltfSecurity, HugeAndNanCoordinates) {
  {
    HandMade h = triangle({0, 0, 0, 1e38f, 0, 0, 0, 1, 0});
    expectError(load(h), ErrorCode::kInvalidGeometry);
  }
  {
    HandMade h = triangle({0, 0, 0, std::nanf(""), 0, 0, 0, 1, 0});
    expectError(load(h), ErrorCode::kInvalidGeometry);
  }
  {
    HandMade h = triangle({0, 0, 0, std::numeric_limits<float>::infinity(), 0, 0, 0, 1, 0});
    expectError(load(h), ErrorCode::kInvalidGeometry);
  }
  {
    HandMade h = triangle();  // finite positions, transform overflows to infinity
    h.doc["nodes"][0]["scale"] = {1e300, 1e300, 1e300};
    h.doc["nodes"][0]["children"] = {1};
    h.doc["nodes"][0].erase("mesh");
    h.doc["nodes"].push_back({{"scale", {1e300, 1, 1}}, {"mesh", 0}});
    expectError(load(h), ErrorCode::kInvalidGeometry);
  }
}

TEST(GltfSecurity, LimitsGiveTheirCodes) {
  const test::GltfFile table = test::writeGltf(test::table(), {});
  Limits l;
  l.max_triangles = 59;  // table: 60
  expectError(loadGltf(table.input(), {}, l), ErrorCode::kTooManyTriangles);
  l = {};
  l.max_nodes = 4;  // table: 5 nodes
  expectError(loadGltf(table.input(), {}, l), ErrorCode::kTooManyNodes);
  l = {};
  l.max_input_bytes = table.model.size() - 1;
  expectError(loadGltf(table.input(), {}, l), ErrorCode::kInputTooLarge);
  l = {};
  l.max_decoded_bytes = 1000;
  expectError(loadGltf(table.input(), {}, l), ErrorCode::kDecodedTooLarge);
  for (auto enc : {test::GltfEncoding::kDraco, test::GltfEncoding::kMeshopt}) {
    const test::GltfFile f = test::writeGltf(test::wheels(4), {enc});
    l = {};
    l.max_decoded_bytes = 200;
    expectError(loadGltf(f.input(), {}, l), ErrorCode::kDecodedTooLarge);
  }
  // Input bytes count the resources too.
  const test::GltfFile sep = test::writeGltf(test::table(), {test::GltfEncoding::kSeparate});
  l = {};
  l.max_input_bytes = sep.model.size() + 10;
  expectError(loadGltf(sep.input(), {}, l), ErrorCode::kInputTooLarge);
  // GPU instances count as node instances.
  const test::GltfFile inst =
      test::writeGltf(test::wheels(4), {test::GltfEncoding::kGlb, test::GltfIndices::kU32,
                                        test::GltfTopology::kTriangles, false, false, true});
  l = {};
  l.max_nodes = 4;  // axle + 4 wheel instances = 5
  expectError(loadGltf(inst.input(), {}, l), ErrorCode::kTooManyNodes);
}

TEST(GltfSecurity, ZeroAccessorWithHugeCountIsBounded) {
  HandMade h = triangle();
  h.doc["accessors"][0].erase("bufferView");  // zeros, no file bytes
  h.doc["accessors"][0]["count"] = 1ull << 39;
  expectError(load(h), ErrorCode::kDecodedTooLarge);
}

TEST(GltfSecurity, RequiredExtensions) {
  HandMade h = triangle();
  h.doc["extensionsRequired"] = {"KHR_materials_emissive_strength", "KHR_texture_basisu",
                                 "KHR_lights_punctual"};
  auto r = load(h);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->report.warnings.size(), 3u);
  h.doc["extensionsRequired"] = {"KHR_texture_transform", "EXT_mesh_features_x"};
  expectError(load(h), ErrorCode::kUnsupportedModel, "EXT_mesh_features_x");
}

TEST(GltfSecurity, ScenesAndEmptiness) {
  {
    HandMade h = triangle();
    h.doc["scenes"] = {{{"nodes", json::array()}}};
    expectError(load(h), ErrorCode::kEmptyScene);
  }
  {
    HandMade h = triangle();
    h.doc.erase("scenes");
    h.doc.erase("scene");
    auto r = load(h);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r->triangleCount(), 1u);
    EXPECT_FALSE(r->report.warnings.empty());
  }
  {
    HandMade h = triangle();
    h.doc["scene"] = 4;
    expectError(load(h), ErrorCode::kMalformedModel);
    LoadOptions o;
    o.scene = -1;
    h.doc["scene"] = 0;
    auto r = loadGltf(h.input(), o, {});
    expectError(r, ErrorCode::kInvalidParameter);
  }
  {
    HandMade h = triangle();  // points are skipped with a warning -> nothing left
    h.doc["meshes"][0]["primitives"][0]["mode"] = 0;
    expectError(load(h), ErrorCode::kEmptyScene);
  }
}

TEST(GltfSecurity, MorphTargetsAtDefaultWeights) {
  HandMade h = triangle();
  // Target displacement: reuse the positions view (each vertex moves by its own position).
  h.doc["meshes"][0]["primitives"][0]["targets"] = {{{"POSITION", 0}}};
  h.doc["meshes"][0]["weights"] = {0.5};
  auto r = load(h);
  ASSERT_TRUE(r.ok());
  EXPECT_FLOAT_EQ(r->positions[1].x, 1.5f);
  h.doc["nodes"][0]["weights"] = {1.0};  // node weights override mesh weights
  r = load(h);
  ASSERT_TRUE(r.ok());
  EXPECT_FLOAT_EQ(r->positions[1].x, 2.0f);
}

TEST(GltfSecurity, SkinIsIgnored) {
  HandMade h = triangle();
  h.doc["nodes"][0]["skin"] = 0;
  h.doc["nodes"][0]["translation"] = {0, 0, 2};
  h.doc["skins"] = {{{"joints", {0}}}};
  auto r = load(h);
  ASSERT_TRUE(r.ok());
  EXPECT_FLOAT_EQ(r->positions[0].z, 2.0f);
}

TEST(GltfSecurity, DeepJsonNesting) {
  std::string deep(200000, '[');
  std::vector<uint8_t> bytes(deep.begin(), deep.end());
  auto r = loadGltf({ByteView(bytes.data(), bytes.size()), {}}, {}, {});
  expectError(r, ErrorCode::kMalformedModel);
  EXPECT_FALSE(externalBufferUris(ByteView(bytes.data(), bytes.size())).ok());
}

TEST(GltfSecurity, GlbChunkLengthsAreChecked) {
  const test::GltfFile f = test::writeGltf(test::unitCube(), {});
  std::vector<uint8_t> bad = f.model;
  bad[12] = 0xff;  // JSON chunk length beyond the file
  bad[13] = 0xff;
  bad[14] = 0xff;
  expectError(loadGltf({ByteView(bad.data(), bad.size()), {}}, {}, {}), ErrorCode::kMalformedModel);
  bad = f.model;
  bad[8] = 0xff;  // total length beyond the data
  bad[11] = 0x7f;
  expectError(loadGltf({ByteView(bad.data(), bad.size()), {}}, {}, {}), ErrorCode::kMalformedModel);
}

TEST(GltfSecurity, MeshoptFallbackUriNeedNotBeSupplied) {
  test::GltfFile f = test::writeGltf(test::boxOnBox(), {test::GltfEncoding::kMeshopt});
  json doc = json::parse(f.model.begin(), f.model.end());
  doc["buffers"][1]["uri"] = "fallback.bin";  // never supplied, never needed
  const std::string s = doc.dump();
  f.model.assign(s.begin(), s.end());
  auto r = loadGltf(f.input(), {}, {});
  ASSERT_TRUE(r.ok()) << r.error().public_message;
  EXPECT_EQ(r->triangleCount(), 24u);
  auto uris = externalBufferUris(ByteView(f.model.data(), f.model.size()));
  ASSERT_TRUE(uris.ok());
  EXPECT_EQ(*uris, std::vector<std::string>{"scene.bin"});
}

// KHR_mesh_quantization: positions as (u)int8/(u)int16, normalized or not, padded to 4-byte
// strides.
TEST(GltfFeatures, QuantizedIntegerPositions) {
  struct Case {
    int component;
    bool normalized;
    std::vector<uint8_t> bytes;  // 3 vertices, stride 4 (8 for shorts)
    float x1;                    // expected x of vertex 1
  };
  const int16_t s[12] = {0, 0, 0, 0, 16384, 0, 0, 0, 0, 32767, 0, 0};
  std::vector<uint8_t> shorts(reinterpret_cast<const uint8_t*>(s),
                              reinterpret_cast<const uint8_t*>(s) + 24);
  const std::vector<Case> cases = {
      {5121, false, {0, 0, 0, 0, 200, 0, 0, 0, 0, 1, 0, 0}, 200.0f},
      {5121, true, {0, 0, 0, 0, 255, 0, 0, 0, 0, 255, 0, 0}, 1.0f},
      {5120, true, {0, 0, 0, 0, 0x81, 0, 0, 0, 0, 127, 0, 0}, -1.0f},  // -127 -> -1
      {5120, false, {0, 0, 0, 0, 0xfe, 0, 0, 0, 0, 1, 0, 0}, -2.0f},
      {5122, true, shorts, 16384 / 32767.0f},
      {5122, false, shorts, 16384.0f},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.component);
    HandMade h = triangle();
    std::vector<uint8_t> bin = c.bytes;
    const size_t at = bin.size();
    const uint16_t idx[4] = {0, 1, 2, 0};
    bin.resize(at + 8);
    std::memcpy(bin.data() + at, idx, 8);
    h.files["tri.bin"] = bin;
    h.doc["buffers"][0]["byteLength"] = bin.size();
    const int stride = c.component == 5122 ? 8 : 4;
    h.doc["bufferViews"][0] = {{"buffer", 0}, {"byteLength", at}, {"byteStride", stride}};
    h.doc["bufferViews"][1] = {{"buffer", 0}, {"byteOffset", at}, {"byteLength", 6}};
    h.doc["accessors"][0] = {{"bufferView", 0},
                             {"componentType", c.component},
                             {"normalized", c.normalized},
                             {"count", 3},
                             {"type", "VEC3"}};
    h.doc["extensionsRequired"] = {"KHR_mesh_quantization"};
    h.doc["extensionsUsed"] = {"KHR_mesh_quantization"};
    auto r = load(h);
    ASSERT_TRUE(r.ok()) << r.error().public_message;
    EXPECT_FLOAT_EQ(r->positions[1].x, c.x1);
  }
}

// EXT_mesh_gpu_instancing with a normalized int16 ROTATION and no SCALE.
TEST(GltfFeatures, GpuInstancingWithQuantizedRotation) {
  HandMade h = triangle();
  std::vector<uint8_t>& bin = h.files["tri.bin"];
  const size_t t_at = (bin.size() + 3) / 4 * 4;
  const float t[6] = {0, 0, 0, 10, 0, 0};
  const int16_t q[8] = {0, 0, 0, 32767, 0, 0, 32767, 0};  // identity, 180 degrees about z
  bin.resize(t_at + 24 + 16);
  std::memcpy(bin.data() + t_at, t, 24);
  std::memcpy(bin.data() + t_at + 24, q, 16);
  h.doc["buffers"][0]["byteLength"] = bin.size();
  h.doc["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", t_at}, {"byteLength", 24}});
  h.doc["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", t_at + 24}, {"byteLength", 16}});
  h.doc["accessors"].push_back(
      {{"bufferView", 2}, {"componentType", 5126}, {"count", 2}, {"type", "VEC3"}});
  h.doc["accessors"].push_back({{"bufferView", 3},
                                {"componentType", 5122},
                                {"normalized", true},
                                {"count", 2},
                                {"type", "VEC4"}});
  h.doc["nodes"][0]["extensions"] = {
      {"EXT_mesh_gpu_instancing", {{"attributes", {{"TRANSLATION", 2}, {"ROTATION", 3}}}}}};
  h.doc["extensionsUsed"] = {"EXT_mesh_gpu_instancing"};
  auto r = load(h);
  ASSERT_TRUE(r.ok()) << r.error().public_message;
  ASSERT_EQ(r->triangleCount(), 2u);
  ASSERT_EQ(r->instances.size(), 2u);
  EXPECT_EQ(r->instances[1].gpu_instance, 1);
  EXPECT_EQ(r->report.node_instances, 2u);
  // Vertex 1 (1,0,0) of instance 1: rotated to (-1,0,0), then translated by 10.
  EXPECT_NEAR(r->positions[4].x, 9.0f, 1e-4);
  EXPECT_NEAR(r->positions[4].y, 0.0f, 1e-4);
}

TEST(GltfFeatures, TriangleStripAndFanOrder) {
  // Four vertices of a unit square; strip 0 1 2 3 and fan 0 1 2 3 both give two CCW triangles.
  for (int mode : {5, 6}) {
    HandMade h = triangle({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0});
    std::vector<uint8_t>& bin = h.files["tri.bin"];
    const uint16_t idx[4] = {0, 1, 2, 3};
    const uint16_t fan[4] = {0, 1, 3, 2};
    std::memcpy(bin.data() + 48, mode == 5 ? idx : fan, 8);
    h.doc["bufferViews"][1]["byteLength"] = 8;
    h.doc["accessors"][1]["count"] = 4;
    h.doc["meshes"][0]["primitives"][0]["mode"] = mode;
    auto r = load(h);
    ASSERT_TRUE(r.ok()) << r.error().public_message;
    ASSERT_EQ(r->triangleCount(), 2u);
    for (int t = 0; t < 2; ++t) {
      const Vec3 a = r->positions[t * 3].toDouble(), b = r->positions[t * 3 + 1].toDouble(),
                 c = r->positions[t * 3 + 2].toDouble();
      EXPECT_GT(cross(b - a, c - a).z, 0) << "mode " << mode << " triangle " << t;
    }
  }
}

TEST(GltfSecurity, WarningsAreCappedAndDeduplicated) {
  HandMade h = triangle();
  json prims = json::array();
  for (int i = 0; i < 200; ++i)
    prims.push_back({{"attributes", {{"POSITION", 0}}}, {"mode", i % 2 ? 0 : 1}});
  prims.push_back({{"attributes", {{"POSITION", 0}}}, {"indices", 1}});
  h.doc["meshes"][0]["primitives"] = prims;
  auto r = load(h);
  ASSERT_TRUE(r.ok()) << r.error().public_message;
  EXPECT_EQ(r->triangleCount(), 1u);
  EXPECT_LE(r->report.warnings.size(), 32u);
  EXPECT_GE(r->report.warnings.size(), 2u);
  for (const auto& w : r->report.warnings) EXPECT_EQ(w.find('\n'), std::string::npos);
}

TEST(GltfSecurity, ExternalBufferUrisOfGlb) {
  HandMade h = triangle();
  h.doc["buffers"].push_back({{"uri", "extra%20file.bin"}, {"byteLength", 4}});
  h.doc["buffers"].push_back(
      {{"uri", "data:application/octet-stream;base64,AAAA"}, {"byteLength", 3}});
  const std::string text = h.doc.dump();
  const std::vector<uint8_t> glb = test::packGlb(text, {});
  auto uris = externalBufferUris(ByteView(glb.data(), glb.size()));
  ASSERT_TRUE(uris.ok()) << uris.error().public_message;
  EXPECT_EQ(*uris, (std::vector<std::string>{"tri.bin", "extra%20file.bin"}));
  const std::vector<uint8_t> junk = {'n', 'o', 't', ' ', 'j', 's', 'o', 'n'};
  auto bad = externalBufferUris(ByteView(junk.data(), junk.size()));
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kMalformedModel);
}

TEST(GltfSecurity, MeshoptRangesAreChecked) {
  test::GltfFile f = test::writeGltf(test::unitCube(), {test::GltfEncoding::kMeshopt});
  const json original = json::parse(f.model.begin(), f.model.end());
  auto run = [&](const std::function<void(json&)>& edit) {
    json doc = original;
    edit(doc);
    const std::string s = doc.dump();
    f.model.assign(s.begin(), s.end());
    return loadGltf(f.input(), {}, {});
  };
  auto& ext0 = original["bufferViews"][0]["extensions"]["EXT_meshopt_compression"];
  ASSERT_TRUE(ext0.is_object());
  expectError(run([](json& d) {
                d["bufferViews"][0]["extensions"]["EXT_meshopt_compression"]["byteOffset"] = 1u
                                                                                             << 30;
              }),
              ErrorCode::kMalformedModel, "bufferView 0");
  expectError(run([](json& d) {
                d["bufferViews"][0]["extensions"]["EXT_meshopt_compression"]["count"] = 100000;
              }),
              ErrorCode::kMalformedModel);  // cannot come from so few compressed bytes
  expectError(run([](json& d) {
                d["bufferViews"][0]["extensions"]["EXT_meshopt_compression"]["count"] = 1u << 30;
              }),
              ErrorCode::kDecodedTooLarge);
  expectError(run([](json& d) {
                d["bufferViews"][0]["extensions"]["EXT_meshopt_compression"]["byteStride"] = 6;
              }),
              ErrorCode::kMalformedModel);
  expectError(run([](json& d) {
                d["bufferViews"][1]["extensions"]["EXT_meshopt_compression"]["mode"] = "BOGUS";
              }),
              ErrorCode::kMalformedModel);
  expectError(run([](json& d) {
                d["bufferViews"][0]["extensions"]["EXT_meshopt_compression"]["buffer"] = 1;
              }),
              ErrorCode::kMalformedModel);  // the fallback buffer has no data
  EXPECT_TRUE(run([](json&) {}).ok());
}

// Seeded corruption of every synthetic encoding: each variant loads or fails cleanly.
TEST(GltfSecurity, RandomCorruptionNeverCrashes) {
  std::mt19937 rng(1234);
  const test::GltfEncoding encodings[] = {
      test::GltfEncoding::kGlb,     test::GltfEncoding::kSeparate, test::GltfEncoding::kDraco,
      test::GltfEncoding::kMeshopt, test::GltfEncoding::kSparse,   test::GltfEncoding::kQuantized};
  int ok = 0, failed = 0;
  for (auto enc : encodings) {
    const test::GltfFile base = test::writeGltf(test::wheels(2), {enc});
    for (int round = 0; round < 150; ++round) {
      test::GltfFile f = base;
      auto& target = (f.resources.empty() || rng() % 2) ? f.model : f.resources.begin()->second;
      const int mode = static_cast<int>(rng() % 3);
      if (mode == 0 && !target.empty()) {
        target.resize(rng() % target.size());  // truncate
      } else {
        const int flips = 1 + static_cast<int>(rng() % 8);
        for (int k = 0; k < flips && !target.empty(); ++k)
          target[rng() % target.size()] ^= uint8_t(1u << (rng() % 8));
      }
      Limits l;
      l.max_decoded_bytes = 64ull << 20;
      auto r = loadGltf(f.input(), {}, l);
      (r.ok() ? ok : failed)++;
      if (!r.ok()) {
        EXPECT_EQ(r.error().public_message.find('\n'), std::string::npos);
      }
    }
  }
  EXPECT_GT(failed, 0);
  EXPECT_GT(ok + failed, 0);
}

}  // namespace
}  // namespace bwthumb::engine
