// SPDX-License-Identifier: GPL-3.0-or-later
// The shared store (redis_url): address parsing, the serialized forms, the local-only behaviour of
// an unreachable store, and (with a real redis-server on loopback; skipped without one) the two
// cache levels, the shared model index, the TTL and size cap, an outage and the reconnect.
// tests/deploy/shared_redis.py runs the same across three server processes (and the hand-back at SIGTERM).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <functional>
#include <string>
#include <thread>

#include "bwthumb/api/params.h"
#include "config.h"
#include "jobs.h"
#include "model_store.h"
#include "result_cache.h"
#include "shared_store.h"

namespace bwthumb::server {
namespace {

int freePort() {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

SharedStoreOptions optionsFor(int port) {
  SharedStoreOptions o;
  o.address.host = "127.0.0.1";
  o.address.port = port;
  o.timeout = std::chrono::milliseconds(250);
  o.retry = std::chrono::milliseconds(100);
  o.prefix = "bwtest" + std::to_string(::getpid());
  return o;
}

std::shared_ptr<const CachedResponse> response(const std::string& body) {
  return std::make_shared<const CachedResponse>(CachedResponse{"image/png", body, {{"X-Bwthumb-Warnings", "w"}}});
}

// A redis-server child on a free loopback port, without persistence.
class RedisChild {
 public:
  explicit RedisChild(int port) : port_(port) {}
  ~RedisChild() { kill(); }
  static bool available() { return ::access("/usr/bin/redis-server", X_OK) == 0; }
  bool start() {
    pid_ = ::fork();
    if (pid_ == 0) {
      const int null_fd = ::open("/dev/null", O_WRONLY);  // its log is not the test's output
      if (null_fd >= 0) {
        ::dup2(null_fd, 1);
        ::dup2(null_fd, 2);
      }
      const std::string port = std::to_string(port_);
      ::execl("/usr/bin/redis-server", "redis-server", "--port", port.c_str(), "--bind", "127.0.0.1", "--save", "",
              "--appendonly", "no", "--dir", "/tmp", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    for (int i = 0; i < 200; ++i) {  // up to 10 s for it to accept connections
      SharedStore probe(optionsFor(port_));
      if (probe.up()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }
  void kill() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
      pid_ = -1;
    }
  }

 private:
  int port_;
  pid_t pid_ = -1;
};

bool waitFor(const std::function<bool()>& cond, std::chrono::seconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (cond()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return cond();
}

TEST(SharedStore, RedisUrlsAreValidatedAtStartUp) {
  auto a = parseRedisUrl("redis://cache.internal:6380/2");
  ASSERT_TRUE(a);
  EXPECT_EQ(a->host, "cache.internal");
  EXPECT_EQ(a->port, 6380);
  EXPECT_EQ(a->db, 2);
  auto v6 = parseRedisUrl("redis://[::1]");
  ASSERT_TRUE(v6);
  EXPECT_EQ(v6->host, "::1");
  EXPECT_EQ(v6->port, 6379);
  for (const char* bad : {"", "http://x", "redis://", "redis://h:0", "redis://h:70000", "redis://h/16", "redis://h/x",
                          "redis://user:pw@h"})
    EXPECT_FALSE(parseRedisUrl(bad)) << bad;
  ServerConfig c;
  auto refused = applyConfigValue(&c, "redis_url", "redis://h:99999");
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().public_message.find("redis_url"), std::string::npos);
  EXPECT_TRUE(applyConfigValue(&c, "redis_url", "redis://127.0.0.1:6379"));
  EXPECT_FALSE(applyConfigValue(&c, "redis_prefix", "a b"));
  EXPECT_FALSE(applyConfigValue(&c, "redis_timeout_ms", "0"));
}

TEST(SharedStore, CachedResponsesRoundTripAndDamagedOnesAreRefused) {
  CachedResponse r{"image/svg+xml", std::string("<svg>\0</svg>", 12), {{"Content-Encoding", "gzip"}, {"A", ""}}};
  const std::string bytes = serializeResponse(r);
  auto back = parseCachedResponse(bytes);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->content_type, r.content_type);
  EXPECT_EQ(back->body, r.body);
  EXPECT_EQ(back->headers, r.headers);
  for (size_t cut = 0; cut < bytes.size(); ++cut) EXPECT_FALSE(parseCachedResponse(bytes.substr(0, cut))) << cut;
  EXPECT_FALSE(parseCachedResponse(bytes + "x"));
  EXPECT_FALSE(parseCachedResponse("BWMODEL1" + bytes.substr(7)));
}

TEST(SharedStore, AJobsQueryParsesBackToItsParameters) {
  auto params = api::parseRenderParams({{"size", "64"}, {"invert", "true"}});
  ASSERT_TRUE(params);
  params->formats.push_back(engine::Format::kSvg);  // negotiated from Accept
  params->resolution = 640;                         // the server's default applied
  auto again = api::parseRenderParams(effectiveQuery({{"size", "64"}, {"invert", "true"}}, *params));
  ASSERT_TRUE(again);
  EXPECT_EQ(api::canonicalParams(*again), api::canonicalParams(*params));
}

TEST(SharedStore, AnUnreachableStoreIsDownAndEveryLevelStaysLocal) {
  SharedStore store(optionsFor(freePort()));  // nothing listens there
  EXPECT_FALSE(store.up());
  EXPECT_FALSE(store.command({"PING"}));
  EXPECT_NE(store.metricsText().find("bwthumb_shared_store_up 0"), std::string::npos);
  ResultCache cache(1 << 20, &store);
  cache.put("k", response("body"));
  CacheLevel level = CacheLevel::kShared;
  ASSERT_TRUE(cache.get("k", &level));
  EXPECT_EQ(level, CacheLevel::kLocal);
  EXPECT_FALSE(cache.get("other", &level));
  EXPECT_EQ(level, CacheLevel::kMiss);
  EXPECT_NE(cache.metricsText().find("bwthumb_shared_cache_total{result=\"unavailable\"} 2"), std::string::npos);
  ModelStore models("", 1 << 20, &store);
  Upload up;
  up.model = "bytes";
  ASSERT_TRUE(models.put(std::string(64, 'a'), up));
  EXPECT_TRUE(models.get(std::string(64, 'a')));
  EXPECT_FALSE(models.get(std::string(64, 'b')));
}

TEST(SharedStore, TwoInstancesShareResultsAndModelsAndSurviveAnOutage) {
  if (!RedisChild::available()) GTEST_SKIP() << "redis-server is not installed (bash scripts/install-deps.sh --tests)";
  const int port = freePort();
  RedisChild redis(port);
  ASSERT_TRUE(redis.start());
  SharedStore store_a(optionsFor(port)), store_b(optionsFor(port));
  ASSERT_TRUE(store_a.up());
  ASSERT_TRUE(store_b.up());
  SharedCacheOptions cap{std::chrono::milliseconds(60'000), 4096};
  ResultCache a(1 << 20, &store_a, cap), b(1 << 20, &store_b, cap);

  // Level 2: written by A, read by B (then held locally by B), with the TTL set.
  a.put("\"etag1\"", response("png bytes"));
  CacheLevel level = CacheLevel::kMiss;
  auto hit = b.get("\"etag1\"", &level);
  ASSERT_TRUE(hit);
  EXPECT_EQ(level, CacheLevel::kShared);
  EXPECT_EQ(hit->body, "png bytes");
  EXPECT_EQ(hit->headers, response("").get()->headers);
  ASSERT_TRUE(b.get("\"etag1\"", &level));
  EXPECT_EQ(level, CacheLevel::kLocal);
  auto ttl = store_a.command({"PTTL", store_a.key("result:\"etag1\"")});
  ASSERT_TRUE(ttl);
  EXPECT_GT(ttl->integer, 50'000);
  EXPECT_LE(ttl->integer, 60'000);
  // Above the entry cap: local only.
  a.put("\"big\"", response(std::string(8192, 'x')));
  EXPECT_FALSE(b.get("\"big\"", &level));
  EXPECT_TRUE(a.get("\"big\"", &level));

  // Models: PUT through A's store, found by B's.
  ModelStore models_a("", 1 << 20, &store_a), models_b("", 1 << 20, &store_b);
  Upload up;
  up.model = "glTF model bytes";
  up.resources["tex.png"] = "texture";
  const std::string sha(64, 'c');
  ASSERT_TRUE(models_a.put(sha, up));
  auto got = models_b.get(sha);
  ASSERT_TRUE(got);
  EXPECT_EQ(got->model, up.model);
  EXPECT_EQ(got->resources, up.resources);
  EXPECT_EQ(models_b.sharedHits(), 1u);

  // Outage: the first failing command marks the store down; everything stays local, no waiting.
  redis.kill();
  EXPECT_FALSE(store_a.command({"PING"}));
  EXPECT_FALSE(store_a.up());
  a.put("\"etag2\"", response("during the outage"));
  ASSERT_TRUE(a.get("\"etag2\"", &level));
  EXPECT_EQ(level, CacheLevel::kLocal);
  EXPECT_FALSE(b.get("\"etag2\"", &level));  // B finds it down too (or its own command fails)
  EXPECT_FALSE(store_b.up());
  EXPECT_NE(store_a.metricsText().find("bwthumb_shared_store_outages_total 1"), std::string::npos);

  // Back: both reconnect in the background and sharing resumes.
  ASSERT_TRUE(redis.start());
  EXPECT_TRUE(waitFor([&] { return store_a.up() && store_b.up(); }, std::chrono::seconds(10)));
  a.put("\"etag3\"", response("after"));
  ASSERT_TRUE(b.get("\"etag3\"", &level));
  EXPECT_EQ(level, CacheLevel::kShared);
  EXPECT_NE(store_b.metricsText().find("bwthumb_shared_store_reconnects_total 1"), std::string::npos);
}

}  // namespace
}  // namespace bwthumb::server
