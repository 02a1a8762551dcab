// SPDX-License-Identifier: GPL-3.0-or-later
// Request body handling for POST /v1/thumbnails, separated from the routes so that it can be tested
// and fuzzed without sockets (tests/fuzz/fuzz_upload.cpp drives it through httplib's own request
// parser over an in-memory stream).
#pragma once

#include <httplib.h>

#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "bwthumb/core/model_format.h"
#include "config.h"

namespace bwthumb::server {

// An RFC 9457 problem before it is rendered: HTTP status, stable code, title, detail.
struct ProblemInfo {
  int status;
  std::string code, title, detail;
};

// What a request carried, after the body was read.
struct Upload {
  std::string model;
  std::map<std::string, std::string> resources;  // multipart parts by name (the URI the model uses)
  uint64_t bytes = 0;                            // body bytes received (model + resources)
  // What the Content-Type (raw body) or the model part's Content-Type, else its file name, says
  // about the format (engine::LoadOptions::format_hint; the content decides where it can).
  engine::ModelFormat format_hint = engine::ModelFormat::kUnknown;
};

// 415 unless the Content-Type's media type (parameters ignored) is one the service accepts.
std::optional<ProblemInfo> checkContentType(const std::string& content_type);

// Reads the body (raw or multipart) within config.max_body_bytes, config.max_parts and
// config.body_timeout_ms, before anything is parsed. Returns a problem (400, 408 or 413) when the
// upload is refused; `up` then holds whatever arrived. Thread-safe (no shared state).
std::optional<ProblemInfo> readUpload(const ServerConfig& config, const httplib::Request& req,
                                      const httplib::ContentReader& reader, Upload* up);

}  // namespace bwthumb::server
