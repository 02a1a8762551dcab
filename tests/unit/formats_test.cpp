// SPDX-License-Identifier: GPL-3.0-or-later
// STL, OBJ, PLY, OFF and 3MF through loadModel: sniffing, round trips of synthetic scenes written by
// tests/support/format_writers.h, and hostile inputs (truncation, lying and overflowing counts,
// NaN, huge headers, limits). Every hostile input must fail with the expected code, never crash.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <string>

#include "bwthumb/core/load_model.h"
#include "format_writers.h"

namespace bwthumb::engine {
namespace {

using test::boxRowSoup;

ByteView view(const std::vector<uint8_t>& b) {
  return ByteView(b.data(), b.size());
}
std::vector<uint8_t> text(const std::string& s) {
  return {s.begin(), s.end()};
}
Result<MeshSoup> load(const std::vector<uint8_t>& b, const Limits& limits = {}, ModelFormat hint = ModelFormat::kUnknown) {
  LoadOptions o;
  o.format_hint = hint;
  return loadModel(ModelInput{view(b), {}}, o, limits);
}
void expectCode(const Result<MeshSoup>& r, ErrorCode code, const std::string& what) {
  ASSERT_FALSE(r.ok()) << what << ": loaded";
  EXPECT_EQ(errorCodeName(r.error().code), std::string(errorCodeName(code)))
      << what << ": " << r.error().public_message;
}

struct Written {
  const char* name;
  ModelFormat format;
  std::vector<uint8_t> bytes;
  size_t instances;  // mesh instances the loader makes of boxRowSoup(3)
};

std::vector<Written> allFormats(const MeshSoup& s) {
  return {{"stl-binary", ModelFormat::kStlBinary, test::writeStlBinary(s), 1},
          {"stl-ascii", ModelFormat::kStlAscii, test::writeStlAscii(s), 1},
          {"obj", ModelFormat::kObj, test::writeObj(s), s.instances.size()},
          {"ply-ascii", ModelFormat::kPlyAscii, test::writePly(s, false), 1},
          {"ply-binary", ModelFormat::kPlyBinary, test::writePly(s, true), 1},
          {"ply-binary-be", ModelFormat::kPlyBinary, test::writePly(s, true, true), 1},
          {"off", ModelFormat::kOff, test::writeOff(s), 1},
          {"3mf", ModelFormat::k3mf, test::write3mf(s), s.instances.size()},
          {"3mf-transforms", ModelFormat::k3mf, test::write3mf(s, true), s.instances.size()}};
}

TEST(Formats, EveryWriterRoundTripsTheSameTriangles) {
  const MeshSoup soup = boxRowSoup(3);
  for (const auto& w : allFormats(soup)) {
    EXPECT_EQ(sniffModelFormat(view(w.bytes)), w.format) << w.name;
    auto r = load(w.bytes);
    ASSERT_TRUE(r.ok()) << w.name << ": " << r.error().public_message;
    EXPECT_EQ(r->report.format, w.format) << w.name;
    EXPECT_EQ(r->triangleCount(), soup.triangleCount()) << w.name;
    EXPECT_EQ(r->instances.size(), w.instances) << w.name;
    ASSERT_EQ(r->positions.size(), soup.positions.size()) << w.name;
    for (size_t i = 0; i < soup.positions.size(); ++i) {
      // Writers keep triangle and corner order; the 3MF transforms add and subtract small integers.
      EXPECT_NEAR(r->positions[i].x, soup.positions[i].x, 1e-6) << w.name << " corner " << i;
      EXPECT_EQ(r->positions[i].y, soup.positions[i].y) << w.name << " corner " << i;
      EXPECT_EQ(r->positions[i].z, soup.positions[i].z) << w.name << " corner " << i;
    }
    // Loader vertex ids, where present, only join bit-identical corners.
    if (!r->corner_ids.empty()) {
      ASSERT_EQ(r->corner_ids.size(), r->positions.size()) << w.name;
      for (size_t a = 0; a < r->corner_ids.size(); ++a)
        for (size_t b = a + 1; b < r->corner_ids.size(); ++b)
          if (r->corner_ids[a] == r->corner_ids[b]) {
            EXPECT_EQ(r->positions[a], r->positions[b]) << w.name;
          }
    }
  }
}

TEST(Formats, ZUpConventionFollowsTheFormat) {
  EXPECT_TRUE(zUpByConvention(ModelFormat::kStlBinary));
  EXPECT_TRUE(zUpByConvention(ModelFormat::kStlAscii));
  EXPECT_TRUE(zUpByConvention(ModelFormat::k3mf));
  for (ModelFormat f : {ModelFormat::kGltf, ModelFormat::kGlb, ModelFormat::kObj, ModelFormat::kPlyAscii,
                        ModelFormat::kPlyBinary, ModelFormat::kOff})
    EXPECT_FALSE(zUpByConvention(f)) << modelFormatName(f);
}

TEST(Formats, MediaTypesAndExtensionsAreOnlyHints) {
  EXPECT_EQ(modelFormatFromMediaType("model/stl"), ModelFormat::kStlBinary);
  EXPECT_EQ(modelFormatFromMediaType("application/SLA; charset=x"), ModelFormat::kStlBinary);
  EXPECT_EQ(modelFormatFromMediaType("model/obj"), ModelFormat::kObj);
  EXPECT_EQ(modelFormatFromMediaType("model/3mf"), ModelFormat::k3mf);
  EXPECT_EQ(modelFormatFromMediaType("model/x-ply"), ModelFormat::kPlyBinary);
  EXPECT_EQ(modelFormatFromMediaType("application/octet-stream"), ModelFormat::kUnknown);
  EXPECT_EQ(modelFormatFromFileName("a/b/Part.STL"), ModelFormat::kStlBinary);
  EXPECT_EQ(modelFormatFromFileName("x.off"), ModelFormat::kOff);
  EXPECT_EQ(modelFormatFromFileName("noext"), ModelFormat::kUnknown);
  // Content wins over a wrong hint: an OFF file sent as model/stl is read as OFF.
  const auto off = test::writeOff(boxRowSoup(1));
  EXPECT_EQ(sniffModelFormat(view(off), ModelFormat::kStlBinary), ModelFormat::kOff);
  auto r = load(off, {}, ModelFormat::kStlBinary);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->report.format, ModelFormat::kOff);
}

TEST(Formats, BinaryStlWhoseHeaderSaysSolidIsBinary) {
  auto stl = test::writeStlBinary(boxRowSoup(1));
  std::memcpy(stl.data(), "solid cube", 10);
  EXPECT_EQ(sniffModelFormat(view(stl)), ModelFormat::kStlBinary);
  ASSERT_TRUE(load(stl).ok());
}

TEST(Formats, UnrecognisedBytesAreUnsupported) {
  expectCode(load(text("hello world, this is not a model\n")), ErrorCode::kMalformedModel, "prose");
  std::vector<uint8_t> noise(1000);
  for (size_t i = 0; i < noise.size(); ++i) noise[i] = static_cast<uint8_t>(i * 131 + 7);
  expectCode(load(noise), ErrorCode::kMalformedModel, "noise");
  expectCode(load({}), ErrorCode::kMalformedModel, "empty");
  // With a hint the hinted loader says what is wrong (here: no ZIP central directory).
  auto r = load(noise, {}, ModelFormat::k3mf);
  expectCode(r, ErrorCode::kMalformedModel, "noise as 3mf");
  EXPECT_NE(r.error().public_message.find("3mf"), std::string::npos) << r.error().public_message;
}

TEST(FormatsHostile, StlWhoseTriangleCountLies) {
  auto stl = test::writeStlBinary(boxRowSoup(1));  // 12 triangles
  stl[80] = 0xE8;  // declares 1000
  stl[81] = 0x03;
  // Without a hint the size rule does not hold: not recognised; with the STL hint: says why.
  expectCode(load(stl), ErrorCode::kMalformedModel, "lying count, no hint");
  expectCode(load(stl, {}, ModelFormat::kStlBinary), ErrorCode::kMalformedModel, "lying count, model/stl");
  // 2^32 - 1 triangles declared in a file of one.
  stl.resize(84 + 50);
  std::memset(stl.data() + 80, 0xFF, 4);
  expectCode(load(stl, {}, ModelFormat::kStlBinary), ErrorCode::kMalformedModel, "count 2^32-1");
  // Fewer declared than present: trailing bytes ignored with a warning.
  auto longer = test::writeStlBinary(boxRowSoup(1));
  longer[80] = 11;
  auto r = load(longer, {}, ModelFormat::kStlBinary);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->triangleCount(), 11u);
  EXPECT_FALSE(r->report.warnings.empty());
}

TEST(FormatsHostile, NonFiniteAndHugeCoordinatesAreInvalidGeometry) {
  MeshSoup s = boxRowSoup(1);
  s.positions[4].y = std::numeric_limits<float>::quiet_NaN();
  expectCode(load(test::writeStlBinary(s)), ErrorCode::kInvalidGeometry, "stl NaN");
  expectCode(load(test::writeStlAscii(s)), ErrorCode::kInvalidGeometry, "ascii stl nan");
  expectCode(load(test::writePly(s, true)), ErrorCode::kInvalidGeometry, "ply NaN");
  expectCode(load(test::writeOff(s)), ErrorCode::kInvalidGeometry, "off nan");
  expectCode(load(test::write3mf(s)), ErrorCode::kMalformedModel, "3mf nan (lib3mf refuses it)");
  s.positions[4].y = std::numeric_limits<float>::infinity();
  expectCode(load(test::writeStlBinary(s)), ErrorCode::kInvalidGeometry, "stl inf");
  expectCode(load(text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1e300 0\n3 0 1 2\n")), ErrorCode::kInvalidGeometry, "off 1e300");
  expectCode(load(text("v 0 0 0\nv 1 0 0\nv 0 1e30 0\nf 1 2 3\n")), ErrorCode::kInvalidGeometry, "obj 1e30");
}

TEST(FormatsHostile, PlyHeaderClaimingTwoToTheFortyVertices) {
  auto r = load(text("ply\nformat binary_little_endian 1.0\nelement vertex 1099511627776\nproperty float x\n"
                     "property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                     "end_header\n\x01\x02\x03"));
  expectCode(r, ErrorCode::kMalformedModel, "2^40 vertices");
  // 2^64 - 1 and counts that overflow when multiplied by the record size.
  expectCode(load(text("ply\nformat ascii 1.0\nelement vertex 18446744073709551615\nproperty float x\nproperty float y\n"
                       "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n")),
             ErrorCode::kMalformedModel, "2^64-1 vertices");
  expectCode(load(text("ply\nformat ascii 1.0\nelement vertex 99999999999999999999999\nend_header\n")),
             ErrorCode::kMalformedModel, "count past 2^64");
}

TEST(FormatsHostile, PlyHugeHeaderAndBadLists) {
  std::string huge = "ply\nformat ascii 1.0\n";
  while (huge.size() < (2u << 20)) huge += "comment padding padding padding padding padding padding\n";
  expectCode(load(text(huge)), ErrorCode::kMalformedModel, "2 MiB header");
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
  ASSERT_TRUE(load(text(head + "3 0 1 2\n")).ok());
  expectCode(load(text(head + "3 0 1 3\n")), ErrorCode::kMalformedModel, "index out of range");
  expectCode(load(text(head + "3 0 1 -1\n")), ErrorCode::kMalformedModel, "negative index");
  expectCode(load(text(head + "255 0 1 2\n")), ErrorCode::kMalformedModel, "list count past the end");
  expectCode(load(text(head + "3 0 1\n")), ErrorCode::kMalformedModel, "truncated face");
  expectCode(load(text(head + "3 0 1 2.5\n")), ErrorCode::kMalformedModel, "fractional index");
  // No faces: a point cloud is not drawn.
  expectCode(load(text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                       "property float z\nend_header\n0 0 0\n")),
             ErrorCode::kUnsupportedModel, "point cloud");
}

TEST(FormatsHostile, OffCountsThatOverflowOrLie) {
  expectCode(load(text("OFF\n18446744073709551615 1 0\n0 0 0\n")), ErrorCode::kMalformedModel, "2^64-1 vertices");
  expectCode(load(text("OFF\n3 4611686018427387904 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")), ErrorCode::kMalformedModel,
             "2^62 faces");
  expectCode(load(text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")), ErrorCode::kMalformedModel, "index 7 of 3");
  expectCode(load(text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n18446744073709551615 0 1 2\n")), ErrorCode::kMalformedModel,
             "face vertex count 2^64-1");
  expectCode(load(text("OFF\n3 1 0\n0 0 0\n1 0 0\n")), ErrorCode::kMalformedModel, "truncated vertices");
  expectCode(load(text("OFF BINARY\n3 1 0\n")), ErrorCode::kUnsupportedModel, "binary OFF");
  auto r = load(text("COFF\n# colours\n4 1 0\n0 0 0 1 0 0 1\n1 0 0 1 0 0 1\n1 1 0 1 0 0 1\n0 1 0 1 0 0 1\n4 0 1 2 3 255 0 0\n"));
  ASSERT_TRUE(r.ok()) << r.error().public_message;
  EXPECT_EQ(r->triangleCount(), 2u);  // the quad is fanned
}

TEST(FormatsHostile, ObjIndicesAndLongFaces) {
  expectCode(load(text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")), ErrorCode::kMalformedModel, "index 4 of 3");
  expectCode(load(text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -5\n")), ErrorCode::kMalformedModel, "relative index -5");
  expectCode(load(text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n")), ErrorCode::kMalformedModel, "index 0");
  std::string big = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf";
  for (int i = 0; i < 300; ++i) big += " " + std::to_string(1 + i % 3);
  expectCode(load(text(big + "\n")), ErrorCode::kUnsupportedModel, "300-gon");
  auto r = load(text("mtllib missing.mtl\no a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl red\nf 1 2 3 4\n"
                     "g b\nf -4 -2 -1\n"));
  ASSERT_TRUE(r.ok()) << r.error().public_message;
  EXPECT_EQ(r->triangleCount(), 3u);
  EXPECT_EQ(r->instances.size(), 2u);  // object a, group b
}

TEST(FormatsHostile, LimitsAreCheckedBeforeTheWork) {
  const MeshSoup soup = boxRowSoup(3);  // 36 triangles, 3 instances
  Limits few_tris;
  few_tris.max_triangles = 20;
  Limits few_nodes;
  few_nodes.max_nodes = 2;
  Limits few_bytes;
  few_bytes.max_input_bytes = 100;
  Limits little_memory;
  little_memory.max_decoded_bytes = 1000;
  for (const auto& w : allFormats(soup)) {
    expectCode(load(w.bytes, few_tris), ErrorCode::kTooManyTriangles, std::string(w.name) + " triangles");
    if (w.instances > 1) expectCode(load(w.bytes, few_nodes), ErrorCode::kTooManyNodes, std::string(w.name) + " nodes");
    expectCode(load(w.bytes, few_bytes), ErrorCode::kInputTooLarge, std::string(w.name) + " bytes");
    expectCode(load(w.bytes, little_memory), ErrorCode::kDecodedTooLarge, std::string(w.name) + " decoded");
  }
}

TEST(FormatsHostile, EveryTruncationFailsCleanly) {
  const MeshSoup soup = boxRowSoup(2);
  for (const auto& w : allFormats(soup)) {
    const size_t n = w.bytes.size();
    for (size_t cut : {size_t{0}, size_t{1}, size_t{5}, size_t{40}, size_t{83}, size_t{84}, n / 3, n / 2, n - 20, n - 1}) {
      if (cut >= n) continue;
      std::vector<uint8_t> part(w.bytes.begin(), w.bytes.begin() + static_cast<long>(cut));
      auto r = load(part, {}, w.format);
      if (r.ok()) {
        EXPECT_LE(r->triangleCount(), soup.triangleCount()) << w.name << " cut " << cut;
      }
    }
  }
}

TEST(FormatsHostile, ThreeMfPackages) {
  expectCode(load(text("PK\x03\x04 this is no zip")), ErrorCode::kMalformedModel, "no central directory");
  expectCode(load(test::package3mf("<model><resources>")), ErrorCode::kMalformedModel, "cut XML");
  expectCode(load(test::zipStored({{"hello.txt", "hi"}})), ErrorCode::kMalformedModel, "zip without a model");
  // A triangle naming a vertex that does not exist.
  const std::string ns = "xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\"";
  expectCode(load(test::package3mf("<model unit=\"millimeter\" " + ns +
                                   "><resources><object id=\"1\" type=\"model\"><mesh><vertices><vertex x=\"0\" "
                                   "y=\"0\" z=\"0\"/></vertices><triangles><triangle v1=\"0\" v2=\"1\" v3=\"2\"/>"
                                   "</triangles></mesh></object></resources><build><item objectid=\"1\"/></build></model>")),
             ErrorCode::kMalformedModel, "3mf bad index");
  // Components: one box object placed by a components object three times, and the components
  // object placed twice: 6 instances of one mesh, the transforms composed.
  const MeshSoup box = boxRowSoup(1);
  std::string verts, faces;
  for (int v = 0; v < 8; ++v) {
    const float x = (v == 1 || v == 2 || v == 5 || v == 6) ? 1.f : 0.f;
    const float y = (v == 2 || v == 3 || v == 6 || v == 7) ? 1.f : 0.f;
    const float z = v >= 4 ? 1.f : 0.f;
    verts += "<vertex x=\"" + std::to_string(x) + "\" y=\"" + std::to_string(y) + "\" z=\"" + std::to_string(z) + "\"/>";
  }
  for (size_t t = 0; t < 12; ++t)
    faces += "<triangle v1=\"" + std::to_string(box.corner_ids[t * 3]) + "\" v2=\"" +
             std::to_string(box.corner_ids[t * 3 + 1]) + "\" v3=\"" + std::to_string(box.corner_ids[t * 3 + 2]) + "\"/>";
  const std::string xml = "<model unit=\"millimeter\" " + ns + "><resources><object id=\"1\" type=\"model\"><mesh><vertices>" +
                          verts + "</vertices><triangles>" + faces +
                          "</triangles></mesh></object><object id=\"2\" type=\"model\"><components>"
                          "<component objectid=\"1\"/><component objectid=\"1\" transform=\"1 0 0 0 1 0 0 0 1 2 0 0\"/>"
                          "<component objectid=\"1\" transform=\"1 0 0 0 1 0 0 0 1 4 0 0\"/></components></object>"
                          "</resources><build><item objectid=\"2\"/><item objectid=\"2\" "
                          "transform=\"1 0 0 0 1 0 0 0 1 0 0 10\"/></build></model>";
  auto r = load(test::package3mf(xml));
  ASSERT_TRUE(r.ok()) << r.error().public_message;
  EXPECT_EQ(r->instances.size(), 6u);
  EXPECT_EQ(r->triangleCount(), 72u);
  EXPECT_EQ(r->report.triangles_in_meshes, 12u);  // one object, placed six times
  EXPECT_EQ(r->report.nodes_in_file, 2u);         // build items
  for (const auto& inst : r->instances) EXPECT_EQ(inst.mesh, 1);  // one mesh: congruent without a test
  // Instance 4 = second build item, second component: translated by (2, 0, 10).
  EXPECT_FLOAT_EQ(r->positions[4 * 36 + 0].x, box.positions[0].x + 2);
  EXPECT_FLOAT_EQ(r->positions[4 * 36 + 0].z, box.positions[0].z + 10);
  Limits few_nodes;
  few_nodes.max_nodes = 5;
  expectCode(load(test::package3mf(xml), few_nodes), ErrorCode::kTooManyNodes, "3mf 6 instances, 5 allowed");
  Limits few_tris;
  few_tris.max_triangles = 60;
  expectCode(load(test::package3mf(xml), few_tris), ErrorCode::kTooManyTriangles, "3mf 72 triangles, 60 allowed");
  // The declared uncompressed size is checked before lib3mf inflates anything.
  Limits small;
  small.max_decoded_bytes = 2000;
  expectCode(load(test::package3mf(xml), small), ErrorCode::kDecodedTooLarge, "3mf declared size");
}

TEST(FormatsHostile, SceneOptionOnlyForGltf) {
  LoadOptions o;
  o.scene = 1;
  const auto stl = test::writeStlBinary(boxRowSoup(1));
  auto r = loadModel(ModelInput{view(stl), {}}, o, {});
  expectCode(r, ErrorCode::kInvalidParameter, "scene 1 of an STL");
}

}  // namespace
}  // namespace bwthumb::engine
