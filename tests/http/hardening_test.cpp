// SPDX-License-Identifier: GPL-3.0-or-later
// HTTP hardening (docs/reliability.md, "HTTP hardening"): request smuggling after early refusals,
// ambiguous framing, header limits, slow and idle connections, the admin listener, and the HTTP
// contract as documented (405/OPTIONS/CORS, problem+json for HTTP-layer errors, Accept q-values,
// If-None-Match, Vary and gzip ETags, case rules, published limits, 408 for a stalled body, 503 for
// a job that never left the queue). Each test fails on the server before this change.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>
#include <vector>

#include "raw_socket.h"
#include "scenes.h"
#include "server_process.h"
#include "synthetic_gltf.h"

namespace bwthumb::test {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

std::string toString(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }
std::string boxGlb() { return toString(writeGltf(boxOnBox(), {}).model); }

double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Sends `request` on a fresh connection and reads until the server closes it (or `timeout`).
std::string exchange(int port, const std::string& request, std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
  int fd = connectLoopback(port);
  if (fd < 0) return {};
  sendAll(fd, request);
  std::string got = readAll(fd, timeout);
  close(fd);
  return got;
}

json problemOf(const std::string& response) {
  const auto at = response.find("\r\n\r\n");
  if (at == std::string::npos) return json();
  return json::parse(response.substr(at + 4), nullptr, false);
}

std::string headerOf(const std::string& response, const std::string& name) {
  const auto end = response.find("\r\n\r\n");
  size_t at = 0;
  while ((at = response.find("\r\n", at)) != std::string::npos && at < end) {
    at += 2;
    const auto colon = response.find(':', at);
    if (colon == std::string::npos) break;
    std::string key = response.substr(at, colon - at);
    for (auto& ch : key) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    std::string want = name;
    for (auto& ch : want) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (key == want) {
      const auto eol = response.find("\r\n", colon);
      std::string v = response.substr(colon + 1, eol - colon - 1);
      v.erase(0, v.find_first_not_of(' '));
      return v;
    }
  }
  return {};
}

// 2,000 pipelined GETs, to be sent as the body of a request that the server refuses.
std::string smuggledBody() {
  std::string s;
  for (int i = 0; i < 2000; ++i) s += "GET /v1/openapi.json HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  return s;
}

class Hardening : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = new ServerProcess({"--workers=2", "--queue=8", "--max_body_bytes=" + std::to_string(8u << 20),
                                 "--max_input_bytes=" + std::to_string(8u << 20), "--cors_origins=https://repo.example"});
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  static ServerProcess* server_;
};
ServerProcess* Hardening::server_ = nullptr;

// ---- severe 1: request smuggling --------------------------------------------------------------

TEST_F(Hardening, EarlyRefusalsNeverParseTheBodyAsRequests) {
  ASSERT_TRUE(server_->ok()) << server_->startLog();
  const std::string body = smuggledBody();
  struct Case {
    const char* name;
    std::string target, headers;
    uint64_t declared;
    int status;
    bool body_unread = true;  // refused before the body was read: Connection: close
  };
  const std::vector<Case> cases{
      {"415", "/v1/thumbnails", "Content-Type: text/plain\r\n", body.size(), 415},
      {"400 parameter", "/v1/thumbnails?bogus=1", "Content-Type: model/gltf-binary\r\n", body.size(), 400},
      {"406", "/v1/thumbnails", "Content-Type: model/gltf-binary\r\nAccept: text/html\r\n", body.size(), 406},
      {"413 declared", "/v1/thumbnails", "Content-Type: model/gltf-binary\r\n", 9u << 20, 413},
      {"404 route (httplib reads the body first)", "/v1/nothing", "Content-Type: model/gltf-binary\r\n", body.size(),
       404, false},
      {"405 method", "/v1/thumbnails", "Content-Type: model/gltf-binary\r\nX-Method: put\r\n", body.size(), 405},
  };
  for (const auto& k : cases) {
    SCOPED_TRACE(k.name);
    const std::string method = std::string(k.name) == "405 method" ? "PUT" : "POST";
    const auto t0 = Clock::now();
    const std::string got = exchange(server_->port(), method + " " + k.target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n" +
                                                          k.headers + "Content-Length: " + std::to_string(k.declared) +
                                                          "\r\n\r\n" + body,
                                     std::chrono::milliseconds(3000));
    EXPECT_EQ(statusOf(got), k.status) << got.substr(0, 300);
    EXPECT_EQ(responseCount(got), 1) << "smuggled requests were answered";
    if (k.body_unread) {
      EXPECT_EQ(headerOf(got, "Connection"), "close");
      EXPECT_LT(msSince(t0), 2500.0) << "the connection was not closed";
    }
  }
}

TEST(HardeningAuth, UnauthorizedRefusalClosesTheConnectionAndTheSchemeIsCaseInsensitive) {
  const std::string key = "0123456789abcdef0123";
  ServerProcess s({"--workers=1", "--api_keys=" + key});
  ASSERT_TRUE(s.ok()) << s.startLog();
  const std::string body = smuggledBody();
  const std::string got = exchange(s.port(), "POST /v1/thumbnails HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                                             "model/gltf-binary\r\nContent-Length: " +
                                                 std::to_string(body.size()) + "\r\n\r\n" + body);
  EXPECT_EQ(statusOf(got), 401);
  EXPECT_EQ(responseCount(got), 1);
  auto c = s.client();
  auto r = c->Post("/v1/thumbnails?size=32", {{"Authorization", "bearer " + key}}, boxGlb(), "model/gltf-binary");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
}

TEST_F(Hardening, AmbiguousFramingIsRefusedAndClosed) {
  ASSERT_TRUE(server_->ok());
  struct Case {
    const char* name;
    std::string head;
    int status;
    const char* code;
  };
  const std::string post = "POST /v1/thumbnails HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: model/gltf-binary\r\n";
  const std::vector<Case> cases{
      {"two lengths", post + "Content-Length: 5\r\nContent-Length: 6\r\n\r\nglTF!!", 400, "invalid_content_length"},
      {"length list", post + "Content-Length: 5, 6\r\n\r\nglTF!!", 400, "invalid_content_length"},
      {"length and chunked", post + "Content-Length: 5\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n", 400,
       "invalid_content_length"},
      {"negative length", post + "Content-Length: -1\r\n\r\n", 400, "invalid_content_length"},
      {"length with sign", post + "Content-Length: +5\r\n\r\nglTF!", 400, "invalid_content_length"},
      {"unknown coding", post + "Transfer-Encoding: gzip, chunked\r\n\r\n0\r\n\r\n", 501, "unsupported_transfer_encoding"},
      {"space before colon", post + "Content-Length : 5\r\n\r\nglTF!", 400, "bad_request"},
      {"folded header", post + "X-A: b\r\n  c\r\nContent-Length: 0\r\n\r\n", 400, "bad_request"},
  };
  for (const auto& k : cases) {
    SCOPED_TRACE(k.name);
    const std::string got = exchange(server_->port(), k.head + "GET /metrics HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
    EXPECT_EQ(statusOf(got), k.status) << got.substr(0, 400);
    EXPECT_EQ(problemOf(got).value("code", ""), k.code) << got.substr(0, 400);
    EXPECT_EQ(responseCount(got), 1);
  }
  // Equal repeated lengths are one length: the request is served.
  const std::string glb = boxGlb();
  const std::string got = exchange(server_->port(), "POST /v1/thumbnails?size=32 HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                                                    "Content-Type: model/gltf-binary\r\nConnection: close\r\n"
                                                    "Content-Length: " + std::to_string(glb.size()) + ", " +
                                                        std::to_string(glb.size()) + "\r\n\r\n" + glb);
  EXPECT_EQ(statusOf(got), 200) << got.substr(0, 300);
}

// ---- header limits -----------------------------------------------------------------------------

TEST_F(Hardening, HeaderLimitsAnswer431) {
  ASSERT_TRUE(server_->ok());
  std::string many = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  for (int i = 0; i < 1000; ++i) many += "X-H" + std::to_string(i) + ": v\r\n";
  std::string got = exchange(server_->port(), many + "\r\n");
  EXPECT_EQ(statusOf(got), 431) << got.substr(0, 300);
  EXPECT_EQ(problemOf(got).value("code", ""), "headers_too_large");

  got = exchange(server_->port(), "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + std::string(100000, 'a') +
                                      "\r\n\r\n");
  EXPECT_EQ(statusOf(got), 431) << got.substr(0, 300);

  // One field over httplib's 8 KiB line limit, the block under 64 KiB: 431 too, not 400.
  got = exchange(server_->port(), "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + std::string(9000, 'a') +
                                      "\r\n\r\n");
  EXPECT_EQ(statusOf(got), 431) << got.substr(0, 300);

  // A header block that never ends (no empty line) is cut at max_header_bytes, not buffered.
  int fd = connectLoopback(server_->port());
  ASSERT_GE(fd, 0);
  std::string head = "GET /healthz HTTP/1.1\r\n";
  for (int i = 0; i < 20000 && sendAll(fd, head); ++i) head = "X-Endless-" + std::to_string(i) + ": yes\r\n";
  got = readAll(fd, std::chrono::seconds(5));
  close(fd);
  EXPECT_EQ(statusOf(got), 431) << got.substr(0, 300);

  // 60 ordinary headers pass.
  std::string ok = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n";
  for (int i = 0; i < 60; ++i) ok += "X-H" + std::to_string(i) + ": v\r\n";
  EXPECT_EQ(statusOf(exchange(server_->port(), ok + "\r\n")), 200);
}

// ---- severe 3: connection exhaustion -----------------------------------------------------------

TEST(HardeningConnections, SlowHeadersAreCutAtTheTotalHeaderDeadline) {
  ServerProcess s({"--workers=1", "--header_timeout_ms=1000", "--read_timeout_ms=5000"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  int fd = connectLoopback(s.port());
  ASSERT_GE(fd, 0);
  const auto t0 = Clock::now();
  const std::string head = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + std::string(200, 'a');
  std::string got;
  // One byte every 100 ms: each read is far inside read_timeout_ms; only the total deadline ends it.
  for (char ch : head) {
    if (!sendAll(fd, std::string(1, ch))) break;
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 100) > 0) break;
    if (msSince(t0) > 8000) break;
  }
  got = readAll(fd, std::chrono::seconds(3));
  close(fd);
  const double ms = msSince(t0);
  std::printf("slow headers: status %d after %.0f ms (header_timeout_ms 1000)\n", statusOf(got), ms);
  EXPECT_EQ(statusOf(got), 408) << got;
  EXPECT_EQ(problemOf(got).value("code", ""), "request_timeout");
  EXPECT_LT(ms, 1000.0 + 3000.0 * slowdown());
}

TEST(HardeningConnections, ConnectionsOverTheCapAreRefusedAtOnce) {
  ServerProcess s({"--workers=1", "--http_threads=4", "--max_connections=8", "--header_timeout_ms=4000"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  std::vector<int> idle;
  for (int i = 0; i < 8; ++i) idle.push_back(connectLoopback(s.port()));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  int refused = 0, retry_after = 0;
  const auto t0 = Clock::now();
  for (int i = 0; i < 12; ++i) {
    int fd = connectLoopback(s.port());
    ASSERT_GE(fd, 0);
    const std::string got = readAll(fd, std::chrono::milliseconds(1500));
    close(fd);
    if (statusOf(got) == 503) ++refused;
    if (!headerOf(got, "Retry-After").empty()) ++retry_after;
  }
  std::printf("connection cap 8: %d of 12 extra connections refused with 503 in %.0f ms\n", refused, msSince(t0));
  EXPECT_EQ(refused, 12);
  EXPECT_EQ(retry_after, 12);
  // The admin listener is not behind that cap.
  auto a = httplib::Client("127.0.0.1", s.adminPort());
  auto h = a.Get("/healthz");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
  for (int fd : idle) close(fd);
  auto m = a.Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_NE(m->body.find("bwthumb_rejections_total{reason=\"connections\"} 12"), std::string::npos) << m->body;
}

TEST(HardeningConnections, AdminListenerAnswersWhileTheUploadSideIsSaturated) {
  ServerProcess s({"--workers=1", "--http_threads=4", "--max_connections=64", "--header_timeout_ms=20000"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  ASSERT_GT(s.adminPort(), 0);
  std::atomic<bool> stop{false};
  std::vector<std::thread> slow;
  for (int i = 0; i < 40; ++i)
    slow.emplace_back([&] {
      int fd = connectLoopback(s.port());
      if (fd < 0) return;
      const std::string head = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: aaaaaaaaaaaaaaaaaaaaaaaaaaaaa";
      for (char ch : head) {
        if (stop || !sendAll(fd, std::string(1, ch))) break;
        for (int k = 0; k < 10 && !stop; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      close(fd);
    });
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  // The main listener's threads are all held by slow sockets...
  auto main_client = s.client(1);
  auto blocked = main_client->Get("/healthz");
  EXPECT_FALSE(blocked && blocked->status == 200) << "the main listener was expected to be saturated";
  // ...and the admin listener still answers promptly.
  httplib::Client a("127.0.0.1", s.adminPort());
  a.set_read_timeout(5, 0);
  double worst = 0;
  for (int i = 0; i < 20; ++i) {
    const auto t0 = Clock::now();
    auto h = a.Get(i % 2 ? "/metrics" : "/healthz");
    worst = std::max(worst, msSince(t0));
    ASSERT_TRUE(h);
    EXPECT_EQ(h->status, 200);
  }
  std::printf("admin listener under 40 slow sockets: worst of 20 requests %.1f ms\n", worst);
  EXPECT_LT(worst, 1000.0 * slowdown());
  stop = true;
  for (auto& t : slow) t.join();
}

TEST(HardeningConnections, IdleKeepAliveConnectionsGiveWayToWaitingOnes) {
  ServerProcess s({"--workers=1", "--http_threads=2", "--max_connections=16", "--keep_alive_ms=20000"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  // Two keep-alive clients make one request each and stay connected, holding both threads.
  std::vector<int> held;
  for (int i = 0; i < 2; ++i) {
    int fd = connectLoopback(s.port());
    ASSERT_GE(fd, 0);
    sendAll(fd, "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
    pollfd p{fd, POLLIN, 0};
    ASSERT_GT(poll(&p, 1, 5000), 0);
    char buf[512];
    ASSERT_GT(recv(fd, buf, sizeof buf, 0), 0);
    held.push_back(fd);
  }
  // A third client is served long before the 20 s idle limit of the other two.
  const auto t0 = Clock::now();
  auto r = s.client(30)->Get("/healthz");
  const double ms = msSince(t0);
  std::printf("third client behind 2 idle keep-alive connections: %.0f ms\n", ms);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_LT(ms, 5000.0 * slowdown());
  for (int fd : held) close(fd);
}

// ---- the contract as documented ------------------------------------------------------------------

TEST_F(Hardening, MetricsLabelEveryRouteWithItsStatus) {
  ASSERT_TRUE(server_->ok());
  auto c = server_->client();
  ASSERT_TRUE(c->Get("/healthz"));
  ASSERT_TRUE(c->Get("/v1/openapi.json"));
  auto m = c->Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_EQ(m->body.find("status=\"-1\""), std::string::npos) << m->body;
  EXPECT_NE(m->body.find("route=\"/healthz\",status=\"200\""), std::string::npos);
  EXPECT_NE(m->body.find("route=\"/v1/openapi.json\",status=\"200\""), std::string::npos);
}

TEST_F(Hardening, FixTakesTheDocumentedUnescapedForm) {
  ASSERT_TRUE(server_->ok());
  auto c = server_->client();
  for (const char* q : {"?size=32&fix=0=white", "?size=32&fix=0%3Dwhite", "?size=32&fix=0=black,1=white"}) {
    auto r = c->Post(std::string("/v1/thumbnails") + q, boxGlb(), "model/gltf-binary");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << q << ": " << r->body;
  }
}

TEST_F(Hardening, WrongMethodsAnswer405WithAllowAndPreflightsFollowCorsOrigins) {
  ASSERT_TRUE(server_->ok());
  auto c = server_->client();
  for (const char* m : {"GET", "PUT", "DELETE", "PATCH"}) {
    httplib::Request req;
    req.method = m;
    req.path = "/v1/thumbnails";
    auto r = c->send(req);
    ASSERT_TRUE(r) << m;
    EXPECT_EQ(r->status, 405) << m;
    EXPECT_EQ(r->get_header_value("Allow"), "POST, OPTIONS") << m;
    EXPECT_EQ(json::parse(r->body, nullptr, false).value("code", ""), "method_not_allowed");
  }
  auto p = c->Post("/healthz", "", "text/plain");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->status, 405);
  EXPECT_EQ(p->get_header_value("Allow"), "GET, HEAD");

  httplib::Headers allowed{{"Origin", "https://repo.example"}, {"Access-Control-Request-Method", "POST"}};
  auto ok = c->Options("/v1/thumbnails", allowed);
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 204);
  EXPECT_EQ(ok->get_header_value("Access-Control-Allow-Origin"), "https://repo.example");
  EXPECT_NE(ok->get_header_value("Access-Control-Allow-Methods").find("POST"), std::string::npos);
  auto no = c->Options("/v1/thumbnails", httplib::Headers{{"Origin", "https://evil.example"}});
  ASSERT_TRUE(no);
  EXPECT_EQ(no->status, 403);
  EXPECT_TRUE(no->get_header_value("Access-Control-Allow-Origin").empty());
  // An actual request from an allowed origin carries the CORS headers.
  auto r = c->Post("/v1/thumbnails?size=32", {{"Origin", "https://repo.example"}}, boxGlb(), "model/gltf-binary");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->get_header_value("Access-Control-Allow-Origin"), "https://repo.example");
}

TEST_F(Hardening, HttpLayerErrorsFollowTheProblemSchema) {
  ASSERT_TRUE(server_->ok());
  auto doc = json::parse(server_->client()->Get("/v1/openapi.json")->body, nullptr, false);
  ASSERT_FALSE(doc.is_discarded());
  std::set<std::string> codes;
  for (const auto& c : doc["components"]["schemas"]["Problem"]["properties"]["code"]["enum"]) codes.insert(c);
  std::set<std::string> statuses;
  for (const auto& [path, item] : doc["paths"].items())
    for (const auto& [method, op] : item.items())
      if (op.is_object() && op.contains("responses"))
        for (const auto& [status, r] : op["responses"].items()) statuses.insert(status);
  const std::vector<std::pair<std::string, int>> cases{
      {"GET /nowhere HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n", 404},
      {"GET /v1/thumbnails HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n", 405},
      {"GET /" + std::string(9000, 'a') + " HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 414},
      {"GARBAGE\r\n\r\n", 400},
      {"GET /healthz HTTP/1.1\r\nX: " + std::string(70000, 'b') + "\r\n\r\n", 431},
      {"POST /v1/thumbnails HTTP/1.1\r\nContent-Length: -1\r\n\r\n", 400},
  };
  for (const auto& [request, status] : cases) {
    SCOPED_TRACE(status);
    const std::string got = exchange(server_->port(), request);
    EXPECT_EQ(statusOf(got), status) << got.substr(0, 300);
    const json p = problemOf(got);
    ASSERT_FALSE(p.is_discarded()) << got.substr(0, 300);
    const std::string rid = p.value("request_id", "");
    EXPECT_FALSE(rid.empty());
    EXPECT_EQ(headerOf(got, "X-Request-Id"), rid);
    EXPECT_TRUE(codes.count(p.value("code", ""))) << "code not in the Problem enum: " << p.value("code", "");
    EXPECT_TRUE(statuses.count(std::to_string(status))) << "status not in the OpenAPI document";
  }
}

TEST_F(Hardening, AcceptQValuesAreWeighed) {
  ASSERT_TRUE(server_->ok());
  auto c = server_->client();
  const std::string glb = boxGlb();
  const std::vector<std::pair<std::string, std::string>> cases{
      {"image/svg+xml;q=0.1, image/png;q=0.9", "image/png"},
      {"image/png;q=0.2, image/svg+xml", "image/svg+xml"},
      {"image/*;q=0.5, image/svg+xml;q=0", "image/png"},
      {"application/json, image/png;q=0.5", "application/json"},
      {"*/*", "image/png"},
  };
  for (const auto& [accept, type] : cases) {
    auto r = c->Post("/v1/thumbnails?size=32", {{"Accept", accept}}, glb, "model/gltf-binary");
    ASSERT_TRUE(r) << accept;
    EXPECT_EQ(r->status, 200) << accept << ": " << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type").substr(0, type.size()), type) << accept;
  }
  auto none = c->Post("/v1/thumbnails?size=32", {{"Accept", "image/png;q=0"}}, glb, "model/gltf-binary");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 406) << none->body;
}

TEST_F(Hardening, ConditionalRequestsUseWeakComparisonAndGzipHasItsOwnEtag) {
  ASSERT_TRUE(server_->ok());
  auto c = server_->client();
  c->set_decompress(false);
  const std::string glb = boxGlb();
  const std::string q = "/v1/thumbnails?size=48&format=svg";
  auto plain = c->Post(q, glb, "model/gltf-binary");
  ASSERT_TRUE(plain);
  ASSERT_EQ(plain->status, 200);
  const std::string etag = plain->get_header_value("ETag");
  EXPECT_NE(plain->get_header_value("Vary").find("Accept-Encoding"), std::string::npos);
  EXPECT_NE(plain->get_header_value("Vary").find("Accept"), std::string::npos);
  for (const std::string& inm : {etag, "W/" + etag, "\"other\", " + etag, "W/\"x\" , W/" + etag, std::string("*")}) {
    auto r = c->Post(q, {{"If-None-Match", inm}}, glb, "model/gltf-binary");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 304) << inm;
  }
  auto miss = c->Post(q, {{"If-None-Match", "\"other\""}}, glb, "model/gltf-binary");
  ASSERT_TRUE(miss);
  EXPECT_EQ(miss->status, 200);

  auto gz = c->Post(q, {{"Accept-Encoding", "gzip"}}, glb, "model/gltf-binary");
  ASSERT_TRUE(gz);
  ASSERT_EQ(gz->status, 200);
  EXPECT_EQ(gz->get_header_value("Content-Encoding"), "gzip");
  EXPECT_NE(gz->get_header_value("ETag"), etag);
  EXPECT_LT(gz->body.size(), plain->body.size());
  auto not_gz = c->Post(q, {{"Accept-Encoding", "gzip;q=0, br"}}, glb, "model/gltf-binary");
  ASSERT_TRUE(not_gz);
  EXPECT_TRUE(not_gz->get_header_value("Content-Encoding").empty());
  EXPECT_EQ(not_gz->get_header_value("ETag"), etag);
  EXPECT_EQ(not_gz->body, plain->body);
}

TEST_F(Hardening, MediaTypesEnumsAndBooleansFollowOneCaseRule) {
  ASSERT_TRUE(server_->ok());
  auto c = server_->client();
  const std::string glb = boxGlb();
  for (const char* type : {"MODEL/GLTF-BINARY", "Model/glTF-Binary; charset=binary", "application/octet-stream"}) {
    auto r = c->Post("/v1/thumbnails?size=32", glb, type);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << type << ": " << r->body;
  }
  for (const char* q : {"format=PNG", "invert=TRUE", "invert=off", "invert=On", "up=Z", "projection=Orthographic",
                        "background=WHITE", "format=SVG,Gray"}) {
    auto r = c->Post(std::string("/v1/thumbnails?size=32&") + q, glb, "model/gltf-binary");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << q << ": " << r->body;
  }
  auto bad = c->Post("/v1/thumbnails?size=32&invert=maybe", glb, "model/gltf-binary");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
}

TEST(HardeningContract, OpenApiPublishesTheConfiguredLimits) {
  ServerProcess s({"--workers=1", "--max_output_side=1024", "--max_internal_side=2048"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto r = s.client()->Get("/v1/openapi.json");
  ASSERT_TRUE(r);
  auto doc = json::parse(r->body, nullptr, false);
  ASSERT_FALSE(doc.is_discarded());
  EXPECT_EQ(doc["info"]["x-bwthumb-limits"]["max_output_side"], 1024);
  EXPECT_EQ(doc["info"]["x-bwthumb-limits"]["max_internal_side"], 2048);
  const json& params = doc["components"]["parameters"];
  EXPECT_EQ(params["width"]["schema"]["maximum"], 1024) << params["width"].dump();
  EXPECT_EQ(params["height"]["schema"]["maximum"], 1024) << params["height"].dump();
  EXPECT_EQ(params["resolution"]["schema"]["maximum"], 2048) << params["resolution"].dump();
  EXPECT_NE(params["size"]["description"].get<std::string>().find("Each at most 1024"), std::string::npos);
  // Every rendering route refers to the same components.
  for (const char* route : {"/v1/thumbnails", "/v1/jobs"}) {
    bool refers = false;
    for (const auto& p : doc["paths"][route]["post"]["parameters"])
      refers = refers || p.value("$ref", "") == "#/components/parameters/width";
    EXPECT_TRUE(refers) << route;
  }
}

TEST(HardeningContract, StalledBodyIs408) {
  ServerProcess s({"--workers=1", "--read_timeout_ms=500"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  int fd = connectLoopback(s.port());
  ASSERT_GE(fd, 0);
  sendAll(fd, "POST /v1/thumbnails?size=32 HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: model/gltf-binary\r\n"
              "Content-Length: 1000\r\n\r\nglTF");
  const std::string got = readAll(fd, std::chrono::seconds(10));
  close(fd);
  EXPECT_EQ(statusOf(got), 408) << got;
  EXPECT_EQ(problemOf(got).value("code", ""), "body_timeout");
}

// A job that never left the queue by its deadline is "busy" (503, Retry-After), not a slow model.
TEST(HardeningContract, QueuedJobsPastTheirDeadlineAre503NotTimedOut) {
  ServerProcess s({"--workers=1", "--queue=4", "--deadline_ms=300", "--resolution=4096", "--max_internal_side=4096",
                   "--cache_bytes=0"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  const std::string heavy = toString(writeGltf(wheels(8), {}).model);
  // Two requests 50 ms apart for the one worker: whichever the server took first runs until its
  // deadline (504), the other waits behind it past 3/4 of its own and is refused busy (503). Under
  // a sanitizer the second client can reach the server first, so the order is not asserted.
  struct Answer {
    int status = -1;
    double ms = 0;
    std::string retry_after, body;
  };
  Answer answers[2];
  auto post = [&](int i) {
    const auto t0 = Clock::now();
    auto r = s.client(60)->Post("/v1/thumbnails?size=1024&azimuth=" + std::to_string(10 * i), heavy, "model/gltf-binary");
    answers[i].ms = msSince(t0);
    if (r) answers[i] = {r->status, answers[i].ms, r->get_header_value("Retry-After"), r->body.substr(0, 200)};
  };
  std::thread a(post, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  post(1);
  a.join();
  std::printf("deadline 300 ms: answers %d after %.0f ms and %d after %.0f ms\n", answers[0].status, answers[0].ms,
              answers[1].status, answers[1].ms);
  const int ran = answers[0].status == 504 ? 0 : 1;
  EXPECT_EQ(answers[ran].status, 504) << answers[ran].body;
  EXPECT_EQ(answers[1 - ran].status, 503) << answers[1 - ran].body;
  EXPECT_EQ(answers[1 - ran].retry_after, "1");
  EXPECT_LT(answers[ran].ms, 300.0 + 1000.0 * slowdown());
}

}  // namespace
}  // namespace bwthumb::test
