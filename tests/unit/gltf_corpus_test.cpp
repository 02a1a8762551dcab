// SPDX-License-Identifier: GPL-3.0-or-later
// The loader over the shared real-model corpus (skipped when the corpus is absent).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include "bwthumb/core/gltf_loader.h"
#include "test_paths.h"

namespace bwthumb::engine {
namespace {

namespace fs = std::filesystem;

// A model file plus exactly the buffer files externalBufferUris() names, read from beside it.
struct DiskModel {
  std::vector<uint8_t> model;
  std::map<std::string, std::vector<uint8_t>> files;
  ModelInput input() const {
    ModelInput in{ByteView(model.data(), model.size()), {}};
    for (const auto& [uri, bytes] : files) in.resources[uri] = ByteView(bytes.data(), bytes.size());
    return in;
  }
};

DiskModel readModel(const fs::path& path) {
  DiskModel m;
  m.model = test::readFileBytes(path);
  auto uris = externalBufferUris(ByteView(m.model.data(), m.model.size()));
  if (!uris) return m;  // the loader reports the problem itself
  for (const auto& uri : *uris) {
    const fs::path file = path.parent_path() / fs::u8path(percentDecode(uri));
    std::error_code ec;
    if (fs::is_regular_file(file, ec)) m.files[uri] = test::readFileBytes(file);
  }
  return m;
}

struct ManifestEntry {
  std::string path;
  std::string note;
};

std::vector<ManifestEntry> readManifest(const fs::path& corpus) {
  std::ifstream in(corpus / "MANIFEST.tsv");
  std::vector<ManifestEntry> out;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<std::string> cols;
    std::stringstream ss(line);
    std::string col;
    while (std::getline(ss, col, '\t')) cols.push_back(col);
    if (cols.size() >= 7) out.push_back({cols[0], cols[6]});
  }
  return out;
}

bool isModelFile(const std::string& p) {
  return p.ends_with(".gltf") || p.ends_with(".glb");
}

TEST(GltfCorpus, ValidModelsLoadWithManifestTriangleCounts) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  // Draco variants whose decoded triangle count differs from the accessor count in the JSON
  // (the MANIFEST count): path -> triangles actually decoded in the scene. None in this corpus:
  // every Draco file decodes to exactly its accessor counts.
  const std::map<std::string, uint64_t> kDracoDifferences = {};
  // Triangles (in the scene) that Draco variants lost against the uncompressed variant of the same
  // model: the encoder dropped degenerate triangles before writing the accessor counts.
  struct DracoLoss {
    std::string draco, plain;
    uint64_t lost;
  };
  const std::vector<DracoLoss> kDracoLosses = {
      {"valid/2CylinderEngine/glTF-Draco/2CylinderEngine.gltf",
       "valid/2CylinderEngine/glTF/2CylinderEngine.gltf",
       11'160},  // 121,496 -> 110,336 (meshes: 75,730 -> 65,311)
      {"valid/Box/glTF-Draco/Box.gltf", "valid/Box/glTF/Box.gltf", 0},
      {"valid/CesiumMilkTruck/glTF-Draco/CesiumMilkTruck.gltf",
       "valid/CesiumMilkTruck/glTF/CesiumMilkTruck.gltf", 0},
      {"valid/Duck/glTF-Draco/Duck.gltf", "valid/Duck/glTF/Duck.gltf", 0},
      {"valid/RiggedFigure/glTF-Draco/RiggedFigure.gltf",
       "valid/RiggedFigure/glTF-Binary/RiggedFigure.glb", 0},
      {"valid/VC/glTF-Draco/VC.gltf", "valid/VC/glTF-Binary/VC.glb", 0},
  };
  std::map<std::string, uint64_t> loaded;
  const std::string kSceneKey = "as instanced in default scene: ";
  int checked = 0;
  std::printf("%-70s %10s %9s\n", "model", "triangles", "ms");
  for (const auto& e : readManifest(corpus)) {
    if (!e.path.starts_with("valid/") || !isModelFile(e.path)) continue;
    SCOPED_TRACE(e.path);
    const size_t at = e.note.find(kSceneKey);
    ASSERT_NE(at, std::string::npos) << e.note;
    const uint64_t manifest = std::stoull(e.note.substr(at + kSceneKey.size()));
    const DiskModel model = readModel(corpus / fs::u8path(e.path));
    const auto t0 = std::chrono::steady_clock::now();
    auto soup = loadGltf(model.input(), {}, {});
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(soup.ok()) << soup.error().public_message << " | " << soup.error().internal_message;
    std::printf("%-70s %10llu %9.1f\n", e.path.c_str(),
                static_cast<unsigned long long>(soup->report.triangles_in_scene), ms);
    auto diff = kDracoDifferences.find(e.path);
    EXPECT_EQ(soup->report.triangles_in_scene,
              diff == kDracoDifferences.end() ? manifest : diff->second);
    EXPECT_EQ(soup->triangleCount(), soup->report.triangles_in_scene);
    for (const auto& w : soup->report.warnings) std::printf("    warning: %s\n", w.c_str());
    loaded[e.path] = soup->report.triangles_in_scene;
    ++checked;
  }
  EXPECT_GE(checked, 60);
  for (const auto& d : kDracoLosses) {
    SCOPED_TRACE(d.draco);
    ASSERT_TRUE(loaded.count(d.draco) && loaded.count(d.plain));
    EXPECT_EQ(loaded[d.draco] + d.lost, loaded[d.plain]);
  }
}

// Expected outcome of every invalid corpus file: rejected with a code, or loaded with a warning.
// Paths are relative to the corpus; "glTF-Validator/test/" is left out. Any change fails.
struct InvalidOutcome {
  std::string path;
  std::optional<ErrorCode> code;  // nullopt: loads
  std::string warning = {};       // loads: a warning containing this text
};

TEST(GltfCorpus, InvalidFilesHaveRecordedOutcomes) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  using E = ErrorCode;
  const std::optional<ErrorCode> kLoads;
  const std::vector<InvalidOutcome> kTable = {
      {"invalid/bevy/assets/models/ship/craft_speederD.gltf", kLoads, "drawn as a root"},
      {"base/data/accessor/alignment.gltf",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/accessor/byteoffset_no_bufferview.gltf",
       E::kEmptyScene},                                              // the scene has no triangles
      {"base/data/accessor/float_normalized.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/accessor/invalid_sparse_count_and_stride.gltf",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/accessor/matrix_alignment.gltf",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/accessor/small_stride.gltf",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/accessor/unresolved_bufferviews.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/accessor_data/invalid_elements_float.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/accessor_data/out_of_range_elements_float.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/accessor_data/out_of_range_elements_uint16.gltf",
       E::kEmptyScene},                                              // the scene has no triangles
      {"base/data/asset/1_0_version.gltf", E::kEmptyScene},          // the scene has no triangles
      {"base/data/asset/empty_array.gltf", E::kMalformedModel},      // model is not valid glTF 2.0
      {"base/data/asset/invalid_version.gltf", E::kEmptyScene},      // the scene has no triangles
      {"base/data/asset/min_version_invalid.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/buffer/invalid_object.gltf", E::kMalformedModel},  // buffer 0 is not an object
      {"base/data/buffer/invalid_uri_data.glb",
       E::kMalformedModel},  // buffer 0 has an unsupported data URI (only base64 buffers)
      {"base/data/buffer/invalid_uri_data.gltf",
       E::kMalformedModel},  // buffer 0 has an unsupported data URI (only base64 buffers)
      {"base/data/buffer/invalid_uri_data_bytelength.gltf",
       E::kMalformedModel},  // buffer 1 has no valid byteLength
      {"base/data/buffer/invalid_uri_data_mime.gltf",
       E::kMalformedModel},  // buffer 0 has an unsupported data URI (only base64 buffers)
      {"base/data/buffer/invalid_uri_scheme.gltf",
       E::kForbiddenUri},  // forbidden buffer URI ':' (URI scheme is not allowed)
      {"base/data/buffer/no_bin_chunk.glb",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/buffer/not_found.gltf",
       E::kMissingResource},  // missing resource for buffer URI 'not_found.bin'
      {"base/data/buffer/wrong_bytelength.glb",
       E::kMalformedModel},  // GLB BIN chunk is shorter than buffer 0's byteLength
      {"base/data/buffer/zero_bytelength.gltf",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/buffer_view/invalid_length.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/buffer_view/invalid_stride_multiple.gltf",
       E::kMalformedModel},  // model is not valid glTF 2.0
      {"base/data/buffer_view/invalid_stride_too_big.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/buffer_view/invalid_stride_wrong_target.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/buffer_view/unresolved_buffer.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/buffer_view/zero_bytelength.gltf",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/glb/bom.glb", E::kEmptyScene},                    // the scene has no triangles
      {"base/data/glb/chunk_too_big.glb", E::kMalformedModel},      // GLB chunk header is truncated
      {"base/data/glb/empty_file.glb", E::kMalformedModel},         // model is not valid JSON
      {"base/data/glb/empty_json_chunk.glb", E::kMalformedModel},   // model is not valid JSON
      {"base/data/glb/empty_json_object.glb", E::kMalformedModel},  // model is not valid glTF 2.0
      {"base/data/glb/invalid_json_chunk.glb", E::kMalformedModel},  // model is not valid JSON
      {"base/data/glb/invalid_magic.glb", E::kMalformedModel},       // model is not valid JSON
      {"base/data/glb/invalid_version.glb", E::kMalformedModel},     // GLB version 0 is not 2
      {"base/data/glb/json_and_two_buffers.glb",
       E::kMalformedModel},  // GLB has more than one BIN chunk
      {"base/data/glb/length_mismatch.glb",
       E::kMalformedModel},  // GLB length does not match the data
      {"base/data/glb/misplaced_bin_chunk.glb", E::kEmptyScene},  // the scene has no triangles
      {"base/data/glb/no_header.glb", E::kMalformedModel},        // model is not valid JSON
      {"base/data/glb/only_bin_chunk.glb",
       E::kMalformedModel},  // GLB does not start with a JSON chunk
      {"base/data/glb/only_header.glb", E::kMalformedModel},  // GLB has no JSON chunk
      {"base/data/glb/truncated_chunk_data.glb",
       E::kMalformedModel},  // GLB length does not match the data
      {"base/data/glb/two_bin_chunks.glb",
       E::kMalformedModel},  // GLB does not start with a JSON chunk
      {"base/data/glb/two_empty_bin_chunks.glb",
       E::kMalformedModel},  // GLB does not start with a JSON chunk
      {"base/data/glb/two_valid_json_chunks.glb",
       E::kMalformedModel},  // GLB has more than one JSON chunk
      {"base/data/glb/unknown_chunk.glb",
       E::kMalformedModel},  // GLB does not start with a JSON chunk
      {"base/data/glb/zero_length.glb", E::kMalformedModel},   // GLB length does not match the data
      {"base/data/json/bom.gltf", E::kEmptyScene},             // the scene has no triangles
      {"base/data/json/empty_file.gltf", E::kMalformedModel},  // model is not valid JSON
      {"base/data/json/invalid_object.gltf", E::kMalformedModel},  // model JSON is not an object
      {"base/data/json/invalid_syntax.gltf", E::kMalformedModel},  // model is not valid JSON
      {"base/data/mesh/accessor_attribute_uint32.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh/accessor_unaligned.gltf",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/mesh/accessor_unequal_count.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh/accessor_without_bytestride.gltf",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/mesh/empty_object.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh/indices_bytestride.gltf",
       E::kMalformedModel},  // buffer 0 has no data (no uri and no GLB BIN chunk)
      {"base/data/mesh/indices_invalid_format.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh/invalid_attribute.gltf", E::kEmptyScene},       // the scene has no triangles
      {"base/data/mesh/morph_unequal_targets_count.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh/position_accessor_invalid_format.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh/position_accessor_no_bounds.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh/unresolved_indices.gltf",
       E::kMalformedModel},  // mesh 0 primitive 0 refers to a missing indices accessor
      {"base/data/mesh/unresolved_material.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh/unresolved_positions.gltf",
       E::kMalformedModel},  // mesh 0 primitive 0 refers to a missing accessor
      {"base/data/mesh_data/index_buffer_oob.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh_data/index_buffer_primitive_restart.gltf",
       E::kEmptyScene},                                                // the scene has no triangles
      {"base/data/mesh_data/joints_no_weights.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/mesh_data/normals_tangents_non_unit_invalid_sign.gltf",
       E::kEmptyScene},                                                // the scene has no triangles
      {"base/data/node/empty_children_array.gltf", E::kEmptyScene},    // the scene has no triangles
      {"base/data/node/infinite_transform.gltf", E::kMalformedModel},  // model is not valid JSON
      {"base/data/node/matrix_indecomposable.gltf", E::kEmptyScene},   // the scene has no triangles
      {"base/data/node/node_loop.gltf", E::kMalformedModel},  // node 0 is its own ancestor (cycle)
      {"base/data/node/node_loop_scene.gltf",
       E::kMalformedModel},  // node 0 is its own ancestor (cycle)
      {"base/data/node/node_parent_override.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/node/rotation_non_unit.gltf", E::kEmptyScene},     // the scene has no triangles
      {"base/data/node/unresolved_camera.gltf", E::kEmptyScene},     // the scene has no triangles
      {"base/data/node/unresolved_child_node.gltf",
       E::kMalformedModel},  // node 0 has a missing child
      {"base/data/node/unresolved_mesh.gltf",
       E::kMalformedModel},                                      // node 0 refers to a missing mesh
      {"base/data/root/empty_object.gltf", E::kMalformedModel},  // model is not valid glTF 2.0
      {"base/data/root/invalid_collection_type.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"base/data/root/undefined_used_extensions.gltf",
       E::kUnsupportedModel},  // required extension KHR_extension is not supported
      {"base/data/scene/empty_nodes_array.gltf", E::kEmptyScene},  // the scene has no triangles
      {"base/data/scene/non_root_node.gltf", E::kEmptyScene},      // the scene has no triangles
      {"base/data/scene/unresolved_child_node.gltf",
       E::kMalformedModel},  // node 0 has a missing child
      {"base/data/scene/unresolved_default_scene.gltf",
       E::kMalformedModel},  // default scene 0 does not exist
      {"base/data/scene/unresolved_node.gltf",
       E::kMalformedModel},                                      // scene 0 refers to a missing node
      {"base/data/skin/unresolved_joint.gltf", E::kEmptyScene},  // the scene has no triangles
      {"ext/KHR_mesh_quantization/data/primitive/non_required.gltf",
       E::kEmptyScene},  // the scene has no triangles
      {"ext/KHR_mesh_quantization/data/primitive/unexpected_extension.gltf",
       E::kEmptyScene},  // the scene has no triangles
  };
  std::map<std::string, const InvalidOutcome*> expected;
  for (const auto& o : kTable) expected[o.path] = &o;
  size_t seen = 0;
  for (const auto& entry : fs::recursive_directory_iterator(corpus / "invalid")) {
    if (!isModelFile(entry.path().generic_string())) continue;
    std::string rel = fs::relative(entry.path(), corpus).generic_string();
    if (const std::string v = "invalid/glTF-Validator/test/"; rel.starts_with(v))
      rel = rel.substr(v.size());
    SCOPED_TRACE(rel);
    auto it = expected.find(rel);
    ASSERT_NE(it, expected.end()) << "no recorded outcome";
    ++seen;
    const DiskModel model = readModel(entry.path());
    auto soup = loadGltf(model.input(), {}, {});
    const InvalidOutcome& want = *it->second;
    if (!want.code) {
      ASSERT_TRUE(soup.ok()) << soup.error().public_message;
      bool found = false;
      for (const auto& w : soup->report.warnings)
        found = found || w.find(want.warning) != std::string::npos;
      EXPECT_TRUE(found) << "expected a warning containing '" << want.warning << "'";
    } else {
      ASSERT_FALSE(soup.ok()) << "loaded, expected " << errorCodeName(*want.code);
      EXPECT_EQ(errorCodeName(soup.error().code), std::string(errorCodeName(*want.code)))
          << soup.error().public_message;
      EXPECT_FALSE(soup.error().public_message.empty());
      EXPECT_EQ(soup.error().public_message.find('\n'), std::string::npos);
    }
  }
  EXPECT_EQ(seen, kTable.size());
}

TEST(GltfCorpus, BevyShipDrawsEachNodeOnce) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  const DiskModel model = readModel(corpus / "invalid/bevy/assets/models/ship/craft_speederD.gltf");
  auto soup = loadGltf(model.input(), {}, {});
  ASSERT_TRUE(soup.ok()) << soup.error().public_message;
  EXPECT_EQ(soup->report.triangles_in_scene, 322u);  // MANIFEST: triangles=322, drawn once
  EXPECT_EQ(soup->instances.size(), 1u);
}

TEST(GltfCorpus, MultipleScenesSelectsScene) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  const DiskModel model = readModel(corpus / "valid/MultipleScenes/glTF/MultipleScenes.gltf");
  auto s0 = loadGltf(model.input(), {}, {});
  ASSERT_TRUE(s0.ok());
  EXPECT_EQ(s0->report.scenes_in_file, 2u);
  EXPECT_EQ(s0->report.triangles_in_meshes, 3u);
  EXPECT_EQ(s0->report.scene, 1);  // the file's `scene`
  EXPECT_EQ(s0->report.triangles_in_scene, 2u);
  LoadOptions first;
  first.scene = 0;
  auto s1 = loadGltf(model.input(), first, {});
  ASSERT_TRUE(s1.ok());
  EXPECT_EQ(s1->report.scene, 0);
  EXPECT_EQ(s1->report.triangles_in_scene, 1u);
  LoadOptions bad;
  bad.scene = 2;
  auto s2 = loadGltf(model.input(), bad, {});
  ASSERT_FALSE(s2.ok());
  EXPECT_EQ(s2.error().code, ErrorCode::kInvalidParameter);
}

}  // namespace
}  // namespace bwthumb::engine
