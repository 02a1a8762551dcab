// SPDX-License-Identifier: GPL-3.0-or-later
// The HTTP service: routes, validation, the render worker pool, cache, metrics and logs.
// HTTP threads only receive, validate and respond; rendering runs on WorkerPool threads.
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include "config.h"

namespace bwthumb::server {

class Service {
 public:
  explicit Service(ServerConfig config);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // Binds the listening socket; returns the bound port (useful with port 0), or -1.
  int bind();
  // The admin listener's port after bind() (admin_port 0 picks one), or -1 when it is off.
  int adminPort() const;
  // Serves until stop(); then finishes every accepted job. Returns true on a clean stop.
  bool serve();
  // SIGTERM path: /readyz turns 503, keeps serving drain_ms, then stops accepting; in-flight and
  // queued jobs still complete and are answered. Safe to call from any thread, once or more.
  void beginShutdown();
  // SIGHUP: takes the options that can change safely while serving from `fresh` (api_keys,
  // url_signing_keys, cors_origins, callback_hosts, log_requests) and returns the names of the
  // changed options that need a restart ("" when none). Thread-safe.
  std::string reload(const ServerConfig& fresh);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The OpenAPI 3.1 document served at /v1/openapi.json (api/openapi.json, embedded at build time).
const std::string& openApiDocument();

}  // namespace bwthumb::server
