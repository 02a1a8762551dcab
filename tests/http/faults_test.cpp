// SPDX-License-Identifier: GPL-3.0-or-later
// Faults: jobs that hit a limit, a deadline or malformed input must free what they allocated and
// leave the workers usable. Runs BWTHUMB_FAULT_JOBS failing jobs (default 300; scripts/faults.sh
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

int jobCount() {
  const char* e = std::getenv("BWTHUMB_FAULT_JOBS");
  return e ? std::max(1, std::atoi(e)) : 300;
}

// Lets the allocator settle (glibc keeps freed arenas) and reads RSS in MiB.
double rssMib(const ServerProcess& s, const char* field = "VmRSS:") { return s.rssKib(field) / 1024.0; }

struct Job {
  std::string query, body, content_type, code;
  int status;
};

TEST(Faults, ThousandsOfFailingJobsFreeTheirMemoryAndLeaveWorkersUsable) {
  // max_triangles is above the good model's and below the big one's; max_decoded_bytes lets the good
  // model through and stops the 10x-instanced one.
  ServerProcess s({"--workers=2", "--queue=64", "--max_triangles=60000", "--cache_bytes=0"});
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
  // the count as well as absolute: at most 16 MiB + 8 KiB per job of growth.
  EXPECT_LT(rss_after - rss_before, 16.0 + n * 8.0 / 1024) << "RSS grew over the failing jobs";
}

TEST(Faults, DeadlineExceededJobsLeaveWorkersUsable) {
  ServerProcess s({"--workers=1", "--queue=4", "--deadline_ms=40", "--resolution=4096", "--max_internal_side=4096",
                   "--cache_bytes=0"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  const std::string heavy = toString(writeGltf(wheels(8), {}).model);
  auto c = s.client(60);
  const int n = std::max(10, jobCount() / 10);
  int deadline = 0, other = 0;
  const double rss_start = rssMib(s);
  for (int i = 0; i < n; ++i) {
    auto r = c->Post("/v1/thumbnails?size=1024&azimuth=" + std::to_string(i), heavy, "model/gltf-binary");
    if (r && r->status == 504) ++deadline;
    else if (!(r && (r->status == 503 || r->status == 200))) ++other;
  }
  const double rss_end = rssMib(s);
  std::printf("deadline faults: %d jobs, %d answered 504, %d unexpected; RSS %.1f -> %.1f MiB\n", n, deadline, other,
              rss_start, rss_end);
  EXPECT_GE(deadline, n / 2);
  EXPECT_EQ(other, 0);
  // The worker is free again: a cheap request with no deadline pressure is answered (not 503).
  std::this_thread::sleep_for(std::chrono::seconds(2));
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
        auto r = c->Post("/v1/thumbnails?size=64&azimuth=" + std::to_string(i * 40 + k), body, "model/gltf-binary");
        if (r && r->status == 200) ok++;
        else if (r && r->status == 503) busy++;
        else if (!r && r.error() == httplib::Error::Connection) refused++;  // listener already closed
        else lost++;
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
  EXPECT_EQ(rc, 0);
  EXPECT_GT(ok.load(), 0);
  EXPECT_EQ(lost.load(), 0);
}

}  // namespace
}  // namespace bwthumb::test
