// SPDX-License-Identifier: GPL-3.0-or-later
// Faults: jobs that hit a limit, a deadline or malformed input must free what they allocated and
// leave the workers usable. Runs FAULT_JOBS failing jobs (default 300; scripts/faults.sh
// runs thousands) against the real server, then checks RSS against its level after warm-up and
// that a known-good request still gets byte-identical answers. Also: SIGTERM during load loses no
// request the server had accepted.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <thread>

#include "scenes.h"
#include "server_process.h"
#include "synthetic_gltf.h"

namespace bwthumb::test {
namespace {

using nlohmann::json;

std::string toString(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

// Not BWTHUMB_*: the server refuses unknown BWTHUMB_ variables in its environment.
int jobCount() {
  const char* e = std::getenv("FAULT_JOBS");
  return e ? std::max(1, std::atoi(e)) : 300;
}

// Lets the allocator settle (glibc keeps freed arenas) and reads RSS in MiB.
double rssMib(const ServerProcess& s, const char* field = "VmRSS:") { return s.rssKib(field) / 1024.0; }

struct Job {
  std::string query, body, content_type, code;
  int status;
};

TEST(Faults, ThousandsOfFailingJobsFreeTheirMemoryAndLeaveWorkersUsable) {
  // max_triangles is above the good model's and below the big one's.
  ServerProcess s({"--workers=2", "--queue=64", "--max_triangles=1000", "--cache_bytes=0"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  const std::string good = toString(writeGltf(boxOnBox(), {}).model);
  const std::string big = toString(writeGltf(wheels(64), {}).model);  // over max_triangles
  const GltfFile draco = writeGltf(table(), {.encoding = GltfEncoding::kDraco});
  std::string broken_bin = toString(draco.resources.at("scene.bin"));
  broken_bin.resize(broken_bin.size() / 3);
  const std::vector<Job> failing{
      {"?size=64", big, "model/gltf-binary", "too_many_triangles", 422},
      {"?size=64", good.substr(0, good.size() / 2), "model/gltf-binary", "malformed_model", 400},
      {"?size=64", "{\"asset\":{\"version\":\"2.0\"},\"buffers\":[{\"byteLength\":1e15}]}", "model/gltf+json",
       "malformed_model", 400},
      {"?size=64&resolution=99999", good, "model/gltf-binary", "invalid_parameter", 400},
      {"?size=64", toString(draco.model), "model/gltf+json", "missing_resource", 400},
  };
  auto c = s.client(60);
  auto first = c->Post("/v1/thumbnails?size=64", good, "model/gltf-binary");
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 200) << first->body;
  // Warm-up: one round of every failure, so lazily grown pools count as the baseline.
  for (int i = 0; i < 20; ++i)
    for (const auto& j : failing) (void)c->Post("/v1/thumbnails" + j.query, j.body, j.content_type);
  const double rss_before = rssMib(s);
  const int n = jobCount();
  int wrong = 0;
  for (int i = 0; i < n; ++i) {
    const Job& j = failing[static_cast<size_t>(i) % failing.size()];
    auto r = c->Post("/v1/thumbnails" + j.query, j.body, j.content_type);
    if (!r || r->status != j.status || json::parse(r->body, nullptr, false).value("code", "") != j.code) {
      if (++wrong < 5) ADD_FAILURE() << "job " << i << " (" << j.code << "): " << (r ? r->body : "no response");
    }
  }
  const double rss_after = rssMib(s), peak = rssMib(s, "VmHWM:");
  auto again = c->Post("/v1/thumbnails?size=64", good, "model/gltf-binary");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200);
  EXPECT_EQ(again->body, first->body) << "a good request's answer changed after the failing jobs";
  std::printf("faults: %d failing jobs, %d wrong answers; RSS %.1f MiB before, %.1f MiB after (peak %.1f)\n", n,
              wrong, rss_before, rss_after, peak);
  EXPECT_EQ(wrong, 0);
  // Leak bound: a 1-KiB-per-job leak over 300 jobs is only 0.3 MiB, so the bound is relative to
  // the count as well as absolute: at most 16 MiB + 8 KiB per job of growth. Under a sanitizer
  // the RSS is mostly the runtime's own memory, which grows with the requests served (TSan's event
  // trace and shadow, ASan's quarantine; docs/reliability.md), so the bound holds only without one;
  // there LeakSanitizer checks the heap at the exit below instead (ASan build).
  if (!kSanitized) {
    EXPECT_LT(rss_after - rss_before, 16.0 + n * 8.0 / 1024) << "RSS grew over the failing jobs";
  }
  // A clean exit: status 0, and under a sanitizer no report (leak, race) at shutdown.
  s.signal(SIGTERM);
  EXPECT_EQ(s.wait(std::chrono::seconds(30 * slowdown())), 0) << s.log();
}

// Waits until the server reports no queued or running job; returns the seconds waited.
double waitIdle(const ServerProcess& s, int timeout_s = 120) {
  auto c = s.client(10);
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(timeout_s)) {
    auto m = c->Get("/metrics");
    if (!m) break;  // the server is gone: the caller's checks fail at once, with its log
    if (m->body.find("\nbwthumb_inflight_jobs 0\n") != std::string::npos &&
        m->body.find("\nbwthumb_queue_depth 0\n") != std::string::npos)
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A job whose deadline passes is answered 504; its worker is used again once the job notices the
// deadline (between stages, or at a stage's coarse check). The test measures how long a worker
// stays busy after the 504 (docs/reliability.md), and that RSS returns to its level after the
// first such job.
TEST(Faults, DeadlineExceededJobsLeaveWorkersUsable) {
  ServerProcess s({"--workers=1", "--queue=4", "--deadline_ms=40", "--resolution=4096", "--max_internal_side=4096",
                   "--cache_bytes=0"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  const std::string heavy = toString(writeGltf(wheels(8), {}).model);
  auto c = s.client(60);
  const int n = std::max(5, jobCount() / 30);
  int deadline = 0, other = 0;
  double busy_after = 0, busy_max = 0, rss_first = 0;
  for (int i = 0; i < n; ++i) {
    auto r = c->Post("/v1/thumbnails?size=1024&azimuth=" + std::to_string(i), heavy, "model/gltf-binary");
    if (r && r->status == 504) ++deadline;
    else if (other++ < 3)
      std::printf("unexpected: %s\n", r ? (std::to_string(r->status) + " " + r->body.substr(0, 200)).c_str()
                                         : httplib::to_string(r.error()).c_str());
    const double w = waitIdle(s);
    busy_after += w;
    busy_max = std::max(busy_max, w);
    if (i == 0) rss_first = rssMib(s);
  }
  const double rss_end = rssMib(s);
  std::printf("deadline faults: %d jobs, %d answered 504, %d other; worker busy after the 504: mean %.2f s, max %.2f s;"
              " RSS after first %.1f MiB, after last %.1f MiB\n",
              n, deadline, other, busy_after / n, busy_max, rss_first, rss_end);
  EXPECT_EQ(deadline, n) << s.log();
  EXPECT_EQ(other, 0);
  // Under a sanitizer RSS is mostly the sanitizer's own memory (ASan keeps up to 256 MiB of freed
  // blocks in quarantine); leaks are LeakSanitizer's job at the clean exit there.
  if (!kSanitized) {
    EXPECT_LT(rss_end - rss_first, 64.0) << "RSS grew over deadline-exceeded jobs";
  }
  auto h = c->Get("/readyz");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200) << h->body;
  auto bad = c->Post("/v1/thumbnails?size=32", std::string("glTF"), "model/gltf-binary");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400) << bad->body;
}

// Clients keep posting; SIGTERM arrives mid-load. Every request the server took (it answered, or
// the connection was open with the request sent) gets a 200 or a 503; none is cut off.
TEST(Faults, SigtermDuringLoadLosesNoAcceptedRequest) {
  ServerProcess s({"--workers=2", "--queue=4", "--drain_ms=1500", "--cache_bytes=0"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  const std::string body = toString(writeGltf(table(), {}).model);
  std::atomic<bool> stop{false};
  std::atomic<int> ok{0}, busy{0}, lost{0}, refused{0};
  std::vector<std::thread> clients;
  for (int i = 0; i < 8; ++i)
    clients.emplace_back([&, i] {
      for (int k = 0; !stop; ++k) {
        auto c = s.client(60);
        // Distinct views so the cache cannot answer; azimuth must stay within [-360, 360].
        const int azimuth = (i * 40 + k) % 360;
        auto r = c->Post("/v1/thumbnails?size=64&azimuth=" + std::to_string(azimuth), body, "model/gltf-binary");
        if (r && r->status == 200) ok++;
        else if (r && r->status == 503) {
          busy++;
          std::this_thread::sleep_for(std::chrono::milliseconds(100));  // Retry-After, shortened
        }
        else if (!r && r.error() == httplib::Error::Connection) refused++;  // listener already closed
        else if (lost++ < 3)
          std::printf("lost: %s\n", r ? (std::to_string(r->status) + " " + r->body.substr(0, 200)).c_str()
                                       : httplib::to_string(r.error()).c_str());
      }
    });
  std::this_thread::sleep_for(std::chrono::seconds(2));
  s.signal(SIGTERM);
  // Clients stop sending new requests during the drain window (as a load balancer would, seeing
  // /readyz turn 503); whatever they already sent must be answered.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  stop = true;
  for (auto& t : clients) t.join();
  const int rc = s.wait(std::chrono::seconds(60));
  std::printf("sigterm under load: %d ok, %d busy, %d refused, %d lost; exit %d\n", ok.load(), busy.load(),
              refused.load(), lost.load(), rc);
  EXPECT_EQ(rc, 0) << s.log();
  EXPECT_GT(ok.load(), 0);
  EXPECT_EQ(lost.load(), 0);
}

}  // namespace
}  // namespace bwthumb::test
