// SPDX-License-Identifier: GPL-3.0-or-later
// Server configuration: embedded defaults, overridden by a JSON file (config/bwthumb.json format),
// then by BWTHUMB_* environment variables, then by --name=value flags. Validated at start-up.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bwthumb/core/limits.h"
#include "bwthumb/core/result.h"

namespace bwthumb::server {

struct ServerConfig {
  std::string host = "127.0.0.1";
  int port = 8080;
  unsigned workers = 0;            // render workers; 0 = one per core
  unsigned queue = 16;             // jobs waiting beyond the running ones; full -> 503
  unsigned http_threads = 32;      // connection threads (receive, validate, respond)
  uint64_t deadline_ms = 10'000;   // per job, from acceptance; past it -> 504
  uint64_t max_body_bytes = 64ull << 20;  // request body, checked before buffering -> 413
  unsigned max_parts = 64;         // multipart parts
  uint64_t read_timeout_ms = 5'000;    // per socket read
  uint64_t write_timeout_ms = 5'000;   // per socket write
  uint64_t body_timeout_ms = 30'000;   // whole body must arrive within this
  uint64_t header_timeout_ms = 10'000; // request line + headers, in total (from accept) -> 408
  uint64_t keep_alive_ms = 5'000;      // idle time between two requests of one connection
  uint64_t linger_ms = 2'000;          // draining an unread body after an early refusal, at most
  unsigned max_connections = 256;      // open + queued connections of the main listener -> 503
  uint64_t max_header_bytes = 65'536;  // request line + headers -> 431
  unsigned max_headers = 100;          // header fields -> 431
  int admin_port = 8081;               // /healthz, /readyz, /metrics on their own threads; -1: off,
                                       // 0: a free port (printed at start-up)
  unsigned admin_threads = 4;          // connection threads of the admin listener
  unsigned job_workers = 1;            // render workers of asynchronous jobs (POST /v1/jobs), apart
  unsigned job_queue = 64;             // jobs waiting for a job worker; full -> 503
  unsigned max_jobs = 1000;            // job records held (any state); full -> 503
  uint64_t job_ttl_ms = 3'600'000;     // an ended job's record and result are kept this long
  uint64_t job_deadline_ms = 300'000;  // per asynchronous job, from its start
  std::vector<std::string> callback_hosts;  // host:port a job's callback may call; none by default
  std::string model_dir;               // content-addressed models: this folder; "" = in memory
  uint64_t model_store_bytes = 256ull << 20;  // in-memory model store size (LRU)
  std::vector<std::string> url_signing_keys;  // HMAC-SHA-256 keys of GET model URLs (first signs,
                                              // any verifies); none: no signature required
  bool playground = true;               // GET / and /playground serve the playground page
  std::vector<std::string> cors_origins;  // origins answered with CORS headers (exact match); none
  unsigned malloc_arenas = 1;          // glibc malloc arenas (M_ARENA_MAX); 0: glibc's default
  uint64_t idle_trim_ms = 1'000;       // return freed memory to the OS after this long idle; 0: never
  uint64_t cache_bytes = 64ull << 20;  // result cache (LRU) size; 0 disables
  // Prepared models (load, weld, congruence, sharp edges, BVHs) kept by content hash, so another
  // size, view or style of a recent upload skips the 3D stages (api::PreparedCache); 0 disables.
  uint64_t prepared_cache_bytes = 128ull << 20;
  uint64_t drain_ms = 0;           // after SIGTERM, keep serving this long with /readyz = 503
  uint32_t resolution = 0;         // analysis long side (px) unless a request overrides it; 0: the
                                   // output-size policy (api::defaultInternalLongSide, D-camera-5)
  unsigned render_threads = 1;     // Embree and patch-stage threads per job (workers already fill the cores)
  std::vector<std::string> api_keys;  // when non-empty, /v1/* requires Authorization: Bearer KEY
  bool log_requests = true;        // one JSON line per request on stdout
  engine::Limits limits;           // triangles, nodes, decoded bytes, pixels, outputs
  std::string source;              // where the config came from (for the start-up line)

  unsigned effectiveWorkers() const;
};

// Every option's name (as in the JSON file; env is BWTHUMB_<NAME uppercased>, flag --name).
const std::vector<std::string>& configKeys();

// Applies one named value (from file, env or flag). Errors name the option and the problem.
engine::Status applyConfigValue(ServerConfig* config, const std::string& key, const std::string& value);

// Loads: defaults; then `file` (if non-empty; must exist); then the environment; then flags
// (`--key=value` or `--key value`; `--config FILE` picks the file). Validates the result.
engine::Result<ServerConfig> loadConfig(int argc, char** argv, char** envp);

// Returns an empty string when valid, else a message naming the first bad option.
std::string validateConfig(const ServerConfig& config);

}  // namespace bwthumb::server
