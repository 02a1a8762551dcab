// SPDX-License-Identifier: GPL-3.0-or-later
// Server configuration: config/bwthumb.json equals the embedded defaults; env and flags override;
// bad values are refused with a message naming the option.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "config.h"

namespace bwthumb::server {
namespace {

std::string configFile() { return std::string(BWTHUMB_SOURCE_DIR) + "/config/bwthumb.json"; }

engine::Result<ServerConfig> load(std::vector<std::string> args, std::vector<std::string> env = {}) {
  std::vector<char*> argv{const_cast<char*>("bwthumb-server")};
  for (auto& a : args) argv.push_back(a.data());
  std::vector<char*> envp;
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  return loadConfig(static_cast<int>(argv.size()), argv.data(), envp.data());
}

TEST(Config, FileDocumentsEveryKeyWithTheEmbeddedDefault) {
  std::ifstream in(configFile());
  auto j = nlohmann::json::parse(in);
  std::set<std::string> keys;
  for (const auto& [k, v] : j.items())
    if (k[0] != '_') keys.insert(k);
  EXPECT_EQ(keys, std::set<std::string>(configKeys().begin(), configKeys().end()));
  auto from_file = load({"--config=" + configFile()});
  ASSERT_TRUE(from_file.ok()) << from_file.error().public_message;
  const ServerConfig d;
  const ServerConfig& f = *from_file;
  EXPECT_EQ(f.host, d.host);
  EXPECT_EQ(f.port, d.port);
  EXPECT_EQ(f.workers, d.workers);
  EXPECT_EQ(f.queue, d.queue);
  EXPECT_EQ(f.http_threads, d.http_threads);
  EXPECT_EQ(f.deadline_ms, d.deadline_ms);
  EXPECT_EQ(f.max_body_bytes, d.max_body_bytes);
  EXPECT_EQ(f.max_parts, d.max_parts);
  EXPECT_EQ(f.read_timeout_ms, d.read_timeout_ms);
  EXPECT_EQ(f.write_timeout_ms, d.write_timeout_ms);
  EXPECT_EQ(f.body_timeout_ms, d.body_timeout_ms);
  EXPECT_EQ(f.cache_bytes, d.cache_bytes);
  EXPECT_EQ(f.drain_ms, d.drain_ms);
  EXPECT_EQ(f.resolution, d.resolution);
  EXPECT_EQ(f.render_threads, d.render_threads);
  EXPECT_EQ(f.api_keys, d.api_keys);
  EXPECT_EQ(f.log_requests, d.log_requests);
  EXPECT_EQ(f.limits.max_input_bytes, d.limits.max_input_bytes);
  EXPECT_EQ(f.limits.max_triangles, d.limits.max_triangles);
  EXPECT_EQ(f.limits.max_nodes, d.limits.max_nodes);
  EXPECT_EQ(f.limits.max_decoded_bytes, d.limits.max_decoded_bytes);
  EXPECT_EQ(f.limits.max_internal_side, d.limits.max_internal_side);
  EXPECT_EQ(f.limits.max_output_side, d.limits.max_output_side);
  EXPECT_EQ(f.limits.max_outputs, d.limits.max_outputs);
  EXPECT_EQ(f.limits.max_fill_voxels, d.limits.max_fill_voxels);
  EXPECT_EQ(f.limits.max_fill_triangles, d.limits.max_fill_triangles);
  EXPECT_EQ(f.limits.max_fill_bytes, d.limits.max_fill_bytes);
}

TEST(Config, EnvironmentThenFlagsOverride) {
  auto c = load({"--queue=3"}, {"BWTHUMB_QUEUE=7", "BWTHUMB_WORKERS=2", "HOME=/root"});
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->queue, 3u);    // flag beats environment
  EXPECT_EQ(c->workers, 2u);  // environment beats default
}

TEST(Config, BadValuesNameTheOption) {
  for (auto [args, env, name] :
       std::vector<std::tuple<std::vector<std::string>, std::vector<std::string>, std::string>>{
           {{"--port=70000"}, {}, "port"},
           {{"--deadline_ms=abc"}, {}, "deadline_ms"},
           {{"--nonsense=1"}, {}, "nonsense"},
           {{}, {"BWTHUMB_MAX_TRIANGLES=0"}, "max_triangles"},
           {{"--api_keys=short"}, {}, "api_keys"},
           {{"--resolution=8000"}, {}, "resolution"}}) {
    auto c = load(args, env);
    ASSERT_FALSE(c.ok()) << name;
    EXPECT_NE(c.error().public_message.find(name), std::string::npos) << c.error().public_message;
  }
}

}  // namespace
}  // namespace bwthumb::server
