// SPDX-License-Identifier: GPL-3.0-or-later
#include "render_job.h"

#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>

#include "bwthumb/api/json_view.h"
#include "negotiate.h"

namespace bwthumb::server {

using engine::ErrorCode;
using nlohmann::json;

namespace {

std::string boundaryToken() {
  thread_local std::mt19937_64 rng(std::random_device{}());
  unsigned char b[12];
  for (auto& x : b) x = static_cast<unsigned char>(rng());
  return hexBytes(b, sizeof b);
}

}  // namespace

std::string hexBytes(const unsigned char* p, size_t n) {
  static const char* kDigits = "0123456789abcdef";
  std::string s;
  s.reserve(2 * n);
  for (size_t i = 0; i < n; ++i) {
    s += kDigits[p[i] >> 4];
    s += kDigits[p[i] & 15];
  }
  return s;
}

std::string sha256Hex(std::string_view data) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(data.data(), data.size(), digest, &len, EVP_sha256(), nullptr);
  return hexBytes(digest, len);
}

std::string hmacSha256Hex(std::string_view key, std::string_view message) {
  unsigned char mac[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()), reinterpret_cast<const unsigned char*>(message.data()),
       message.size(), mac, &len);
  return hexBytes(mac, len);
}

std::string modelHash(const Upload& up) {
  if (up.resources.empty()) return sha256Hex(up.model);
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  const char nul = 0;
  EVP_DigestUpdate(ctx, "model", 5);
  EVP_DigestUpdate(ctx, &nul, 1);
  EVP_DigestUpdate(ctx, up.model.data(), up.model.size());
  for (const auto& [name, bytes] : up.resources) {  // std::map: name order
    EVP_DigestUpdate(ctx, &nul, 1);
    EVP_DigestUpdate(ctx, name.data(), name.size());
    EVP_DigestUpdate(ctx, &nul, 1);
    EVP_DigestUpdate(ctx, bytes.data(), bytes.size());
  }
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx, digest, &len);
  EVP_MD_CTX_free(ctx);
  return hexBytes(digest, len);
}

std::string etagFor(const Upload& up, const std::string& canonical) {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  auto feed = [&](const std::string& s) {
    uint64_t n = s.size();
    EVP_DigestUpdate(ctx, &n, sizeof n);
    EVP_DigestUpdate(ctx, s.data(), s.size());
  };
  feed(kEngineVersion);
  feed(canonical);
  // The hint can change the format read (D-format-1) and with it the default up axis.
  if (up.format_hint != engine::ModelFormat::kUnknown) feed(engine::modelFormatName(up.format_hint));
  feed(up.model);
  for (const auto& [name, bytes] : up.resources) {
    feed(name);
    feed(bytes);
  }
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx, digest, &len);
  EVP_MD_CTX_free(ctx);
  return "\"" + hexBytes(digest, 16) + "\"";
}

namespace {

std::string outputFilename(const engine::OutputRequest& r) {
  if (r.format == engine::Format::kGlb) return "model.glb";  // the fill style's stylized model
  std::string box = r.width == r.height ? std::to_string(r.width)
                                        : std::to_string(r.width) + "x" + std::to_string(r.height);
  return "thumbnail-" + box + api::formatExtension(r.format);
}

// Builds the HTTP body for the outputs: a single output as itself, several as multipart/mixed.
std::shared_ptr<CachedResponse> buildResponse(const api::JobResult& job) {
  auto r = std::make_shared<CachedResponse>();
  const size_t n = api::outputCount(job);
  if (n == 1) {
    r->content_type = std::string(engine::mediaType(api::outputFormat(job, 0)));
    r->body = api::outputBody(job, 0, -1);
  } else {
    const std::string boundary = "bwthumb-" + boundaryToken();
    r->content_type = "multipart/mixed; boundary=" + boundary;
    for (size_t i = 0; i < n; ++i) {
      const auto* req = api::outputRequest(job, i);
      r->body += "--" + boundary + "\r\nContent-Type: " + std::string(engine::mediaType(api::outputFormat(job, i))) +
                 "\r\nContent-Disposition: attachment; filename=\"" + (req ? outputFilename(*req) : "thumbnail") +
                 "\"\r\n\r\n";
      r->body += api::outputBody(job, i, -1);
      r->body += "\r\n";
    }
    r->body += "--" + boundary + "--\r\n";
  }
  r->headers.emplace_back("X-Bwthumb-View", api::viewHeader(job.view));
  const auto& w = api::jobWarnings(job);
  if (!w.empty()) {
    std::string joined;
    for (const auto& s : w) joined += (joined.empty() ? "" : " | ") + s;
    r->headers.emplace_back("X-Bwthumb-Warnings", headerSafe(std::to_string(w.size()) + ": " + joined, 1024));
  }
  return r;
}

}  // namespace

std::string serverTiming(const std::vector<engine::StageTime>& timings) {
  std::string s;
  char buf[96];
  for (const auto& t : timings) {
    std::snprintf(buf, sizeof buf, "%s%s;dur=%.2f", s.empty() ? "" : ", ", t.name.c_str(), t.ms);
    s += buf;
  }
  return s;
}


// gzip (RFC 1952) of a response body. The HTTP layer compresses itself (httplib never does: the
// connection layer hides Accept-Encoding from it) so that each encoding has its own ETag.
std::string gzip(const std::string& in) {
  z_stream z{};
  if (deflateInit2(&z, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) return {};
  std::string out(deflateBound(&z, in.size()) + 32, '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
  z.avail_in = static_cast<uInt>(in.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  const int rc = deflate(&z, Z_FINISH);
  out.resize(z.total_out);
  deflateEnd(&z);
  return rc == Z_STREAM_END ? out : std::string();
}

bool compressible(const std::string& media_type) {
  return media_type == "image/svg+xml" || media_type == "application/json";
}

// The media type of the answer to `params`, known before rendering (for the ETag and encoding).
std::string answerMediaType(const api::RenderParams& p) {
  const auto outputs = api::outputRequests(p, api::internalLongSide(p));
  if (outputs.size() != 1) return "multipart/mixed";
  return std::string(engine::mediaType(outputs[0].format));
}


RenderOutcome runRender(const Upload& u, const api::RenderParams& params, unsigned render_threads,
                        const engine::Limits& limits, const engine::Deadline& deadline,
                        api::PreparedCache* prepared_cache) {
  RenderOutcome out;
  try {
    if (deadline.expired()) {
      out.error = engine::makeError(ErrorCode::kDeadlineExceeded, "the thumbnail was not started within the deadline");
      return out;
    }
    engine::ModelInput input;
    input.model = engine::ByteView(reinterpret_cast<const uint8_t*>(u.model.data()), u.model.size());
    for (const auto& [name, bytes] : u.resources)
      input.resources[name] = engine::ByteView(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    api::JobOptions options;
    options.threads = render_threads;
    options.format_hint = u.format_hint;
    if (prepared_cache) {
      options.cache = prepared_cache;
      options.model_hash = modelHash(u);
    }
    auto job = api::runJob(input, params, options, limits, deadline);
    if (!job) {
      out.error = std::move(job).error();
      return out;
    }
    out.timings = job->timings;
    out.prepared_from_cache = job->prepared_from_cache;
    out.response = buildResponse(*job);
  } catch (const std::bad_alloc&) {
    out.error = engine::makeError(ErrorCode::kDecodedTooLarge, "the model needs more memory than is available");
  } catch (const std::exception& e) {
    out.error = engine::makeError(ErrorCode::kInternal, "internal error", e.what());
  } catch (...) {
    out.error = engine::makeError(ErrorCode::kInternal, "internal error", "unknown exception");
  }
  return out;
}

}  // namespace bwthumb::server
