// SPDX-License-Identifier: GPL-3.0-or-later
// The fill style through the product (issue #17 item 5): the real server on loopback (style=fill,
// format=glb|png|json, Accept model/gltf-binary, bad parameters, the max_fill_voxels limit) and the
// real CLI (`bwthumb render --style fill`).
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>

#include "gltf_validator.h"
#include "scenes.h"
#include "server_process.h"
#include "synthetic_gltf.h"
#include "test_paths.h"

namespace bwthumb::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string tableGlb() {
  const auto g = writeGltf(table(), {});
  return std::string(g.model.begin(), g.model.end());
}

void expectProblem(const httplib::Result& r, int status, const std::string& code,
                   const std::string& detail_part) {
  ASSERT_TRUE(r) << "no response";
  EXPECT_EQ(r->status, status) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json") << r->body;
  auto j = json::parse(r->body, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << r->body;
  EXPECT_EQ(j.value("code", ""), code) << r->body;
  EXPECT_NE(j.value("detail", "").find(detail_part), std::string::npos) << r->body;
}

// A GLB 2.0 container: magic, version 2, total length, a JSON chunk then a BIN chunk.
void expectGlb(const std::string& body) {
  ASSERT_GE(body.size(), 28u);
  EXPECT_EQ(body.substr(0, 4), "glTF");
  uint32_t version = 0, length = 0;
  std::memcpy(&version, body.data() + 4, 4);
  std::memcpy(&length, body.data() + 8, 4);
  EXPECT_EQ(version, 2u);
  EXPECT_EQ(length, body.size());
  EXPECT_EQ(body.substr(16, 4), "JSON");
}

class FillHttp : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = new ServerProcess({"--workers=1", "--queue=4", "--max_fill_voxels=96",
                                 "--deadline_ms=" + std::to_string(30000 * slowdown())});
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  static ServerProcess* server_;
};
ServerProcess* FillHttp::server_ = nullptr;

TEST_F(FillHttp, GlbIsTheStylizedModelOneNodePerSegment) {
  ASSERT_TRUE(server_->ok()) << server_->startLog();
  auto c = server_->client(60);
  auto r = c->Post("/v1/thumbnails?style=fill&format=glb&voxels=48&pattern=crossed_planes", tableGlb(),
                   "model/gltf-binary");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "model/gltf-binary");
  EXPECT_NE(r->get_header_value("Server-Timing").find("fill_distance_field"), std::string::npos)
      << r->get_header_value("Server-Timing");
  expectGlb(r->body);
  uint32_t json_length = 0;
  std::memcpy(&json_length, r->body.data() + 12, 4);
  const json doc = json::parse(r->body.substr(20, json_length));
  // The table: a top and four congruent legs, five segments, every node named by its pattern.
  ASSERT_EQ(doc["nodes"].size(), 5u) << doc.dump();
  for (const auto& n : doc["nodes"])
    EXPECT_NE(n.value("name", "").find("crossed_planes"), std::string::npos) << n.dump();
  // Same request, same bytes (the seed fixes every random choice).
  auto again = c->Post("/v1/thumbnails?style=fill&format=glb&voxels=48&pattern=crossed_planes&seed=1",
                       tableGlb(), "model/gltf-binary");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->body, r->body);
}

// Issue #17 item 5: the GLB the server returns (format=glb over loopback) passes the Khronos
// glTF-Validator with 0 errors, for a clipping pattern, a growth pattern and printable output.
// Skips, as FillGlb.KhronosValidatorReportsNoErrors does, when node or the npm package
// gltf-validator is missing (tests/fill/validate_glb.js exits 77).
TEST_F(FillHttp, ServedGlbPassesTheKhronosValidator) {
  ASSERT_TRUE(server_->ok()) << server_->startLog();
  if (std::system("node --version > /dev/null 2>&1") != 0) GTEST_SKIP() << "node is not installed";
  const fs::path dir = outputDir("fill-http-validator");
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto c = server_->client(60);
  std::vector<fs::path> files;
  for (const std::string query : {"pattern=crossed_planes", "pattern=splines", "pattern=auto&printable=true"}) {
    auto r = c->Post("/v1/thumbnails?style=fill&format=glb&voxels=48&" + query, tableGlb(), "model/gltf-binary");
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << query << ": " << r->body;
    expectGlb(r->body);
    const fs::path path = dir / (std::to_string(files.size()) + ".glb");
    std::ofstream(path, std::ios::binary).write(r->body.data(), static_cast<std::streamsize>(r->body.size()));
    files.push_back(path);
  }
  const auto [code, output] = bwthumb::test::runGltfValidator(files);
  if (code == 77) GTEST_SKIP() << output;
  EXPECT_EQ(code, 0) << output;
  EXPECT_EQ(std::count(output.begin(), output.end(), '\n'), 3) << output;  // one line per file
  size_t clean = 0;
  for (size_t at = output.find("errors=0 "); at != std::string::npos; at = output.find("errors=0 ", at + 1)) ++clean;
  EXPECT_EQ(clean, 3u) << output;
}

TEST_F(FillHttp, PngIsABwThumbnailOfTheStylizedModel) {
  auto c = server_->client(60);
  auto r = c->Post("/v1/thumbnails?style=fill&format=png&size=128&voxels=48", tableGlb(), "model/gltf-binary");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "image/png");
  EXPECT_NE(r->get_header_value("Server-Timing").find("thumb_render"), std::string::npos);
  std::vector<uint8_t> bytes(r->body.begin(), r->body.end());
  cv::Mat img = cv::imdecode(bytes, cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 128);
  EXPECT_EQ(img.rows, 128);
  const int black = cv::countNonZero(img < 128);
  EXPECT_GT(black, 200) << "the stylized table is drawn";
  EXPECT_LT(black, 128 * 128 / 2);
  // The thumbnail differs from the B&W thumbnail of the input itself.
  auto plain = c->Post("/v1/thumbnails?format=png&size=128", tableGlb(), "model/gltf-binary");
  ASSERT_TRUE(plain);
  ASSERT_EQ(plain->status, 200);
  EXPECT_NE(plain->body, r->body);
}

TEST_F(FillHttp, AcceptGltfBinaryJsonAndMultipart) {
  auto c = server_->client(60);
  httplib::Headers accept{{"Accept", "model/gltf-binary"}};
  auto g = c->Post("/v1/thumbnails?style=fill&voxels=32", accept, tableGlb(), "model/gltf-binary");
  ASSERT_TRUE(g);
  ASSERT_EQ(g->status, 200) << g->body;
  EXPECT_EQ(g->get_header_value("Content-Type"), "model/gltf-binary");
  expectGlb(g->body);
  // Without style=fill a GLB is not offered.
  auto no = c->Post("/v1/thumbnails", accept, tableGlb(), "model/gltf-binary");
  ASSERT_TRUE(no);
  EXPECT_EQ(no->status, 406) << no->body;

  auto j = c->Post("/v1/thumbnails?style=fill&format=json&voxels=32&segment_pattern=0=rings", tableGlb(),
                   "model/gltf-binary");
  ASSERT_TRUE(j);
  ASSERT_EQ(j->status, 200) << j->body;
  const json doc = json::parse(j->body);
  EXPECT_EQ(doc["style"], "fill");
  ASSERT_EQ(doc["segments"].size(), 5u);
  EXPECT_EQ(doc["segments"][0]["pattern"], "rings");
  for (const auto& s : doc["segments"]) {
    EXPECT_EQ(s["ranking"].size(), 8u);
    EXPECT_FALSE(s["ranking"][0]["reason"].get<std::string>().empty());
    EXPECT_EQ(s["evidence"]["axes"].size(), 3u);
    EXPECT_TRUE(s["evidence"].contains("shape"));
  }

  auto m = c->Post("/v1/thumbnails?style=fill&format=glb,png&size=64,128&voxels=32", tableGlb(),
                   "model/gltf-binary");
  ASSERT_TRUE(m);
  ASSERT_EQ(m->status, 200) << m->body;
  const std::string ct = m->get_header_value("Content-Type");
  ASSERT_EQ(ct.rfind("multipart/mixed; boundary=", 0), 0u) << ct;
  for (const char* name : {"model.glb", "thumbnail-64.png", "thumbnail-128.png"})
    EXPECT_NE(m->body.find(name), std::string::npos) << name;
  const std::string boundary = "--" + ct.substr(ct.find('=') + 1);
  size_t parts = 0;
  for (size_t at = m->body.find(boundary); at != std::string::npos; at = m->body.find(boundary, at + 1)) ++parts;
  EXPECT_EQ(parts, 4u) << "one GLB, two thumbnails and the closing delimiter";
}

TEST_F(FillHttp, BadParametersAre400ProblemJson) {
  auto c = server_->client(60);
  const std::string body = tableGlb();
  expectProblem(c->Post("/v1/thumbnails?style=fill&pattern=cubes", body, "model/gltf-binary"), 400,
                "invalid_parameter", "pattern");
  expectProblem(c->Post("/v1/thumbnails?format=glb", body, "model/gltf-binary"), 400, "invalid_parameter",
                "style=fill");
  expectProblem(c->Post("/v1/thumbnails?style=fill&fix=1=black", body, "model/gltf-binary"), 400,
                "invalid_parameter", "does not apply to style fill");
  expectProblem(c->Post("/v1/thumbnails?style=fill&spacing=2", body, "model/gltf-binary"), 400,
                "invalid_parameter", "spacing");
  expectProblem(c->Post("/v1/thumbnails?style=fill&segment_pattern=1", body, "model/gltf-binary"), 400,
                "invalid_parameter", "segment_pattern");
  expectProblem(c->Post("/v1/thumbnails?pattern=rings", body, "model/gltf-binary"), 400, "invalid_parameter",
                "does not apply to style bw");
  // A segment the model does not have: found by the engine, still a 400.
  expectProblem(c->Post("/v1/thumbnails?style=fill&format=glb&voxels=32&segment_pattern=40=rings", body,
                        "model/gltf-binary"),
                400, "invalid_parameter", "segment 40");
  // Over the configured max_fill_voxels (96 here): 422, before any work.
  expectProblem(c->Post("/v1/thumbnails?style=fill&format=glb&voxels=200", body, "model/gltf-binary"), 422,
                "too_many_pixels", "max_fill_voxels");
  auto h = c->Get("/healthz");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
}

TEST_F(FillHttp, OpenApiStatesTheFillLimits) {
  auto r = server_->client()->Get("/v1/openapi.json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  const json doc = json::parse(r->body);
  EXPECT_EQ(doc["info"]["x-bwthumb-limits"]["max_fill_voxels"], 96);
  EXPECT_TRUE(doc["components"]["parameters"].contains("pattern"));
}

// `bwthumb render --style fill`: GLB and PNG files, a bad pattern one line and exit 2.
TEST(FillCli, RenderWritesGlbAndPng) {
  const fs::path dir = outputDir("fill-cli");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto g = writeGltf(table(), {});
  writeFileBytes(dir / "table.glb", g.model);
  auto run = [&](const std::string& args) {
    const std::string cmd = std::string("'") + BWTHUMB_CLI_BIN + "' render '" + (dir / "table.glb").string() +
                            "' " + args + " 2>'" + (dir / "err.txt").string() + "'";
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  ASSERT_EQ(run("--style fill --voxels 32 -f glb -o '" + (dir / "out.glb").string() + "'"), 0);
  const auto glb = readFileBytes(dir / "out.glb");
  expectGlb(std::string(glb.begin(), glb.end()));
  ASSERT_EQ(run("--style fill --voxels 32 --size 64 -o '" + (dir / "out.png").string() + "'"), 0);
  cv::Mat img = cv::imread((dir / "out.png").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 64);
  // A .glb path: the exoskeleton's coarse mesh too (as format=glb on the server); B&W has none.
  ASSERT_EQ(run("--style exoskeleton -o '" + (dir / "exo.glb").string() + "'"), 0);
  const auto exo = readFileBytes(dir / "exo.glb");
  expectGlb(std::string(exo.begin(), exo.end()));
  EXPECT_EQ(run("-o '" + (dir / "bw.glb").string() + "'"), 2);
  EXPECT_FALSE(fs::exists(dir / "bw.glb"));
  EXPECT_EQ(run("--style fill --pattern cubes -o '" + (dir / "bad.glb").string() + "'"), 2);
  std::ifstream err(dir / "err.txt");
  std::string line;
  std::getline(err, line);
  EXPECT_NE(line.find("pattern"), std::string::npos) << line;
}

// `bwthumb batch INDIR OUTDIR --style fill --formats png,glb`: every model of the directory gets a
// PNG per size and one GLB (the stylized model does not depend on the size).
TEST(FillCli, BatchWritesPngsAndAGlbPerModel) {
  const fs::path dir = outputDir("fill-batch");
  fs::remove_all(dir);
  fs::create_directories(dir / "in");
  const auto table_glb = writeGltf(table(), {});
  writeFileBytes(dir / "in" / "table.glb", table_glb.model);
  const auto boxes = writeGltf(boxOnBox(), {});
  writeFileBytes(dir / "in" / "boxes.glb", boxes.model);
  const std::string cmd = std::string("'") + BWTHUMB_CLI_BIN + "' batch '" + (dir / "in").string() + "' '" +
                          (dir / "out").string() +
                          "' --style fill --voxels 32 --sizes 32,64 --formats png,glb 2>'" +
                          (dir / "err.txt").string() + "'";
  const int status = std::system(cmd.c_str());
  std::ifstream err_file(dir / "err.txt");
  const std::string err((std::istreambuf_iterator<char>(err_file)), std::istreambuf_iterator<char>());
  ASSERT_TRUE(WIFEXITED(status)) << err;
  ASSERT_EQ(WEXITSTATUS(status), 0) << err;
  EXPECT_NE(err.find("batch: 2 done, 0 failed"), std::string::npos) << err;
  for (const std::string model : {"table", "boxes"}) {
    for (const int size : {32, 64}) {
      cv::Mat img = cv::imread((dir / "out" / (model + "-" + std::to_string(size) + ".png")).string(),
                               cv::IMREAD_GRAYSCALE);
      ASSERT_FALSE(img.empty()) << model << " " << size << ": " << err;
      EXPECT_EQ(img.cols, size);
      EXPECT_LT(cv::countNonZero(img), img.cols * img.rows) << "no black pixel: " << model;
    }
    int glbs = 0;
    for (const auto& e : fs::directory_iterator(dir / "out"))
      if (e.path().extension() == ".glb" && e.path().filename().string().rfind(model + "-", 0) == 0) {
        ++glbs;
        const auto bytes = readFileBytes(e.path());
        expectGlb(std::string(bytes.begin(), bytes.end()));
      }
    EXPECT_EQ(glbs, 1) << model;
  }
}

}  // namespace
}  // namespace bwthumb::test
