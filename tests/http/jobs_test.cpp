// SPDX-License-Identifier: GPL-3.0-or-later
// Asynchronous jobs (POST /v1/jobs, GET/DELETE /v1/jobs/{id}[/result]) and content-addressed
// models with cacheable GET URLs (PUT /v1/models/{sha256}, GET .../thumbnail.{ext}?sig=), against
// a real server on loopback. docs/deploy.md, "Asynchronous jobs" and "Content-addressed models".
#include <gtest/gtest.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "scenes.h"
#include "server_process.h"
#include "synthetic_gltf.h"

namespace bwthumb::test {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

std::string toString(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }
std::string tableGlb() { return toString(writeGltf(table(), {}).model); }
std::string heavyGlb() { return toString(writeGltf(wheels(8), {}).model); }

std::string hex(const unsigned char* p, unsigned n) {
  static const char* k = "0123456789abcdef";
  std::string s;
  for (unsigned i = 0; i < n; ++i) {
    s += k[p[i] >> 4];
    s += k[p[i] & 15];
  }
  return s;
}

std::string sha256(const std::string& s) {
  unsigned char d[EVP_MAX_MD_SIZE];
  unsigned n = 0;
  EVP_Digest(s.data(), s.size(), d, &n, EVP_sha256(), nullptr);
  return hex(d, n);
}

// The signer of docs/deploy.md, written independently of the server's code.
std::string sign(const std::string& key, const std::string& path, std::vector<std::pair<std::string, std::string>> q) {
  std::sort(q.begin(), q.end());
  std::string msg = "GET\n" + path + "\n";
  for (size_t i = 0; i < q.size(); ++i) msg += (i ? "&" : "") + q[i].first + "=" + q[i].second;
  unsigned char mac[EVP_MAX_MD_SIZE];
  unsigned n = 0;
  HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()), reinterpret_cast<const unsigned char*>(msg.data()),
       msg.size(), mac, &n);
  return hex(mac, n);
}

std::string percentEncode(const std::string& s) {
  std::string out;
  char buf[4];
  for (unsigned char ch : s) {
    if (std::isalnum(ch) || ch == '-' || ch == '.' || ch == '_' || ch == '~') {
      out += static_cast<char>(ch);
    } else {
      std::snprintf(buf, sizeof buf, "%%%02X", ch);
      out += buf;
    }
  }
  return out;
}

json waitForEnd(httplib::Client& c, const std::string& location, std::vector<std::string>* stages = nullptr) {
  const auto until = Clock::now() + std::chrono::seconds(120 * slowdown());
  while (Clock::now() < until) {
    auto r = c.Get(location);
    if (!r || r->status != 200) {
      ADD_FAILURE() << location << ": " << (r ? std::to_string(r->status) + " " + r->body : std::string("no answer"));
      return json::object();
    }
    auto j = json::parse(r->body, nullptr, false);
    if (stages && j.contains("progress")) {
      const std::string st = j["progress"].value("stage", "");
      if (!st.empty() && (stages->empty() || stages->back() != st)) stages->push_back(st);
    }
    const std::string status = j.value("status", "");
    if (status == "done" || status == "failed" || status == "cancelled") return j;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return json();
}

TEST(Jobs, AJobEndsWithTheSameBytesAsTheSynchronousRoute) {
  ServerProcess s({"--workers=1", "--job_workers=1", "--cache_bytes=0"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto c = s.client(60);
  const std::string glb = tableGlb();
  const std::string q = "?size=64,128&format=png,svg";
  auto created = c->Post("/v1/jobs" + q, glb, "model/gltf-binary");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 202) << created->body;
  const std::string location = created->get_header_value("Location");
  ASSERT_EQ(location.rfind("/v1/jobs/", 0), 0u) << location;
  auto j = waitForEnd(*c, location);
  ASSERT_EQ(j.value("status", ""), "done") << j.dump();
  EXPECT_EQ(j["progress"]["fraction"], 1.0);
  EXPECT_EQ(j.value("model_sha256", ""), sha256(glb));
  auto result = c->Get(location + "/result");
  ASSERT_TRUE(result);
  ASSERT_EQ(result->status, 200);
  auto sync = c->Post("/v1/thumbnails" + q, glb, "model/gltf-binary");
  ASSERT_TRUE(sync);
  ASSERT_EQ(sync->status, 200);
  EXPECT_EQ(result->get_header_value("ETag"), sync->get_header_value("ETag"));
  // multipart/mixed boundaries are random per response: compare the parts.
  auto parts = [](const httplib::Result& r) {
    const std::string ct = r->get_header_value("Content-Type");
    const std::string b = "--" + ct.substr(ct.find("boundary=") + 9);
    std::vector<std::string> out;
    for (size_t at = r->body.find(b); at != std::string::npos;) {
      const size_t next = r->body.find(b, at + b.size());
      if (next == std::string::npos) break;
      out.push_back(r->body.substr(r->body.find("\r\n\r\n", at) + 4, next - r->body.find("\r\n\r\n", at) - 6));
      at = next;
    }
    return out;
  };
  EXPECT_EQ(parts(result), parts(sync));
  EXPECT_EQ(parts(result).size(), 4u);
  auto not_modified = c->Get(location + "/result", {{"If-None-Match", result->get_header_value("ETag")}});
  ASSERT_TRUE(not_modified);
  EXPECT_EQ(not_modified->status, 304);
}

TEST(Jobs, ProgressFailureCancellationAndExpiry) {
  // The TTL must outlast the polls between a job's end and the next check (slow under sanitizers).
  const int ttl_ms = 1500 * slowdown();
  ServerProcess s({"--workers=1", "--job_workers=1", "--cache_bytes=0", "--job_ttl_ms=" + std::to_string(ttl_ms),
                   "--resolution=4096", "--max_internal_side=4096"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto c = s.client(60);
  // A heavy job reports its stages as they complete.
  auto heavy = c->Post("/v1/jobs?size=1024", heavyGlb(), "model/gltf-binary");
  ASSERT_TRUE(heavy);
  ASSERT_EQ(heavy->status, 202);
  std::vector<std::string> stages;
  auto j = waitForEnd(*c, heavy->get_header_value("Location"), &stages);
  EXPECT_EQ(j.value("status", ""), "done") << j.dump();
  std::string seen;
  for (const auto& st : stages) seen += st + " ";
  std::printf("job stages seen while polling: %s\n", seen.c_str());
  EXPECT_GE(stages.size(), 2u) << seen;

  // A malformed model fails with the synchronous route's problem.
  auto bad = c->Post("/v1/jobs?size=32", std::string("glTF\x02\0\0\0junk", 12), "model/gltf-binary");
  ASSERT_TRUE(bad);
  ASSERT_EQ(bad->status, 202);
  j = waitForEnd(*c, bad->get_header_value("Location"));
  EXPECT_EQ(j.value("status", ""), "failed");
  EXPECT_EQ(j.value("problem", json::object()).value("code", ""), "malformed_model") << j.dump();
  auto bad_result = c->Get(bad->get_header_value("Location") + "/result");
  ASSERT_TRUE(bad_result);
  EXPECT_EQ(bad_result->status, 400);

  // A running job is cancelled by DELETE and its result is gone (410).
  auto slow = c->Post("/v1/jobs?size=1024&azimuth=80", heavyGlb(), "model/gltf-binary");
  ASSERT_TRUE(slow);
  const std::string loc = slow->get_header_value("Location");
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  auto del = c->Delete(loc);
  ASSERT_TRUE(del);
  EXPECT_EQ(del->status, 202) << del->body;
  j = waitForEnd(*c, loc);
  EXPECT_EQ(j.value("status", ""), "cancelled") << j.dump();
  auto gone = c->Get(loc + "/result");
  ASSERT_TRUE(gone);
  EXPECT_EQ(gone->status, 410);
  // DELETE of an ended job removes its record.
  auto removed = c->Delete(loc);
  ASSERT_TRUE(removed);
  EXPECT_EQ(removed->status, 204);
  auto after = c->Get(loc);
  ASSERT_TRUE(after);
  EXPECT_EQ(after->status, 404);

  // Records expire job_ttl_ms after they end.
  std::this_thread::sleep_for(std::chrono::milliseconds(ttl_ms + 200));
  c = s.client(60);  // the server closed the idle keep-alive connection meanwhile (keep_alive_ms)
  auto expired = c->Get(heavy->get_header_value("Location"));
  ASSERT_TRUE(expired) << s.log();
  EXPECT_EQ(expired->status, 404);
  EXPECT_EQ(json::parse(expired->body, nullptr, false).value("code", ""), "job_not_found");
  auto unknown = c->Get("/v1/jobs/000000000000000000000000");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 404);
}

TEST(Jobs, CallbacksGoOnlyToAllowedHosts) {
  httplib::Server hook;
  std::mutex mu;
  std::vector<json> received;
  hook.Post("/hook", [&](const httplib::Request& req, httplib::Response& res) {
    std::lock_guard<std::mutex> lock(mu);
    received.push_back(json::parse(req.body, nullptr, false));
    res.status = 204;
  });
  const int hook_port = hook.bind_to_any_port("127.0.0.1");
  std::thread hook_thread([&] { hook.listen_after_bind(); });
  ServerProcess s({"--workers=1", "--callback_hosts=127.0.0.1:" + std::to_string(hook_port)});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto c = s.client(60);
  auto r = c->Post("/v1/jobs?size=32&callback=http://127.0.0.1:" + std::to_string(hook_port) + "/hook", tableGlb(),
                   "model/gltf-binary");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const std::string id = json::parse(r->body).value("id", "");
  ASSERT_TRUE(waitUntil([&] {
    std::lock_guard<std::mutex> lock(mu);
    return !received.empty();
  }, std::chrono::seconds(30 * slowdown())));
  {
    std::lock_guard<std::mutex> lock(mu);
    EXPECT_EQ(received[0].value("id", ""), id);
    EXPECT_EQ(received[0].value("status", ""), "done");
  }
  for (const std::string& bad : {"http://127.0.0.2:" + std::to_string(hook_port) + "/hook", std::string("http://169.254.169.254/"),
                                "http://user@127.0.0.1:" + std::to_string(hook_port) + "/hook", std::string("file:///etc/passwd")}) {
    auto refused = c->Post("/v1/jobs?size=32&callback=" + percentEncode(bad), tableGlb(), "model/gltf-binary");
    ASSERT_TRUE(refused);
    EXPECT_EQ(refused->status, 400) << bad;
    EXPECT_EQ(json::parse(refused->body, nullptr, false).value("code", ""), "callback_not_allowed") << bad;
  }
  hook.stop();
  hook_thread.join();
}

TEST(Models, PutOnceThenCacheableSignedGetUrls) {
  const std::string key1 = "first-signing-key-0123", key2 = "second-signing-key-4567";
  ServerProcess s({"--workers=1", "--url_signing_keys=" + key1 + "," + key2});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto c = s.client(60);
  const std::string glb = tableGlb();
  const std::string sha = sha256(glb);
  auto wrong = c->Put("/v1/models/" + std::string(64, '0'), glb, "model/gltf-binary");
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 400);
  EXPECT_EQ(json::parse(wrong->body, nullptr, false).value("code", ""), "hash_mismatch");
  auto put = c->Put("/v1/models/" + sha, glb, "model/gltf-binary");
  ASSERT_TRUE(put);
  EXPECT_EQ(put->status, 201) << put->body;
  auto again = c->Put("/v1/models/" + sha, glb, "model/gltf-binary");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200) << "PUT is idempotent";
  auto meta = c->Get("/v1/models/" + sha);
  ASSERT_TRUE(meta);
  EXPECT_EQ(meta->status, 200);

  const std::string path = "/v1/models/" + sha + "/thumbnail.png";
  auto unsigned_get = c->Get(path + "?size=64");
  ASSERT_TRUE(unsigned_get);
  EXPECT_EQ(unsigned_get->status, 403);
  EXPECT_EQ(json::parse(unsigned_get->body, nullptr, false).value("code", ""), "signature_required");
  const std::string sig1 = sign(key1, path, {{"size", "64"}, {"invert", "true"}});
  auto got = c->Get(path + "?size=64&invert=true&sig=" + sig1);
  ASSERT_TRUE(got);
  ASSERT_EQ(got->status, 200) << got->body;
  EXPECT_EQ(got->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(got->get_header_value("Cache-Control"), "public, max-age=31536000, immutable");
  // The same picture as POST /v1/thumbnails of the same bytes and parameters, under the same ETag.
  auto post = c->Post("/v1/thumbnails?size=64&invert=true&format=png", glb, "model/gltf-binary");
  ASSERT_TRUE(post);
  EXPECT_EQ(got->body, post->body);
  EXPECT_EQ(got->get_header_value("ETag"), post->get_header_value("ETag"));
  // Parameter order does not matter; the second (rotation) key verifies too.
  auto reordered = c->Get(path + "?invert=true&size=64&sig=" + sign(key2, path, {{"invert", "true"}, {"size", "64"}}));
  ASSERT_TRUE(reordered);
  EXPECT_EQ(reordered->status, 200);
  auto cond = c->Get(path + "?size=64&invert=true&sig=" + sig1, {{"If-None-Match", got->get_header_value("ETag")}});
  ASSERT_TRUE(cond);
  EXPECT_EQ(cond->status, 304);
  // A changed parameter, path or key is refused.
  for (const std::string& bad : {path + "?size=128&invert=true&sig=" + sig1,
                                 "/v1/models/" + sha + "/thumbnail.svg?size=64&invert=true&sig=" + sig1,
                                 path + "?size=64&invert=true&sig=" + sign("not-a-configured-key!", path, {{"size", "64"}, {"invert", "true"}})}) {
    auto r = c->Get(bad);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 403) << bad;
  }
  const std::string svg = "/v1/models/" + sha + "/thumbnail.svg";
  auto s_svg = c->Get(svg + "?size=64&sig=" + sign(key1, svg, {{"size", "64"}}));
  ASSERT_TRUE(s_svg);
  EXPECT_EQ(s_svg->status, 200);
  EXPECT_EQ(s_svg->get_header_value("Content-Type"), "image/svg+xml");
  auto missing = c->Get("/v1/models/" + std::string(64, 'a') + "/thumbnail.png?size=64&sig=" +
                        sign(key1, "/v1/models/" + std::string(64, 'a') + "/thumbnail.png", {{"size", "64"}}));
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
}

TEST(Models, WithoutSigningKeysTheUrlNeedsNoSignature) {
  ServerProcess s({"--workers=1"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto c = s.client(60);
  const std::string glb = tableGlb();
  const std::string sha = sha256(glb);
  ASSERT_EQ(c->Put("/v1/models/" + sha, glb, "model/gltf-binary")->status, 201);
  auto r = c->Get("/v1/models/" + sha + "/thumbnail.png?size=48");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  auto head = c->Head("/v1/models/" + sha + "/thumbnail.png?size=48");
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 200);
  EXPECT_EQ(head->get_header_value("ETag"), r->get_header_value("ETag"));
  auto fmt = c->Get("/v1/models/" + sha + "/thumbnail.png?size=48&format=svg");
  ASSERT_TRUE(fmt);
  EXPECT_EQ(fmt->status, 400);
}

}  // namespace
}  // namespace bwthumb::test
