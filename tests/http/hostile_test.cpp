// SPDX-License-Identifier: GPL-3.0-or-later
// Hostile-input suite against the real server on loopback: every case is an upload (or a raw
// request) with its expected status and problem code, and the server must still answer /healthz
// (and render a known-good model) afterwards. The table is reproduced in docs/reliability.md.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <set>

#include "scenes.h"
#include "raw_socket.h"
#include "server_process.h"
#include "synthetic_gltf.h"

namespace bwthumb::test {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

std::string toString(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

// One triangle (or `positions.size() / 9` triangles) in an embedded data: URI buffer: float3
// positions, then u16 indices 0..n-1.
json triangleDoc(const std::vector<float>& positions = {0, 0, 0, 1, 0, 0, 0, 1, 0}) {
  const size_t verts = positions.size() / 3;
  std::vector<uint8_t> bin(positions.size() * 4);
  std::memcpy(bin.data(), positions.data(), bin.size());
  const size_t at = bin.size();
  for (size_t i = 0; i < verts; ++i) {
    bin.push_back(static_cast<uint8_t>(i & 0xff));
    bin.push_back(static_cast<uint8_t>(i >> 8));
  }
  while (bin.size() % 4) bin.push_back(0);
  return {{"asset", {{"version", "2.0"}}},
          {"buffers", {{{"uri", "data:application/octet-stream;base64," + base64Encode(bin)}, {"byteLength", bin.size()}}}},
          {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", at}},
                           {{"buffer", 0}, {"byteOffset", at}, {"byteLength", verts * 2}}}},
          {"accessors", {{{"bufferView", 0}, {"componentType", 5126}, {"count", verts}, {"type", "VEC3"}},
                         {{"bufferView", 1}, {"componentType", 5123}, {"count", verts}, {"type", "SCALAR"}}}},
          {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}}}}}},
          {"nodes", {{{"mesh", 0}}}},
          {"scenes", {{{"nodes", {0}}}}},
          {"scene", 0}};
}

// A triangle whose only buffer lives at `uri` (sent as a multipart part of that name too, so the
// only thing that can refuse it is the URI itself).
json triangleAt(const std::string& uri) {
  json d = triangleDoc();
  d["buffers"][0] = {{"uri", uri}, {"byteLength", 48}};
  return d;
}

// A GLB with 3 vertices and `triangles` u8-indexed triangles (0,1,2 repeated): tiny to describe,
// huge to expand.
std::string manyTrianglesGlb(uint64_t triangles) {
  std::vector<uint8_t> bin(36 + 3 * triangles);
  const float p[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::memcpy(bin.data(), p, 36);
  for (uint64_t i = 0; i < 3 * triangles; ++i) bin[36 + i] = static_cast<uint8_t>(i % 3);
  while (bin.size() % 4) bin.push_back(0);
  json d = {{"asset", {{"version", "2.0"}}},
            {"buffers", {{{"byteLength", bin.size()}}}},
            {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 36}},
                             {{"buffer", 0}, {"byteOffset", 36}, {"byteLength", 3 * triangles}}}},
            {"accessors", {{{"bufferView", 0}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"},
                            {"min", {0, 0, 0}}, {"max", {1, 1, 0}}},
                           {{"bufferView", 1}, {"componentType", 5121}, {"count", 3 * triangles}, {"type", "SCALAR"}}}},
            {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}}}}}},
            {"nodes", {{{"mesh", 0}}}},
            {"scenes", {{{"nodes", {0}}}}}};
  return toString(packGlb(d.dump(), bin));
}

// A compressed scene (Draco or meshopt) with its compressed byte range damaged in place.
struct Damaged {
  std::string model, bin;
};
enum class Damage { kTruncate, kFlip };
Damaged damagedCompressed(GltfEncoding enc, Damage how, uint32_t seed) {
  const GltfFile f = writeGltf(table(), {.encoding = enc});
  Damaged out{toString(f.model), toString(f.resources.at("scene.bin"))};
  json d = json::parse(out.model);
  std::mt19937 rng(seed);
  for (auto& view : d["bufferViews"]) {
    json* range = nullptr;  // the compressed stream's {byteOffset, byteLength}
    if (view.contains("extensions") && view["extensions"].contains("EXT_meshopt_compression"))
      range = &view["extensions"]["EXT_meshopt_compression"];
    else if (enc == GltfEncoding::kDraco)
      range = &view;
    if (!range) continue;
    const size_t off = range->value("byteOffset", 0u), len = range->value("byteLength", 0u);
    if (len < 2) continue;
    if (how == Damage::kTruncate) {
      (*range)["byteLength"] = len * (seed % 4 + 1) / 6;  // 1/6 .. 4/6 of the stream
    } else {
      for (int k = 0; k < 1 + static_cast<int>(seed % 8); ++k)
        out.bin[off + rng() % len] ^= static_cast<char>(1u << (rng() % 8));
    }
  }
  out.model = d.dump();
  return out;
}

std::string multipartBody(const std::string& boundary, const std::vector<std::pair<std::string, std::string>>& parts,
                          bool close = true) {
  std::string b;
  for (const auto& [name, bytes] : parts)
    b += "--" + boundary + "\r\nContent-Disposition: form-data; name=\"" + name + "\"; filename=\"" + name +
         "\"\r\nContent-Type: application/octet-stream\r\n\r\n" + bytes + "\r\n";
  if (close) b += "--" + boundary + "--\r\n";
  return b;
}

struct Case {
  std::string name;
  std::string query;          // appended to /v1/thumbnails
  std::string content_type;   // "" = no Content-Type header
  std::function<std::string()> body;
  std::set<int> statuses;     // acceptable statuses (one, except where bytes decide: flips)
  std::string code;           // expected problem code ("" = 200 or any code of the statuses)
};

const char* kMultipart = "multipart/form-data; boundary=HOSTILE";
const char* kGltfJson = "model/gltf+json";
const char* kGlb = "model/gltf-binary";

std::string mp(const std::vector<std::pair<std::string, std::string>>& parts, bool close = true) {
  return multipartBody("HOSTILE", parts, close);
}

std::vector<Case> cases() {
  std::vector<Case> c;
  auto doc = [](std::function<void(json&)> edit) {
    return [edit] {
      json d = triangleDoc();
      edit(d);
      return d.dump();
    };
  };
  // Accessors and buffers that lie.
  c.push_back({"accessor_count_beyond_buffer", "?size=32", kGltfJson,
               doc([](json& d) { d["accessors"][0]["count"] = 1'000'000'000; }), {400}, "malformed_model"});
  c.push_back({"index_count_beyond_buffer", "?size=32", kGltfJson,
               doc([](json& d) { d["accessors"][1]["count"] = 4'000'000'000ull; }), {400, 422}, ""});  // 422: triangle limit first
  c.push_back({"count_times_stride_overflows_u64", "?size=32", kGltfJson, doc([](json& d) {
                 d["bufferViews"][0]["byteStride"] = 252;
                 d["accessors"][0]["count"] = 73'201'365'371'697'102ull;  // x 252 wraps past 2^64
               }), {400}, "malformed_model"});
  c.push_back({"offset_plus_length_overflows", "?size=32", kGltfJson, doc([](json& d) {
                 d["bufferViews"][0]["byteOffset"] = 18'446'744'073'709'551'600ull;
               }), {400}, "malformed_model"});
  c.push_back({"negative_count", "?size=32", kGltfJson, doc([](json& d) { d["accessors"][0]["count"] = -3; }),
               {400}, "malformed_model"});
  c.push_back({"data_uri_declares_huge_length", "?size=32", kGltfJson,
               doc([](json& d) { d["buffers"][0]["byteLength"] = 1'000'000'000'000ull; }), {400}, "malformed_model"});
  c.push_back({"data_uri_not_base64", "?size=32", kGltfJson,
               doc([](json& d) { d["buffers"][0]["uri"] = "data:application/octet-stream;base64,@@@@####"; }), {400},
               "malformed_model"});
  // Numbers.
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  c.push_back({"nan_coordinates", "?size=32", kGltfJson, [=] { return triangleDoc({0, 0, 0, nan, 0, 0, 0, 1, 0}).dump(); },
               {422}, "invalid_geometry"});
  c.push_back({"inf_coordinates", "?size=32", kGltfJson, [=] { return triangleDoc({0, 0, 0, inf, 0, 0, 0, -inf, 0}).dump(); },
               {422}, "invalid_geometry"});
  c.push_back({"coordinates_1e38", "?size=32", kGltfJson,
               [] { return triangleDoc({-1e38f, -1e38f, 0, 1e38f, -1e38f, 0, 0, 1e38f, 1e38f}).dump(); }, {422},
               "invalid_geometry"});  // finite, but extents overflow float: refused as out of range
  c.push_back({"all_vertices_at_one_point", "?size=32", kGltfJson,
               [] { return triangleDoc({1, 2, 3, 1, 2, 3, 1, 2, 3, 1, 2, 3, 1, 2, 3, 1, 2, 3}).dump(); }, {422},
               "invalid_geometry"});
  // JSON has no NaN; 1e400 parses to +inf. Both a node TRS and a matrix.
  c.push_back({"infinite_node_translation", "?size=32", kGltfJson, [] {
                 json d = triangleDoc();
                 d["nodes"][0]["translation"] = {12345.5, 0, 0};
                 std::string s = d.dump();
                 s.replace(s.find("12345.5"), 7, "1e400");
                 return s;
               }, {400, 422}, ""});
  c.push_back({"infinite_node_matrix", "?size=32", kGltfJson, [] {
                 json d = triangleDoc();
                 d["nodes"][0]["matrix"] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 12345.5, 0, 0, 1};
                 std::string s = d.dump();
                 s.replace(s.find("12345.5"), 7, "-1e400");
                 return s;
               }, {400, 422}, ""});
  c.push_back({"null_in_translation", "?size=32", kGltfJson,
               doc([](json& d) { d["nodes"][0]["translation"] = {nullptr, 0, 0}; }), {200, 400}, ""});
  // Sizes.
  c.push_back({"ten_million_triangles_indexed", "?size=32", kGlb, [] { return manyTrianglesGlb(10'000'000); }, {422},
               "too_many_triangles"});
  c.push_back({"ten_million_triangles_by_instancing", "?size=32", kGltfJson, [] {
                 // 5000 triangles in one mesh, 2000 nodes referencing it.
                 std::vector<float> p;
                 for (int i = 0; i < 5000; ++i) {
                   const float x = static_cast<float>(i);
                   p.insert(p.end(), {x, 0, 0, x + 1, 0, 0, x, 1, 0});
                 }
                 json d = triangleDoc(p);
                 d["nodes"] = json::array();
                 d["scenes"][0]["nodes"] = json::array();
                 for (int n = 0; n < 2000; ++n) {
                   d["nodes"].push_back({{"mesh", 0}, {"translation", {0, n, 0}}});
                   d["scenes"][0]["nodes"].push_back(n);
                 }
                 return d.dump();
               }, {422}, "too_many_triangles"});
  // Node graphs.
  c.push_back({"deep_node_chain_50000", "?size=32", kGltfJson, doc([](json& d) {
                 d["nodes"] = json::array();
                 for (int n = 0; n < 50'000; ++n)
                   d["nodes"].push_back(n + 1 < 50'000 ? json{{"children", {n + 1}}} : json{{"mesh", 0}});
               }), {200}, ""});
  c.push_back({"node_cycle", "?size=32", kGltfJson, doc([](json& d) {
                 d["nodes"] = {{{"mesh", 0}, {"children", {1}}}, {{"children", {0}}}};
               }), {400}, "malformed_model"});
  c.push_back({"node_own_child", "?size=32", kGltfJson,
               doc([](json& d) { d["nodes"][0]["children"] = {0}; }), {400}, "malformed_model"});
  c.push_back({"node_reachable_twice_from_scene", "?size=32", kGltfJson, doc([](json& d) {
                 d["nodes"] = {{{"children", {1}}}, {{"mesh", 0}}};
                 d["scenes"][0]["nodes"] = {0, 1};
               }), {200, 400}, ""});
  c.push_back({"node_index_out_of_range", "?size=32", kGltfJson,
               doc([](json& d) { d["scenes"][0]["nodes"] = {7}; }), {400}, "malformed_model"});
  c.push_back({"no_scenes_at_all", "?size=32", kGltfJson, doc([](json& d) {
                 d.erase("scenes");
                 d.erase("scene");
               }), {200, 422}, ""});
  c.push_back({"deeply_nested_json_extras", "?size=32", kGltfJson, [] {
                 std::string s = triangleDoc().dump();
                 const std::string nest = std::string(100'000, '[') + std::string(100'000, ']');
                 return s.substr(0, s.size() - 1) + ",\"extras\":" + nest + "}";
               }, {400}, "malformed_model"});
  // URIs that must never reach a filesystem or network.
  for (const auto& [name, uri] : std::vector<std::pair<std::string, std::string>>{
           {"uri_parent_traversal", "../../etc/passwd"},
           {"uri_percent_encoded_traversal", "%2e%2e/%2e%2e/etc/passwd"},
           {"uri_absolute_path", "/etc/passwd"},
           {"uri_file_scheme", "file:///etc/passwd"},
           {"uri_http_scheme", "http://127.0.0.1:9/scene.bin"},
           {"uri_windows_drive", "C:\\Windows\\win.ini"},
           {"uri_backslash_traversal", "..\\..\\etc\\passwd"}}) {
    c.push_back({name, "?size=32", kMultipart, [u = uri] {
                   return mp({{"model", triangleAt(u).dump()}, {u, std::string(48, '\0')}});
                 }, {400}, "forbidden_uri"});
  }
  // Damaged compressed streams (several seeds each; statuses are whatever the bytes decide, never 5xx).
  for (auto [ename, enc] : {std::pair{"draco", GltfEncoding::kDraco}, std::pair{"meshopt", GltfEncoding::kMeshopt}}) {
    for (uint32_t seed = 1; seed <= 6; ++seed) {
      for (auto [dname, how] : {std::pair{"truncated", Damage::kTruncate}, std::pair{"bitflipped", Damage::kFlip}}) {
        c.push_back({std::string(ename) + "_" + dname + "_" + std::to_string(seed), "?size=32", kMultipart,
                     [enc = enc, how = how, seed] {
                       auto d = damagedCompressed(enc, how, seed);
                       return mp({{"model", d.model}, {"scene.bin", d.bin}});
                     },
                     how == Damage::kTruncate ? std::set<int>{400} : std::set<int>{200, 400, 422}, ""});
      }
    }
  }
  // Bodies and content types.
  c.push_back({"zero_byte_body", "?size=32", kGlb, [] { return std::string(); }, {400}, "empty_body"});
  c.push_back({"wrong_content_type", "?size=32", "text/plain", [] { return std::string("glTF"); }, {415},
               "unsupported_media_type"});
  c.push_back({"missing_content_type", "?size=32", "", [] { return std::string("glTF"); }, {415}, "unsupported_media_type"});
  c.push_back({"glb_garbage", "?size=32", kGlb, [] { return std::string("glTF\x02\0\0\0\xff\xff\xff\xff", 12); }, {400},
               "malformed_model"});
  c.push_back({"json_garbage", "?size=32", kGltfJson, [] { return std::string("{\"asset\":"); }, {400}, "malformed_model"});
  c.push_back({"multipart_truncated", "?size=32", kMultipart, [] {
                 std::string b = mp({{"model", triangleDoc().dump()}}, false);
                 return b.substr(0, b.size() / 2);
               }, {400}, ""});
  c.push_back({"multipart_no_model_part", "?size=32", kMultipart, [] { return mp({{"scene.bin", "x"}}); }, {400},
               "missing_model"});
  c.push_back({"multipart_duplicate_model", "?size=32", kMultipart,
               [] { return mp({{"model", triangleDoc().dump()}, {"model", triangleDoc().dump()}}); }, {400},
               "invalid_multipart"});
  c.push_back({"multipart_missing_boundary", "?size=32", "multipart/form-data", [] { return mp({{"model", "x"}}); },
               {400}, ""});
  c.push_back({"multipart_5000_parts", "?size=32", kMultipart, [] {
                 std::vector<std::pair<std::string, std::string>> parts{{"model", triangleDoc().dump()}};
                 for (int i = 0; i < 5000; ++i) parts.push_back({"p" + std::to_string(i), "x"});
                 return mp(parts);
               }, {413}, "too_many_parts"});
  c.push_back({"query_string_100k", "?size=32&" + std::string(100'000, 'a'), kGltfJson,
               [] { return triangleDoc().dump(); }, {400, 414}, ""});
  c.push_back({"query_many_repeated_sizes", [] {
                 std::string q = "?format=png";
                 for (int i = 0; i < 500; ++i) q += "&size=" + std::to_string(16 + i);
                 return q;
               }(), kGltfJson, [] { return triangleDoc().dump(); }, {400, 422}, ""});
  return c;
}

// Server limits for the suite: small enough that the oversized cases are cheap to send. Read
// timeout 1 s, body timeout 3 s and deadline 20 s, each times `slowdown`: the suite's server uses
// slowdown(), so that under a sanitizer a 30 MB upload is not cut off by the body timeout; the two
// tests whose subject is a timeout run their own server with slowdown 1.
std::vector<std::string> suiteArgs(int slowdown) {
  const auto ms = [&](int base) { return std::to_string(base * slowdown); };
  return {"--workers=2", "--queue=8", "--max_body_bytes=" + std::to_string(48u << 20),
          "--max_input_bytes=" + std::to_string(48u << 20),
          "--read_timeout_ms=" + ms(1000), "--body_timeout_ms=" + ms(3000), "--deadline_ms=" + ms(20000)};
}

std::string goodGlb() { return toString(writeGltf(boxOnBox(), {}).model); }

void expectAlive(const ServerProcess& s, const std::string& after) {
  auto c = s.client(30 * slowdown());
  auto h = c->Get("/healthz");
  ASSERT_TRUE(h) << "no /healthz answer after " << after;
  EXPECT_EQ(h->status, 200) << after;
  auto r = c->Post("/v1/thumbnails?size=32", goodGlb(), kGlb);
  ASSERT_TRUE(r) << "no render after " << after;
  EXPECT_EQ(r->status, 200) << after << ": " << r->body;
}

class Hostile : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { server_ = new ServerProcess(suiteArgs(slowdown())); }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  static ServerProcess* server_;
};
ServerProcess* Hostile::server_ = nullptr;

TEST_F(Hostile, EveryCaseAnswersItsStatusAndServerStaysHealthy) {
  ASSERT_TRUE(server_->ok()) << server_->startLog();
  const auto cs = cases();
  // The table, printed so that docs/reliability.md can be regenerated from a test run.
  std::printf("| case | expected | got | code | ms |\n|---|---|---|---|---|\n");
  for (const auto& k : cs) {
    SCOPED_TRACE(k.name);
    const std::string body = k.body();
    auto c = server_->client(60 * slowdown());
    const auto t0 = Clock::now();
    // An empty content type makes httplib send no Content-Type header.
    httplib::Result r = c->Post("/v1/thumbnails" + k.query, httplib::Headers{}, body, k.content_type);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    ASSERT_TRUE(r) << k.name << ": no response (" << httplib::to_string(r.error()) << ")";
    std::string code;
    if (r->status != 200) {
      auto j = json::parse(r->body, nullptr, false);
      EXPECT_FALSE(j.is_discarded()) << k.name << ": " << r->body;
      if (!j.is_discarded()) code = j.value("code", "");
      EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json") << k.name;
    }
    std::string expected;
    for (int s : k.statuses) expected += (expected.empty() ? "" : "/") + std::to_string(s);
    std::printf("| %s | %s %s | %d | %s | %.0f |\n", k.name.c_str(), expected.c_str(), k.code.c_str(), r->status,
                code.c_str(), ms);
    EXPECT_TRUE(k.statuses.count(r->status)) << k.name << ": status " << r->status << " " << r->body;
    EXPECT_LT(r->status, 500) << k.name << ": " << r->body;
    if (!k.code.empty()) {
      EXPECT_EQ(code, k.code) << k.name << ": " << r->body;
    }
    expectAlive(*server_, k.name);
  }
}

// ---- raw-socket cases: slow and stalled clients ----

// Body bytes trickle in one every 200 ms: each read is within read_timeout_ms, so only the whole-body
// deadline (body_timeout_ms = 3 s) ends it, with 408.
TEST_F(Hostile, TrickledBodyEndsWith408WithinBodyTimeout) {
  ServerProcess s(suiteArgs(1));
  ASSERT_TRUE(s.ok()) << s.startLog();
  const std::string body = triangleDoc().dump();
  int fd = connectLoopback(s.port());
  ASSERT_GE(fd, 0);
  const auto t0 = Clock::now();
  ASSERT_TRUE(sendAll(fd, "POST /v1/thumbnails?size=32 HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: model/gltf+json\r\n"
                          "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n"));
  std::string response;
  for (size_t i = 0; i < body.size(); ++i) {
    if (!sendAll(fd, body.substr(i, 1))) break;  // the server closed: it has answered
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 200) > 0) break;  // the server is answering
    ASSERT_LT(Clock::now() - t0, std::chrono::seconds(20)) << "server still reading a trickled body";
  }
  Clock::time_point answered = Clock::now();
  response = readAll(fd, std::chrono::seconds(10), &answered);
  close(fd);
  const double secs = std::chrono::duration<double>(answered - t0).count();
  std::printf("trickled body: status %d after %.1f s\n", statusOf(response), secs);
  EXPECT_EQ(statusOf(response), 408) << response;
  EXPECT_NE(response.find("body_timeout"), std::string::npos) << response;
  EXPECT_LT(secs, 10.0);
  expectAlive(s, "trickled body");
}

// Headers, then silence: the per-read timeout (1 s) closes the connection.
TEST_F(Hostile, StalledBodyIsDroppedAfterReadTimeout) {
  ServerProcess s(suiteArgs(1));
  ASSERT_TRUE(s.ok()) << s.startLog();
  int fd = connectLoopback(s.port());
  ASSERT_GE(fd, 0);
  const auto t0 = Clock::now();
  ASSERT_TRUE(sendAll(fd, "POST /v1/thumbnails?size=32 HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: model/gltf-binary\r\n"
                          "Content-Length: 1000\r\n\r\nglTF"));
  Clock::time_point answered = Clock::now();
  const std::string response = readAll(fd, std::chrono::seconds(15), &answered);
  close(fd);
  const double secs = std::chrono::duration<double>(answered - t0).count();
  std::printf("stalled body: status %d after %.1f s\n", statusOf(response), secs);
  EXPECT_LT(secs, 10.0) << "connection held " << secs << " s";
  EXPECT_TRUE(statusOf(response) == 0 || statusOf(response) >= 400) << response;
  expectAlive(s, "stalled body");
}

// Request headers trickled one byte per 50 ms while 8 such clients hold connections: the server still
// answers other clients meanwhile (connection threads are not all consumed), and every slow
// connection ends within a bound.
TEST_F(Hostile, TrickledHeadersDoNotStarveOtherClients) {
  ASSERT_TRUE(server_->ok());
  std::vector<std::thread> slow;
  std::atomic<int> finished{0};
  const auto t0 = Clock::now();
  for (int i = 0; i < 8; ++i)
    slow.emplace_back([&] {
      int fd = connectLoopback(server_->port());
      if (fd < 0) return;
      const std::string head = "POST /v1/thumbnails?size=32 HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + std::string(400, 'a');
      for (char ch : head) {
        if (!sendAll(fd, std::string(1, ch))) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        if (Clock::now() - t0 > std::chrono::seconds(8)) break;
      }
      close(fd);
      finished++;
    });
  std::this_thread::sleep_for(std::chrono::seconds(1));
  expectAlive(*server_, "trickled headers (during)");
  for (auto& t : slow) t.join();
  EXPECT_EQ(finished.load(), 8);
  expectAlive(*server_, "trickled headers (after)");
}

// Oversized bodies (over the suite's 48 MiB): by declared Content-Length, answered before a body byte
// is read; and chunked (no declared length), refused once the received bytes pass the limit.
TEST_F(Hostile, OversizedMultipartByDeclaredLength) {
  ASSERT_TRUE(server_->ok());
  int fd = connectLoopback(server_->port());
  ASSERT_GE(fd, 0);
  const std::string head = mp({{"model", triangleDoc().dump()}}, false);
  ASSERT_TRUE(sendAll(fd, std::string("POST /v1/thumbnails?size=32 HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: ") +
                              kMultipart + "\r\nContent-Length: " + std::to_string(49u << 20) + "\r\n\r\n" + head));
  const std::string response = readAll(fd, std::chrono::seconds(10));
  close(fd);
  EXPECT_EQ(statusOf(response), 413) << response.substr(0, 300);
  EXPECT_NE(response.find("input_too_large"), std::string::npos) << response.substr(0, 300);
  expectAlive(*server_, "oversized by declared length");
}

TEST_F(Hostile, OversizedChunkedMultipartIsCutOff) {
  ASSERT_TRUE(server_->ok());
  int fd = connectLoopback(server_->port());
  ASSERT_GE(fd, 0);
  ASSERT_TRUE(sendAll(fd, std::string("POST /v1/thumbnails?size=32 HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: ") +
                              kMultipart + "\r\nTransfer-Encoding: chunked\r\n\r\n"));
  std::string first = mp({{"model", triangleDoc().dump()}}, false) +
                      "--HOSTILE\r\nContent-Disposition: form-data; name=\"scene.bin\"\r\n\r\n";
  auto chunk = [](const std::string& data) {
    char len[32];
    std::snprintf(len, sizeof len, "%zx\r\n", data.size());
    return len + data + "\r\n";
  };
  size_t sent = 0;
  bool answered = false;
  const std::string block(1u << 20, 'x');
  if (sendAll(fd, chunk(first))) {
    for (int i = 0; i < 80 && !answered; ++i) {  // up to 80 MiB, well past the 48 MiB limit
      if (!sendAll(fd, chunk(block))) break;
      sent += block.size();
      pollfd p{fd, POLLIN, 0};
      answered = poll(&p, 1, 0) > 0;
    }
  }
  const std::string response = readAll(fd, std::chrono::seconds(10 * slowdown()));
  close(fd);
  std::printf("chunked oversize: cut off after %zu MiB sent, status %d\n", sent >> 20, statusOf(response));
  EXPECT_EQ(statusOf(response), 413) << response.substr(0, 300);
  EXPECT_LE(sent, size_t{60} << 20);
  expectAlive(*server_, "oversized chunked");
}

// Connections opened and abandoned at every point of a request.
TEST_F(Hostile, AbandonedConnections) {
  ASSERT_TRUE(server_->ok());
  const std::string body = goodGlb();
  const auto loop0 = Clock::now();
  // 60 connections: connect-then-abandon is accepted slowly by httplib 0.11.4 (~150 ms each, see
  // docs/reliability.md), so more only costs CI time.
  const int n = 60;
  for (int i = 0; i < n; ++i) {
    int fd = connectLoopback(server_->port());
    ASSERT_GE(fd, 0);
    std::string req = "POST /v1/thumbnails?size=32 HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: model/gltf-binary\r\n"
                      "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
    (void)sendAll(fd, req.substr(0, static_cast<size_t>(i) * req.size() / n));
    close(fd);
  }
  const auto t0 = Clock::now();
  std::printf("abandoned connections: %d in %.1f s\n", n, std::chrono::duration<double>(t0 - loop0).count());
  expectAlive(*server_, "abandoned connections");
  std::printf("abandoned connections: next request answered after %.1f s\n",
              std::chrono::duration<double>(Clock::now() - t0).count());
}

}  // namespace
}  // namespace bwthumb::test
