// SPDX-License-Identifier: GPL-3.0-or-later
#include "config.h"

#include <algorithm>
#include <charconv>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "shared_store.h"

namespace bwthumb::server {

using engine::ErrorCode;
using engine::makeError;

unsigned ServerConfig::effectiveWorkers() const {
  return workers ? workers : std::max(1u, std::thread::hardware_concurrency());
}

const std::vector<std::string>& configKeys() {
  static const std::vector<std::string> kKeys{
      "host",          "port",           "workers",           "queue",
      "http_threads",  "deadline_ms",    "max_body_bytes",    "max_parts",
      "read_timeout_ms", "write_timeout_ms", "body_timeout_ms", "cache_bytes", "prepared_cache_bytes",
      "drain_ms",      "resolution",     "render_threads",    "api_keys",
      "log_requests",  "max_input_bytes", "max_triangles",    "max_nodes",
      "max_decoded_bytes", "max_internal_side", "max_output_side", "max_outputs",
      "max_fill_voxels", "max_fill_triangles", "max_fill_bytes",
      "header_timeout_ms", "keep_alive_ms", "linger_ms", "max_connections", "max_header_bytes",
      "max_headers",   "admin_port",     "admin_threads",     "cors_origins",
      "idle_trim_ms",  "malloc_arenas",  "playground",
      "job_workers",   "job_queue",      "max_jobs",          "job_ttl_ms",
      "job_deadline_ms", "callback_hosts", "model_dir",       "model_store_bytes",
      "url_signing_keys", "redis_url",  "redis_prefix",     "redis_timeout_ms",
      "redis_cache_ttl_ms", "redis_cache_max_entry_bytes"};
  return kKeys;
}

namespace {

engine::Error bad(const std::string& key, const std::string& why) {
  return makeError(ErrorCode::kInvalidParameter, "config option '" + key + "': " + why);
}

engine::Result<uint64_t> parseUnsigned(const std::string& key, const std::string& v, uint64_t lo, uint64_t hi) {
  uint64_t x = 0;
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  if (v.empty() || ec != std::errc() || p != v.data() + v.size()) return bad(key, "'" + v + "' is not a non-negative integer");
  if (x < lo || x > hi) return bad(key, "must be within [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return x;
}

// "a,b,,c" -> {"a", "b", "c"} (empty items dropped).
std::vector<std::string> commaList(const std::string& value) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= value.size()) {
    size_t comma = value.find(',', start);
    if (comma == std::string::npos) comma = value.size();
    if (comma > start) out.push_back(value.substr(start, comma - start));
    start = comma + 1;
  }
  return out;
}

}  // namespace

engine::Status applyConfigValue(ServerConfig* c, const std::string& key, const std::string& value) {
  auto num = [&](auto* field, uint64_t lo, uint64_t hi) -> engine::Status {
    auto v = parseUnsigned(key, value, lo, hi);
    if (!v) return std::move(v).error();
    *field = static_cast<std::remove_pointer_t<decltype(field)>>(*v);
    return engine::Ok{};
  };
  constexpr uint64_t kMax = ~0ull >> 2;
  if (key == "host") {
    if (value.empty() || value.size() > 255) return bad(key, "must be a host name or address");
    c->host = value;
    return engine::Ok{};
  }
  if (key == "port") return num(&c->port, 0, 65535);
  if (key == "workers") return num(&c->workers, 0, 256);
  if (key == "queue") return num(&c->queue, 0, 100000);
  if (key == "http_threads") return num(&c->http_threads, 2, 4096);
  if (key == "deadline_ms") return num(&c->deadline_ms, 10, 3'600'000);
  if (key == "max_body_bytes") return num(&c->max_body_bytes, 1024, kMax);
  if (key == "max_parts") return num(&c->max_parts, 1, 1000);
  if (key == "read_timeout_ms") return num(&c->read_timeout_ms, 10, 3'600'000);
  if (key == "write_timeout_ms") return num(&c->write_timeout_ms, 10, 3'600'000);
  if (key == "body_timeout_ms") return num(&c->body_timeout_ms, 10, 3'600'000);
  if (key == "header_timeout_ms") return num(&c->header_timeout_ms, 100, 3'600'000);
  if (key == "keep_alive_ms") return num(&c->keep_alive_ms, 0, 3'600'000);
  if (key == "linger_ms") return num(&c->linger_ms, 0, 60'000);
  if (key == "max_connections") return num(&c->max_connections, 1, 1'000'000);
  if (key == "max_header_bytes") return num(&c->max_header_bytes, 1024, 16ull << 20);
  if (key == "max_headers") return num(&c->max_headers, 8, 10'000);
  if (key == "admin_threads") return num(&c->admin_threads, 1, 256);
  if (key == "job_workers") return num(&c->job_workers, 1, 256);
  if (key == "job_queue") return num(&c->job_queue, 0, 1'000'000);
  if (key == "max_jobs") return num(&c->max_jobs, 1, 10'000'000);
  if (key == "job_ttl_ms") return num(&c->job_ttl_ms, 0, 30ull * 86'400'000);
  if (key == "job_deadline_ms") return num(&c->job_deadline_ms, 10, 86'400'000);
  if (key == "model_store_bytes") return num(&c->model_store_bytes, 1024, kMax);
  if (key == "model_dir") {
    if (value.size() > 4096) return bad(key, "path too long");
    c->model_dir = value;
    return engine::Ok{};
  }
  if (key == "callback_hosts" || key == "url_signing_keys") {  // comma-separated
    auto& list = key == "callback_hosts" ? c->callback_hosts : c->url_signing_keys;
    list.clear();
    for (auto& item : commaList(value)) {
      if (key == "url_signing_keys" && item.size() < 16) return bad(key, "every key must have at least 16 characters");
      if (key == "callback_hosts" && (item.find_first_of("/@ ") != std::string::npos || item.find(':') == std::string::npos))
        return bad(key, "every entry is host:port");
      list.push_back(std::move(item));
    }
    return engine::Ok{};
  }
  if (key == "redis_url") {
    if (!value.empty()) {
      auto a = parseRedisUrl(value);
      if (!a) return bad(key, a.error().public_message);
    }
    c->redis_url = value;
    return engine::Ok{};
  }
  if (key == "redis_prefix") {
    if (value.empty() || value.size() > 64 || value.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.:") != std::string::npos)
      return bad(key, "must be 1 to 64 letters, digits or _-.:");
    c->redis_prefix = value;
    return engine::Ok{};
  }
  if (key == "redis_timeout_ms") return num(&c->redis_timeout_ms, 1, 60'000);
  if (key == "redis_cache_ttl_ms") return num(&c->redis_cache_ttl_ms, 1000, 365ull * 86'400'000);
  if (key == "redis_cache_max_entry_bytes") return num(&c->redis_cache_max_entry_bytes, 1024, 512ull << 20);
  if (key == "malloc_arenas") return num(&c->malloc_arenas, 0, 1024);
  if (key == "idle_trim_ms") return num(&c->idle_trim_ms, 0, 3'600'000);
  if (key == "admin_port") {
    if (value == "-1") {
      c->admin_port = -1;
      return engine::Ok{};
    }
    return num(&c->admin_port, 0, 65535);
  }
  if (key == "cache_bytes") return num(&c->cache_bytes, 0, kMax);
  if (key == "prepared_cache_bytes") return num(&c->prepared_cache_bytes, 0, kMax);
  if (key == "drain_ms") return num(&c->drain_ms, 0, 3'600'000);
  if (key == "resolution") return num(&c->resolution, 0, 16384);
  if (key == "render_threads") return num(&c->render_threads, 0, 256);
  if (key == "log_requests" || key == "playground") {
    bool* field = key == "playground" ? &c->playground : &c->log_requests;
    if (value == "true" || value == "1") *field = true;
    else if (value == "false" || value == "0") *field = false;
    else return bad(key, "must be true or false");
    return engine::Ok{};
  }
  if (key == "cors_origins") {  // comma-separated, exact origins ("https://example.org")
    c->cors_origins.clear();
    for (auto& origin : commaList(value)) {
      if (origin != "*" && origin.rfind("http://", 0) != 0 && origin.rfind("https://", 0) != 0)
        return bad(key, "every origin must be '*' or start with http:// or https://");
      if (origin.find_first_of(" \t\r\n/", origin.find("//") + 2) != std::string::npos)
        return bad(key, "an origin is scheme://host[:port], without a path");
      c->cors_origins.push_back(std::move(origin));
    }
    return engine::Ok{};
  }
  if (key == "api_keys") {  // comma-separated
    c->api_keys.clear();
    for (auto& k : commaList(value)) {
      if (k.size() < 16) return bad(key, "every key must have at least 16 characters");
      c->api_keys.push_back(std::move(k));
    }
    return engine::Ok{};
  }
  auto& l = c->limits;
  if (key == "max_input_bytes") return num(&l.max_input_bytes, 1, kMax);
  if (key == "max_triangles") return num(&l.max_triangles, 1, kMax);
  if (key == "max_nodes") return num(&l.max_nodes, 1, kMax);
  if (key == "max_decoded_bytes") return num(&l.max_decoded_bytes, 1, kMax);
  if (key == "max_internal_side") return num(&l.max_internal_side, 64, 16384);
  if (key == "max_output_side") return num(&l.max_output_side, 8, 16384);
  if (key == "max_outputs") return num(&l.max_outputs, 1, 256);
  if (key == "max_fill_voxels") return num(&l.max_fill_voxels, 16, 512);
  if (key == "max_fill_triangles") return num(&l.max_fill_triangles, 1, kMax);
  if (key == "max_fill_bytes") return num(&l.max_fill_bytes, 1, kMax);
  return makeError(ErrorCode::kInvalidParameter, "unknown config option '" + key + "'");
}

std::string validateConfig(const ServerConfig& c) {
  if (auto l = c.limits.validate(); !l.empty()) return "config option " + l;
  if (c.resolution > c.limits.max_internal_side) return "config option 'resolution' exceeds 'max_internal_side'";
  if (c.resolution != 0 && c.resolution < 64) return "config option 'resolution' must be 0 (policy) or at least 64";
  if (c.limits.max_input_bytes > c.max_body_bytes)
    return "config option 'max_input_bytes' must not exceed 'max_body_bytes'";
  if (c.http_threads < 2) return "config option 'http_threads' must be at least 2";
  if (c.max_connections < c.http_threads)
    return "config option 'max_connections' must be at least 'http_threads'";
  if (c.admin_port > 0 && c.admin_port == c.port) return "config option 'admin_port' must differ from 'port'";
  return {};
}

namespace {

engine::Status applyJsonFile(ServerConfig* c, const std::string& path) {
  std::ifstream in(path);
  if (!in) return makeError(ErrorCode::kInvalidParameter, "cannot read config file " + path);
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return makeError(ErrorCode::kInvalidParameter, "config file " + path + " is not a JSON object");
  for (const auto& [key, value] : j.items()) {
    if (!key.empty() && key[0] == '_') continue;  // comments
    std::string text;
    if (value.is_string()) text = value.get<std::string>();
    else if (value.is_boolean()) text = value.get<bool>() ? "true" : "false";
    else if (value.is_number_unsigned()) text = std::to_string(value.get<uint64_t>());
    else if (value.is_number_integer()) text = std::to_string(value.get<int64_t>());
    else if (value.is_array()) {
      for (const auto& item : value) {
        if (!item.is_string()) return bad(key, "must be a list of strings");
        text += (text.empty() ? "" : ",") + item.get<std::string>();
      }
    } else {
      return bad(key, "has an unsupported value type in " + path);
    }
    auto ok = applyConfigValue(c, key, text);
    if (!ok) return ok;
  }
  return engine::Ok{};
}

}  // namespace

engine::Result<ServerConfig> loadConfig(int argc, char** argv, char** envp) {
  ServerConfig c;
  c.source = "embedded defaults";
  std::vector<std::pair<std::string, std::string>> flags;
  std::string file;
  if (const char* env_file = std::getenv("BWTHUMB_CONFIG"); env_file && *env_file) file = env_file;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a.rfind("--", 0) != 0) return makeError(ErrorCode::kInvalidParameter, "unexpected argument '" + a + "'");
    std::string key = a.substr(2), value;
    if (auto eq = key.find('='); eq != std::string::npos) {
      value = key.substr(eq + 1);
      key = key.substr(0, eq);
    } else if (i + 1 < argc) {
      value = argv[++i];
    } else {
      return makeError(ErrorCode::kInvalidParameter, "option --" + key + " needs a value");
    }
    std::replace(key.begin(), key.end(), '-', '_');
    if (key == "config") file = value;
    else flags.emplace_back(key, value);
  }
  if (!file.empty()) {
    auto ok = applyJsonFile(&c, file);
    if (!ok) return std::move(ok).error();
    c.source = file;
  }
  for (char** e = envp; e && *e; ++e) {
    std::string kv = *e;
    if (kv.rfind("BWTHUMB_", 0) != 0) continue;
    auto eq = kv.find('=');
    std::string key = kv.substr(8, eq - 8), value = kv.substr(eq + 1);
    if (key == "CONFIG" || key == "CORPUS" || key.rfind("TEST_", 0) == 0) continue;
    std::transform(key.begin(), key.end(), key.begin(), [](unsigned char ch) { return std::tolower(ch); });
    auto ok = applyConfigValue(&c, key, value);
    if (!ok) return makeError(ErrorCode::kInvalidParameter,
                              "environment BWTHUMB_" + kv.substr(8, eq - 8) + ": " + ok.error().public_message);
  }
  for (const auto& [key, value] : flags) {
    auto ok = applyConfigValue(&c, key, value);
    if (!ok) return std::move(ok).error();
  }
  if (auto v = validateConfig(c); !v.empty()) return makeError(ErrorCode::kInvalidParameter, v);
  return c;
}

}  // namespace bwthumb::server
