// SPDX-License-Identifier: GPL-3.0-or-later
// One render, as the synchronous route, the asynchronous jobs and the model URLs run it: the
// engine from upload bytes to the HTTP body, and the names (hashes, ETags) it is cached under.
// Pure functions of their arguments; thread-safe.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "bwthumb/api/job_runner.h"
#include "bwthumb/api/params.h"
#include "bwthumb/engine.h"
#include "result_cache.h"
#include "upload.h"

namespace bwthumb::server {

// Prefixes every ETag and cache key: a new engine version never serves an old picture.
inline constexpr const char* kEngineVersion = "bwthumb/0.1.0";

std::string hexBytes(const unsigned char* p, size_t n);
std::string sha256Hex(std::string_view data);
// HMAC-SHA-256 of `message` under `key`, lower-case hex.
std::string hmacSha256Hex(std::string_view key, std::string_view message);

// The content address of an upload (lower-case hex SHA-256): of the body for a raw upload (no
// resources); with resources (multipart), of "model" NUL model-bytes, then for each resource in
// name order: NUL name NUL bytes (docs/deploy.md, "Content-addressed models").
std::string modelHash(const Upload& up);
// Strong ETag (quoted) of the engine version, the canonical parameters and the upload.
std::string etagFor(const Upload& up, const std::string& canonical);

std::string gzip(const std::string& in);  // RFC 1952; empty on failure
bool compressible(const std::string& media_type);
// The media type of the answer to `params`, known before rendering (for the ETag and encoding).
std::string answerMediaType(const api::RenderParams& params);
// Server-Timing header value ("stage;dur=ms, ...").
std::string serverTiming(const std::vector<engine::StageTime>& timings);

struct RenderOutcome {
  std::optional<engine::Error> error;                // set when the render failed
  std::shared_ptr<const CachedResponse> response;    // set when it succeeded
  std::vector<engine::StageTime> timings;
  bool prepared_from_cache = false;  // load, weld, congruence and sharp edges were skipped
};

// Runs the job for `params` over `up` (api::runJob) within `deadline` (which may carry a cancel
// flag and a stage observer), reusing and keeping prepared models in `prepared_cache` when given.
// Never throws: std::bad_alloc becomes kDecodedTooLarge, any other exception kInternal (its
// message internal only).
RenderOutcome runRender(const Upload& up, const api::RenderParams& params, unsigned render_threads,
                        const engine::Limits& limits, const engine::Deadline& deadline,
                        api::PreparedCache* prepared_cache = nullptr);

}  // namespace bwthumb::server
