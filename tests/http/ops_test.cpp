// SPDX-License-Identifier: GPL-3.0-or-later
// Operations: process and build metrics, liveness, and SIGHUP reloading the options that can change
// while serving (docs/deploy.md, "Operations").
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "scenes.h"
#include "server_process.h"
#include "synthetic_gltf.h"

namespace bwthumb::test {
namespace {

std::string boxGlb() {
  auto f = writeGltf(boxOnBox(), {});
  return std::string(f.model.begin(), f.model.end());
}

TEST(Ops, MetricsCarryTheBuildAndTheProcess) {
  ServerProcess s({"--workers=1"});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto m = httplib::Client("127.0.0.1", s.adminPort()).Get("/metrics");
  ASSERT_TRUE(m);
  for (const char* name : {"bwthumb_build_info{version=\"bwthumb/0.1.0\"", "process_resident_memory_bytes ",
                           "process_cpu_seconds_total ", "process_open_fds ", "process_start_time_seconds ",
                           "bwthumb_jobs{status=\"queued\"} 0", "bwthumb_connections{state=\"open\"}"})
    EXPECT_NE(m->body.find(name), std::string::npos) << name;
  const auto at = m->body.find("\nprocess_resident_memory_bytes ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_GT(std::atol(m->body.c_str() + at + 31), 1 << 20);
  auto h = s.client()->Get("/healthz");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
}

TEST(Ops, SighupReloadsKeysWithoutARestart) {
  const std::string path = ::testing::TempDir() + "bwthumb-reload-" + std::to_string(getpid()) + ".json";
  const std::string key1 = "the-first-api-key-0001", key2 = "the-second-api-key-0002";
  auto write = [&](const std::string& key, int workers) {
    std::ofstream(path) << nlohmann::json{{"api_keys", {key}}, {"workers", workers}}.dump();
  };
  write(key1, 1);
  ServerProcess s({"--config=" + path});
  ASSERT_TRUE(s.ok()) << s.startLog();
  auto c = s.client();
  auto post = [&](const std::string& key) {
    auto r = c->Post("/v1/thumbnails?size=32", {{"Authorization", "Bearer " + key}}, boxGlb(), "model/gltf-binary");
    return r ? r->status : -1;
  };
  EXPECT_EQ(post(key1), 200);
  EXPECT_EQ(post(key2), 401);
  write(key2, 2);
  s.signal(SIGHUP);
  ASSERT_TRUE(waitUntil([&] { return s.log().find("SIGHUP: reloaded") != std::string::npos; }, std::chrono::seconds(10)))
      << s.log();
  EXPECT_NE(s.log().find("needing a restart: workers"), std::string::npos) << s.log();
  EXPECT_EQ(post(key2), 200);
  EXPECT_EQ(post(key1), 401);
  // A broken file keeps the running configuration.
  std::ofstream(path) << "{ not json";
  s.signal(SIGHUP);
  ASSERT_TRUE(waitUntil([&] { return s.log().find("config not reloaded") != std::string::npos; }, std::chrono::seconds(10)));
  EXPECT_EQ(post(key2), 200);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace bwthumb::test
