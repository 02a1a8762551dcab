// SPDX-License-Identifier: GPL-3.0-or-later
// Real HTTP tests: the bwthumb-server binary on a loopback port, a real HTTP client.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <thread>

#include "bwthumb/api/params.h"
#include "bwthumb/core/gltf_loader.h"
#include "format_writers.h"
#include "scenes.h"
#include "server_process.h"
#include "synthetic_gltf.h"
#include "test_paths.h"

namespace bwthumb::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string toString(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

std::string glb(const SceneDesc& scene) { return toString(writeGltf(scene, {}).model); }
std::string cubeGlb() { return glb(boxOnBox()); }

void expectProblem(const httplib::Result& r, int status, const std::string& code) {
  ASSERT_TRUE(r) << "no response";
  EXPECT_EQ(r->status, status) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json") << r->body;
  auto j = json::parse(r->body, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << r->body;
  EXPECT_EQ(j.value("code", ""), code) << r->body;
  EXPECT_EQ(j.value("status", 0), status);
  EXPECT_FALSE(j.value("detail", "").empty());
  EXPECT_TRUE(j.contains("request_id"));
}

// The status and the start of the body, or the client error, for failure messages.
std::string describe(const httplib::Result& r) {
  if (!r) return "no response: " + httplib::to_string(r.error());
  return std::to_string(r->status) + " " + r->body.substr(0, 200);
}

bool healthy(const ServerProcess& s) {
  auto r = s.client(5)->Get("/healthz");
  return r && r->status == 200;
}

class Http : public ::testing::Test {
 protected:
  // The deadline is scaled for the sanitizer builds: no test of this suite checks it.
  static void SetUpTestSuite() {
    server_ = new ServerProcess({"--workers=2", "--queue=8", "--deadline_ms=" + std::to_string(10000 * slowdown())});
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  static ServerProcess* server_;
};
ServerProcess* Http::server_ = nullptr;

TEST_F(Http, HealthReadyMetrics) {
  ASSERT_TRUE(server_->ok()) << server_->startLog();
  auto c = server_->client();
  auto h = c->Get("/healthz");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
  auto r = c->Get("/readyz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  auto m = c->Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_EQ(m->status, 200);
  for (const char* series : {"bwthumb_requests_total", "bwthumb_request_duration_seconds_bucket", "bwthumb_queue_depth",
                             "bwthumb_inflight_jobs", "bwthumb_cache_hits_total", "bwthumb_rejections_total"})
    EXPECT_NE(m->body.find(series), std::string::npos) << series;
}

TEST_F(Http, GlbBodyGivesPngOfRequestedSize) {
  auto c = server_->client();
  auto r = c->Post("/v1/thumbnails?size=128&format=png", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "image/png");
  EXPECT_FALSE(r->get_header_value("ETag").empty());
  EXPECT_NE(r->get_header_value("Server-Timing").find("render;dur="), std::string::npos);
  EXPECT_FALSE(r->get_header_value("X-Request-Id").empty());
  std::vector<uint8_t> bytes(r->body.begin(), r->body.end());
  cv::Mat img = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 128);
  EXPECT_EQ(img.rows, 128);
}

// Issue #16: the exoskeleton's own parameters over HTTP, format=glb for that style only.
TEST_F(Http, ExoskeletonGlbAndItsParameters) {
  auto c = server_->client();
  auto r = c->Post("/v1/thumbnails?style=exoskeleton&size=64&format=glb&order=core&part_patches=2",
                   cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "model/gltf-binary");
  EXPECT_EQ(r->body.substr(0, 4), "glTF");
  EXPECT_NE(r->body.find("bwthumb_exoskeleton"), std::string::npos);
  auto bw = c->Post("/v1/thumbnails?size=64&format=glb", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(bw);
  EXPECT_EQ(bw->status, 400);
  auto other = c->Post("/v1/thumbnails?size=64&order=core", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(other);
  EXPECT_EQ(other->status, 400);
  EXPECT_NE(other->body.find("does not apply to style"), std::string::npos) << other->body;
}

// D-exo-24: network_curves cuts the network to a curve budget; the json states its level.
TEST_F(Http, ExoskeletonNetworkCurvesBudgetAndItsLevel) {
  auto c = server_->client();
  auto full = c->Post("/v1/thumbnails?style=exoskeleton&size=64&format=json", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(full);
  ASSERT_EQ(full->status, 200) << full->body;
  const auto f = nlohmann::json::parse(full->body);
  EXPECT_EQ(f["level"]["curve_budget"], 0);
  EXPECT_EQ(f["level"]["full_curves"], f["curves"].size());
  auto cut = c->Post("/v1/thumbnails?style=exoskeleton&size=64&format=json&network_curves=11", cubeGlb(),
                     "model/gltf-binary");
  ASSERT_TRUE(cut);
  ASSERT_EQ(cut->status, 200) << cut->body;
  const auto j = nlohmann::json::parse(cut->body);
  EXPECT_EQ(j["level"]["curve_budget"], 11);
  EXPECT_EQ(j["level"]["full_curves"], f["curves"].size());
  EXPECT_LE(j["curves"].size(), 11u);
  EXPECT_EQ(j["level"]["curves"], j["curves"].size());
  for (const char* bad : {"network_curves=-1", "network_curves=many", "network_curves=100001"}) {
    auto r = c->Post(std::string("/v1/thumbnails?style=exoskeleton&size=64&format=json&") + bad, cubeGlb(),
                     "model/gltf-binary");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << bad;
    EXPECT_NE(r->body.find("network_curves"), std::string::npos) << r->body;
  }
}

// Issue #14: STL, OBJ, PLY, OFF and 3MF bodies, raw under their media types (or octet-stream: the
// engine sniffs) and as the multipart `model` part. OBJ and 3MF keep the two boxes as instances and
// give the glTF output byte for byte; STL/PLY/OFF fuse them into one mesh (docs/perf/formats.md).
TEST_F(Http, OtherFormatsRawAndAsMultipartParts) {
  const std::string glb_bytes = cubeGlb();
  auto soup = engine::loadGltf({engine::ByteView(reinterpret_cast<const uint8_t*>(glb_bytes.data()), glb_bytes.size()), {}},
                               {}, {});
  ASSERT_TRUE(soup.ok());
  auto c = server_->client();
  // up=y for all: STL and 3MF are Z-up by default (D-camera-6), checked below.
  auto reference = c->Post("/v1/thumbnails?size=64&format=png&up=y", glb_bytes, "model/gltf-binary");
  ASSERT_TRUE(reference);
  ASSERT_EQ(reference->status, 200);
  const std::pair<const char*, std::string> bodies[] = {
      {"model/stl", toString(writeStlBinary(*soup))},    {"application/sla", toString(writeStlAscii(*soup))},
      {"model/obj", toString(writeObj(*soup))},          {"model/x-ply", toString(writePly(*soup, true))},
      {"model/x-off", toString(writeOff(*soup))},        {"model/3mf", toString(write3mf(*soup))},
      {"application/octet-stream", toString(write3mf(*soup))}};
  for (const auto& [type, body] : bodies) {
    auto r = c->Post("/v1/thumbnails?size=64&format=png&up=y", body, type);
    ASSERT_TRUE(r) << type;
    ASSERT_EQ(r->status, 200) << type << ": " << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "image/png") << type;
    const bool keeps_instances = body.starts_with("PK") || std::string(type) == "model/obj";
    if (keeps_instances) {
      EXPECT_EQ(r->body, reference->body) << type;
    }
    httplib::MultipartFormDataItems items{{"model", body, "model.bin", type}};
    auto m = c->Post("/v1/thumbnails?size=64&format=png&up=y", items);
    ASSERT_TRUE(m) << type;
    ASSERT_EQ(m->status, 200) << type << " multipart: " << m->body;
    EXPECT_EQ(m->body, r->body) << type << " multipart";
    // The default up axis is the format's convention, reported in X-Bwthumb-View.
    auto d = c->Post("/v1/thumbnails?size=64&format=png", body, type);
    ASSERT_TRUE(d) << type;
    const bool z_up = body.starts_with("PK") || std::string(type) == "model/stl" || std::string(type) == "application/sla";
    EXPECT_NE(d->get_header_value("X-Bwthumb-View").find(z_up ? "up=+z" : "up=+y"), std::string::npos)
        << type << ": " << d->get_header_value("X-Bwthumb-View");
  }
}

// Issue #14: view=auto and up=auto through the server: the angles used come back in X-Bwthumb-View,
// an explicit azimuth wins, and the JSON output carries every candidate's score.
TEST_F(Http, AutoViewAndUpAreReported) {
  auto c = server_->client();
  auto fixed = c->Post("/v1/thumbnails?size=64&format=png", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(fixed);
  ASSERT_EQ(fixed->status, 200);
  EXPECT_EQ(fixed->get_header_value("X-Bwthumb-View"), "azimuth=35; elevation=25; up=+y");
  auto automatic = c->Post("/v1/thumbnails?size=64&format=png&view=auto&up=auto", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(automatic);
  ASSERT_EQ(automatic->status, 200) << automatic->body;
  const std::string header = automatic->get_header_value("X-Bwthumb-View");
  EXPECT_NE(header.find("; auto=view,up"), std::string::npos) << header;
  EXPECT_NE(automatic->get_header_value("Server-Timing").find("view_choice;dur="), std::string::npos);
  auto pinned = c->Post("/v1/thumbnails?size=64&format=png&view=auto&azimuth=100", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(pinned);
  ASSERT_EQ(pinned->status, 200);
  EXPECT_EQ(pinned->get_header_value("X-Bwthumb-View").rfind("azimuth=100; ", 0), 0u)
      << pinned->get_header_value("X-Bwthumb-View");
  auto json = c->Post("/v1/thumbnails?size=64&format=json&view=auto", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(json);
  ASSERT_EQ(json->status, 200);
  const auto j = nlohmann::json::parse(json->body);
  EXPECT_EQ(j["view"]["candidates"].size(), 32u);
  EXPECT_TRUE(j["view"]["auto_view"].get<bool>());
  auto bad = c->Post("/v1/thumbnails?size=64&view=sideways", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
}

TEST_F(Http, FormatFromAcceptAndSvg) {
  auto c = server_->client();
  httplib::Headers h{{"Accept", "image/svg+xml"}};
  auto r = c->Post("/v1/thumbnails?size=64", h, cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "image/svg+xml");
  EXPECT_NE(r->body.find("<svg"), std::string::npos);
}

TEST_F(Http, SeveralOutputsComeBackAsMultipartMixed) {
  auto c = server_->client();
  auto r = c->Post("/v1/thumbnails?size=64,256&format=png,svg", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const std::string ct = r->get_header_value("Content-Type");
  ASSERT_EQ(ct.rfind("multipart/mixed; boundary=", 0), 0u) << ct;
  const std::string boundary = "--" + ct.substr(ct.find('=') + 1);
  size_t parts = 0;
  for (size_t at = r->body.find(boundary); at != std::string::npos; at = r->body.find(boundary, at + 1)) ++parts;
  EXPECT_EQ(parts, 5u);  // four parts and the closing delimiter
  for (const char* name : {"thumbnail-64.png", "thumbnail-64.svg", "thumbnail-256.png", "thumbnail-256.svg"})
    EXPECT_NE(r->body.find(name), std::string::npos) << name;
}

TEST_F(Http, JsonFormatHasPatchesAndLabels) {
  auto c = server_->client();
  auto r = c->Post("/v1/thumbnails?size=256&format=json", cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  auto j = json::parse(r->body);
  EXPECT_GE(j["patches"].size(), 2u);
  EXPECT_TRUE(j.contains("boundaries"));
  EXPECT_TRUE(j["energy"].contains("total"));
  EXPECT_FALSE(j["solver"]["name"].get<std::string>().empty());
}

TEST_F(Http, EtagAnd304AndCacheHit) {
  auto c = server_->client();
  const std::string body = cubeGlb();
  auto a = c->Post("/v1/thumbnails?size=96", body, "model/gltf-binary");
  ASSERT_TRUE(a);
  ASSERT_EQ(a->status, 200);
  const std::string etag = a->get_header_value("ETag");
  auto b = c->Post("/v1/thumbnails?size=96", body, "model/gltf-binary");
  ASSERT_TRUE(b);
  EXPECT_EQ(b->get_header_value("ETag"), etag);
  EXPECT_EQ(b->body, a->body);
  httplib::Headers inm{{"If-None-Match", etag}};
  auto n = c->Post("/v1/thumbnails?size=96", inm, body, "model/gltf-binary");
  ASSERT_TRUE(n);
  EXPECT_EQ(n->status, 304);
  auto other = c->Post("/v1/thumbnails?size=97", body, "model/gltf-binary");
  ASSERT_TRUE(other);
  EXPECT_NE(other->get_header_value("ETag"), etag);
  auto m = c->Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_EQ(m->body.find("bwthumb_cache_hits_total 0\n"), std::string::npos);
}

// Another size and another view of one upload reuse its Prepared model: no load or weld stage in
// Server-Timing, a prepared-cache hit in the metrics, and the picture of a fresh server.
TEST_F(Http, AnotherSizeOrViewReusesThePreparedModel) {
  ServerProcess own({"--workers=1", "--admin_port=0"});  // its own caches: no earlier cube in them
  ASSERT_TRUE(own.ok()) << own.startLog();
  auto c = own.client();
  const std::string body = cubeGlb();
  auto hits = [&] {
    auto m = c->Get("/metrics");
    const std::string key = "\nbwthumb_prepared_cache_hits_total ";
    const size_t at = m ? m->body.find(key) : std::string::npos;
    return at == std::string::npos ? -1 : std::stol(m->body.substr(at + key.size()));
  };
  const long before = hits();
  ASSERT_GE(before, 0);
  auto first = c->Post("/v1/thumbnails?size=101&azimuth=11", body, "model/gltf-binary");
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 200);
  auto second = c->Post("/v1/thumbnails?size=77&azimuth=11", body, "model/gltf-binary");
  ASSERT_TRUE(second);
  ASSERT_EQ(second->status, 200);
  EXPECT_EQ(second->get_header_value("Server-Timing").find("weld"), std::string::npos)
      << second->get_header_value("Server-Timing");
  auto third = c->Post("/v1/thumbnails?size=77&azimuth=50", body, "model/gltf-binary");
  ASSERT_TRUE(third);
  ASSERT_EQ(third->status, 200);
  EXPECT_EQ(hits(), before + 2);
  ServerProcess fresh({"--workers=1", "--admin_port=0", "--prepared_cache_bytes=0"});
  ASSERT_TRUE(fresh.ok()) << fresh.startLog();
  auto again = fresh.client()->Post("/v1/thumbnails?size=77&azimuth=50", body, "model/gltf-binary");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->body, third->body);
  EXPECT_NE(again->get_header_value("Server-Timing").find("weld"), std::string::npos);
}

TEST_F(Http, BadInputGivesProblemJson) {
  auto c = server_->client();
  expectProblem(c->Post("/v1/thumbnails?size=64", "not a model", "model/gltf-binary"), 400, "malformed_model");
  expectProblem(c->Post("/v1/thumbnails?sise=64", cubeGlb(), "model/gltf-binary"), 400, "invalid_parameter");
  expectProblem(c->Post("/v1/thumbnails?size=0", cubeGlb(), "model/gltf-binary"), 400, "invalid_parameter");
  expectProblem(c->Post("/v1/thumbnails?scale=2", cubeGlb(), "model/gltf-binary"), 400, "invalid_parameter");
  expectProblem(c->Post("/v1/thumbnails", cubeGlb(), "text/plain"), 415, "unsupported_media_type");
  expectProblem(c->Post("/v1/thumbnails", "", "model/gltf-binary"), 400, "empty_body");
  expectProblem(c->Get("/v1/nothing"), 404, "not_found");
  const std::string gltf_with_traversal =
      R"({"asset":{"version":"2.0"},"buffers":[{"uri":"../../etc/passwd","byteLength":12}]})";
  auto t = c->Post("/v1/thumbnails", gltf_with_traversal, "model/gltf+json");
  ASSERT_TRUE(t);
  EXPECT_GE(t->status, 400);
  EXPECT_LT(t->status, 500);
  EXPECT_EQ(t->body.find("root:"), std::string::npos);
  EXPECT_TRUE(healthy(*server_));
}

TEST_F(Http, MultipartModelWithBuffer) {
  GltfWriteOptions separate;
  separate.encoding = GltfEncoding::kSeparate;
  auto files = writeGltf(table(), separate);
  httplib::MultipartFormDataItems items{{"model", toString(files.model), "model.gltf", "model/gltf+json"}};
  for (const auto& [uri, bytes] : files.resources) items.push_back({uri, toString(bytes), uri, "application/octet-stream"});
  auto r = server_->client()->Post("/v1/thumbnails?size=64", items);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  // Without the buffer part the loader names the missing URI.
  httplib::MultipartFormDataItems only_model{items[0]};
  auto m = server_->client()->Post("/v1/thumbnails?size=64", only_model);
  expectProblem(m, 400, "missing_resource");
}

TEST(HttpLimits, BodyTrianglesDeadlineQueue) {
  ServerProcess s({"--workers=1", "--queue=0", "--max_body_bytes=4096", "--max_input_bytes=4096",
                   "--max_triangles=20", "--deadline_ms=10000"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto c = s.client();
  std::string big(8192, 'x');
  auto r = c->Post("/v1/thumbnails", big, "model/gltf-binary");
  expectProblem(r, 413, "input_too_large");
  auto tris = c->Post("/v1/thumbnails?size=32", glb(table()), "model/gltf-binary");
  expectProblem(tris, 422, "too_many_triangles");
  EXPECT_TRUE(healthy(s));

  ServerProcess fast({"--workers=1", "--queue=0", "--deadline_ms=10", "--resolution=4096", "--max_internal_side=4096"});
  ASSERT_TRUE(fast.ok()) << fast.startLog();
  // A job still queued when its 10 ms run out is 503 busy (it never started, service.cpp); on a
  // loaded machine (sanitizers, parallel tests) the worker can take longer than that to pick it up,
  // so such an answer is retried: the check is that a started job past its deadline is a 504.
  std::optional<httplib::Result> d;
  for (int attempt = 0; attempt < 8; ++attempt) {
    d.emplace(fast.client()->Post("/v1/thumbnails?size=1024&format=png,svg", glb(wheels(8)), "model/gltf-binary"));
    ASSERT_TRUE(*d) << "no response";
    if ((*d)->status != 503) break;
    expectProblem(*d, 503, "busy");
  }
  expectProblem(*d, 504, "deadline_exceeded");
  EXPECT_TRUE(healthy(fast));
}

TEST(HttpLimits, FullQueueAnswers503WithRetryAfter) {
  // The deadline only has to outlast one render (slow under sanitizers); it is not what is checked.
  const int k = slowdown();
  ServerProcess s({"--workers=1", "--queue=0", "--resolution=3000", "--max_internal_side=4096",
                   "--deadline_ms=" + std::to_string(10000 * k)});
  ASSERT_TRUE(s.ok()) << s.startLog();
  const std::string body = glb(wheels(16));
  std::atomic<int> ok{0}, busy{0};
  std::mutex other_mu;
  std::vector<std::string> other;
  std::vector<std::thread> clients;
  for (int i = 0; i < 6; ++i)
    clients.emplace_back([&, i] {
      auto r = s.client(30 * k)->Post("/v1/thumbnails?size=512&azimuth=" + std::to_string(i), body, "model/gltf-binary");
      if (r && r->status == 200) ok++;
      else if (r && r->status == 503 && r->get_header_value("Retry-After") == "1") busy++;
      else {
        std::lock_guard<std::mutex> lock(other_mu);
        other.push_back(describe(r));
      }
    });
  for (auto& t : clients) t.join();
  EXPECT_GE(ok.load(), 1);
  EXPECT_GE(busy.load(), 1);
  EXPECT_EQ(other, std::vector<std::string>{}) << s.log();
  EXPECT_TRUE(healthy(s)) << s.log();
}

TEST(HttpLimits, ApiKeyRequiredOnV1Only) {
  ServerProcess s({"--api_keys=0123456789abcdef0123"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto c = s.client();
  expectProblem(c->Post("/v1/thumbnails?size=32", cubeGlb(), "model/gltf-binary"), 401, "unauthorized");
  httplib::Headers wrong{{"Authorization", "Bearer nope"}};
  expectProblem(c->Post("/v1/thumbnails?size=32", wrong, cubeGlb(), "model/gltf-binary"), 401, "unauthorized");
  httplib::Headers right{{"Authorization", "Bearer 0123456789abcdef0123"}};
  auto r = c->Post("/v1/thumbnails?size=32", right, cubeGlb(), "model/gltf-binary");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  auto h = c->Get("/healthz");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
  auto m = c->Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_EQ(m->status, 200);
}

TEST(HttpLifecycle, SigtermFinishesInFlightRequests) {
  // Four jobs run one after the other; the deadline must outlast all four (not what is checked).
  const int k = slowdown();
  ServerProcess s({"--workers=1", "--queue=8", "--resolution=2400", "--max_internal_side=4096",
                   "--deadline_ms=" + std::to_string(30000 * k)});
  ASSERT_TRUE(s.ok()) << s.startLog();
  const std::string body = glb(wheels(8));
  std::atomic<int> ok{0}, answered{0};
  std::mutex failed_mu;
  std::vector<std::string> failed;
  std::vector<std::thread> clients;
  for (int i = 0; i < 4; ++i)
    clients.emplace_back([&, i] {
      auto r = s.client(60 * k)->Post("/v1/thumbnails?size=256&azimuth=" + std::to_string(10 * i), body, "model/gltf-binary");
      if (r && r->status == 200) {
        ok++;
      } else {
        std::lock_guard<std::mutex> lock(failed_mu);
        failed.push_back(describe(r));
      }
      answered++;
    });
  // SIGTERM once the server holds all four requests: each is rendering, queued, or answered (a
  // job leaves the gauges before its client counts the answer, so the sum never over-counts).
  const bool all_in = waitUntil(
      [&] { return answered.load() + s.gauge("bwthumb_inflight_jobs") + s.gauge("bwthumb_queue_depth") >= 4; },
      std::chrono::milliseconds(20000 * k));
  EXPECT_TRUE(all_in) << "the four requests never reached the worker pool";
  s.signal(SIGTERM);
  for (auto& t : clients) t.join();
  EXPECT_EQ(s.wait(std::chrono::seconds(30 * k)), 0) << s.log();
  EXPECT_EQ(ok.load(), 4);
  EXPECT_EQ(failed, std::vector<std::string>{}) << s.log();
}

TEST(HttpConfig, BadValueStopsServerWithMessage) {
  ServerProcess s({"--workers=lots"});
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.startLog().find("workers"), std::string::npos) << s.startLog();
}

TEST_F(Http, OpenApiDocumentsEveryRouteAndParameter) {
  auto c = server_->client();
  auto r = c->Get("/v1/openapi.json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  auto doc = json::parse(r->body);
  EXPECT_EQ(doc["openapi"], "3.1.0");
  for (const auto& [path, item] : doc["paths"].items()) {
    if (item.contains("get")) {
      // Templated paths with example values: the route exists when its own 404 (no such job or
      // model) answers, not the router's not_found.
      std::string p = path;
      for (const auto& [name, value] : {std::pair<std::string, std::string>{"{id}", std::string(24, '0')},
                                        {"{sha256}", std::string(64, '0')}, {"{ext}", "png"}})
        if (auto at = p.find(name); at != std::string::npos) p.replace(at, name.size(), value);
      auto g = c->Get(p.c_str());
      ASSERT_TRUE(g) << path;
      if (g->status == 404) {
        EXPECT_NE(json::parse(g->body, nullptr, false).value("code", ""), "not_found") << path;
      }
    }
  }
  // Every documented query parameter is accepted, and every accepted one is documented.
  std::set<std::string> documented;
  for (const auto& p : doc["paths"]["/v1/thumbnails"]["post"]["parameters"]) {
    const json& param = p.contains("$ref")
                            ? doc["components"]["parameters"][p["$ref"].get<std::string>().substr(24)]
                            : p;
    if (param["in"] == "query") documented.insert(param["name"]);
  }
  std::set<std::string> accepted(api::renderParamNames().begin(), api::renderParamNames().end());
  EXPECT_EQ(documented, accepted);
  for (const auto& name : documented) {
    auto bogus = c->Post(("/v1/thumbnails?" + name + "=%00bogus").c_str(), cubeGlb(), "model/gltf-binary");
    ASSERT_TRUE(bogus);
    if (name == "invert") continue;
    EXPECT_EQ(bogus->status, 400) << name << ": " << bogus->body;
  }
}

// Every corpus model as .glb, as multipart .gltf + .bin, and as embedded .gltf.
TEST_F(Http, CorpusModelsRenderInEveryUploadForm) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  int tried = 0;
  for (const auto& entry : fs::recursive_directory_iterator(corpus / "valid")) {
    const auto ext = entry.path().extension();
    if (!entry.is_regular_file() || (ext != ".glb" && ext != ".gltf")) continue;
    const std::string variant = entry.path().parent_path().filename().string();
    if (variant != "glTF" && variant != "glTF-Binary" && variant != "glTF-Embedded") continue;
    std::string bytes = toString(readFileBytes(entry.path()));
    auto post = [&]() -> httplib::Result {
    if (ext == ".glb") return server_->client(60)->Post("/v1/thumbnails?size=128", bytes, "model/gltf-binary");
      auto j = json::parse(bytes);
      httplib::MultipartFormDataItems items{{"model", bytes, entry.path().filename().string(), "model/gltf+json"}};
      for (const auto& b : j.value("buffers", json::array())) {
        std::string uri = b.value("uri", "");
        if (uri.empty() || uri.rfind("data:", 0) == 0) continue;
        std::string decoded;  // files with spaces are written percent-encoded in some models
        for (size_t i = 0; i < uri.size(); ++i) {
          if (uri[i] == '%' && i + 2 < uri.size()) {
            decoded += static_cast<char>(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
            i += 2;
          } else {
            decoded += uri[i];
          }
        }
        items.push_back({uri, toString(readFileBytes(entry.path().parent_path() / decoded)), uri, ""});
      }
      return server_->client(60)->Post("/v1/thumbnails?size=128", items);
    };
    auto r = post();
    ASSERT_TRUE(r) << entry.path();
    EXPECT_EQ(r->status, 200) << entry.path() << ": " << r->body;
    ++tried;
  }
  EXPECT_GT(tried, 30);
  std::printf("[corpus] %d uploads rendered\n", tried);
  EXPECT_TRUE(healthy(*server_));
}

TEST_F(Http, InvalidCorpusFilesGet4xxAndServerStaysHealthy) {
  BWTHUMB_REQUIRE_CORPUS(corpus);
  int tried = 0, ok = 0;
  for (const auto& entry : fs::recursive_directory_iterator(corpus / "invalid")) {
    const auto ext = entry.path().extension();
    if (!entry.is_regular_file() || (ext != ".glb" && ext != ".gltf")) continue;
    std::string bytes = toString(readFileBytes(entry.path()));
    auto r = server_->client(60)->Post("/v1/thumbnails?size=64", bytes,
                                       ext == ".glb" ? "model/gltf-binary" : "model/gltf+json");
    ASSERT_TRUE(r) << entry.path();
    ++tried;
    if (r->status == 200) {
      ++ok;  // geometry still well defined (loaded with a warning)
      continue;
    }
    EXPECT_GE(r->status, 400) << entry.path();
    EXPECT_LT(r->status, 500) << entry.path() << ": " << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json");
  }
  std::printf("[corpus] %d invalid files: %d rendered with warnings, %d refused with 4xx\n", tried, ok, tried - ok);
  EXPECT_GT(tried, 80);
  EXPECT_TRUE(healthy(*server_));
}

}  // namespace
}  // namespace bwthumb::test
