// SPDX-License-Identifier: GPL-3.0-or-later
#include "service.h"

#include <httplib.h>
#include <openssl/evp.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <thread>

#include "bwthumb/api/errors.h"
#include "bwthumb/api/json_view.h"
#include "bwthumb/api/params.h"
#include "bwthumb/engine.h"
#include "metrics.h"
#include "result_cache.h"
#include "upload.h"
#include "worker_pool.h"

namespace bwthumb::server {

extern const char* const kOpenApiText;

const std::string& openApiDocument() {
  static const std::string kDoc(kOpenApiText);
  return kDoc;
}

namespace {

using Clock = std::chrono::steady_clock;
using engine::ErrorCode;
using nlohmann::json;

constexpr const char* kVersion = "bwthumb/0.1.0";

const char* statusTitle(int status) {
  switch (status) {
    case 400: return "Bad request";
    case 404: return "Not found";
    case 405: return "Method not allowed";
    case 408: return "Request timeout";
    case 413: return "Payload too large";
    case 414: return "URI too long";
    case 415: return "Unsupported media type";
    case 431: return "Request header fields too large";
    default: return status >= 500 ? "Server error" : "Client error";
  }
}

double secondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string hex(const unsigned char* p, size_t n) {
  static const char* kDigits = "0123456789abcdef";
  std::string s;
  for (size_t i = 0; i < n; ++i) {
    s += kDigits[p[i] >> 4];
    s += kDigits[p[i] & 15];
  }
  return s;
}

// Header values we emit must be printable ASCII without CR/LF.
std::string headerSafe(const std::string& s, size_t max_len = 512) {
  std::string out;
  for (char c : s) {
    if (out.size() >= max_len) break;
    out += (c >= 0x20 && c < 0x7f) ? c : '?';
  }
  return out;
}

bool validRequestId(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  for (char c : s)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') return false;
  return true;
}

std::string newRequestId() {
  thread_local std::mt19937_64 rng(std::random_device{}());
  unsigned char b[12];
  for (auto& x : b) x = static_cast<unsigned char>(rng());
  return hex(b, sizeof b);
}

bool constantTimeEqual(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char d = 0;
  for (size_t i = 0; i < a.size(); ++i) d |= static_cast<unsigned char>(a[i] ^ b[i]);
  return d == 0;
}

ProblemInfo problemFor(const engine::Error& e) {
  const auto& m = api::mapError(e.code);
  return {m.http_status, m.problem_code, m.title, e.code == ErrorCode::kInternal ? "internal error" : e.public_message};
}

// Result of one render job, handed from a worker to the waiting HTTP thread.
struct JobState {
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  std::optional<engine::Error> error;
  std::shared_ptr<const CachedResponse> response;
  std::vector<engine::StageTime> timings;
};

}  // namespace

struct Service::Impl {
  explicit Impl(ServerConfig c)
      : config(std::move(c)), pool(config.effectiveWorkers(), config.queue), cache(config.cache_bytes) {}

  ServerConfig config;
  httplib::Server http;
  WorkerPool pool;
  ResultCache cache;
  Metrics metrics;
  std::atomic<bool> draining{false};
  std::atomic<bool> stopped{false};
  std::mutex stopper_mu;  // guards stopper: beginShutdown runs on the signal thread, ~Service on main
  std::thread stopper;    // runs the drain delay, then stops the listener
  std::mutex log_mu;

  bool ready() const {
    return !draining.load() && !pool.wedged(std::chrono::milliseconds(2 * config.deadline_ms + 5000));
  }

  void log(const json& line) {
    if (!config.log_requests) return;
    std::string s = line.dump(-1, ' ', false, json::error_handler_t::replace);
    std::lock_guard<std::mutex> lock(log_mu);
    std::fprintf(stdout, "%s\n", s.c_str());
    std::fflush(stdout);
  }

  void problem(httplib::Response& res, const ProblemInfo& p, const std::string& request_id,
               const std::string& instance) {
    json body{{"type", "https://bwthumb.invalid/problems/" + p.code},
              {"title", p.title},
              {"status", p.status},
              {"detail", p.detail},
              {"code", p.code},
              {"request_id", request_id},
              {"instance", instance}};
    res.status = p.status;
    res.set_content(body.dump(-1, ' ', false, json::error_handler_t::replace), "application/problem+json");
  }

  void routes();
  void thumbnails(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader);
};

namespace {

std::optional<engine::Format> formatFromAccept(const std::string& accept) {
  if (accept.empty()) return engine::Format::kPng;
  // First listed type we can produce (q-values are not weighed: clients list preferences first).
  size_t pos = 0;
  while (pos < accept.size()) {
    size_t end = accept.find(',', pos);
    if (end == std::string::npos) end = accept.size();
    std::string item = accept.substr(pos, end - pos);
    if (auto semi = item.find(';'); semi != std::string::npos) item = item.substr(0, semi);
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    if (item == "image/png" || item == "image/*" || item == "*/*") return engine::Format::kPng;
    if (item == "image/svg+xml") return engine::Format::kSvg;
    if (item == "application/json") return engine::Format::kJson;
    pos = end + 1;
  }
  return std::nullopt;
}

std::string etagFor(const Upload& up, const std::string& canonical) {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  auto feed = [&](const std::string& s) {
    uint64_t n = s.size();
    EVP_DigestUpdate(ctx, &n, sizeof n);
    EVP_DigestUpdate(ctx, s.data(), s.size());
  };
  feed(kVersion);
  feed(canonical);
  feed(up.model);
  for (const auto& [name, bytes] : up.resources) {
    feed(name);
    feed(bytes);
  }
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx, digest, &len);
  EVP_MD_CTX_free(ctx);
  return "\"" + hex(digest, 16) + "\"";
}

std::string outputFilename(const engine::OutputRequest& r) {
  std::string box = r.width == r.height ? std::to_string(r.width)
                                        : std::to_string(r.width) + "x" + std::to_string(r.height);
  return "thumbnail-" + box + api::formatExtension(r.format);
}

// Builds the HTTP body for the outputs: a single output as itself, several as multipart/mixed.
std::shared_ptr<CachedResponse> buildResponse(const engine::Analysis& analysis,
                                              const std::vector<engine::Output>& outputs) {
  auto r = std::make_shared<CachedResponse>();
  auto body = [&](const engine::Output& o) {
    if (o.request.format == engine::Format::kJson)
      return api::layoutJson(analysis, o).dump(-1, ' ', false, json::error_handler_t::replace);
    return std::string(o.bytes.begin(), o.bytes.end());
  };
  if (outputs.size() == 1) {
    r->content_type = outputs[0].media_type;
    r->body = body(outputs[0]);
  } else {
    const std::string boundary = "bwthumb-" + newRequestId();
    r->content_type = "multipart/mixed; boundary=" + boundary;
    for (const auto& o : outputs) {
      r->body += "--" + boundary + "\r\nContent-Type: " + o.media_type +
                 "\r\nContent-Disposition: attachment; filename=\"" + outputFilename(o.request) + "\"\r\n\r\n";
      r->body += body(o);
      r->body += "\r\n";
    }
    r->body += "--" + boundary + "--\r\n";
  }
  const auto& w = analysis.report.warnings;
  if (!w.empty()) {
    std::string joined;
    for (const auto& s : w) joined += (joined.empty() ? "" : " | ") + s;
    r->headers.emplace_back("X-Bwthumb-Warnings", headerSafe(std::to_string(w.size()) + ": " + joined, 1024));
  }
  return r;
}

std::string serverTiming(const std::vector<engine::StageTime>& timings) {
  std::string s;
  char buf[96];
  for (const auto& t : timings) {
    std::snprintf(buf, sizeof buf, "%s%s;dur=%.2f", s.empty() ? "" : ", ", t.name.c_str(), t.ms);
    s += buf;
  }
  return s;
}

}  // namespace

void Service::Impl::thumbnails(const httplib::Request& req, httplib::Response& res,
                               const httplib::ContentReader& reader) {
  const auto started = Clock::now();
  const auto deadline = engine::Deadline(started + std::chrono::milliseconds(config.deadline_ms));
  std::string rid = req.get_header_value("X-Request-Id");
  if (!validRequestId(rid)) rid = newRequestId();
  res.set_header("X-Request-Id", rid);
  json log_line{{"request_id", rid}, {"route", "/v1/thumbnails"}, {"method", req.method}};
  std::string model_hash;
  std::vector<engine::StageTime> timings;
  std::string error_code;
  Upload up;

  auto finish = [&] {
    double secs = secondsSince(started);
    metrics.request("/v1/thumbnails", res.status, secs);
    log_line["status"] = res.status;
    log_line["bytes_in"] = up.bytes;
    log_line["bytes_out"] = res.body.size();
    log_line["ms"] = secs * 1000;
    if (!model_hash.empty()) log_line["model_hash"] = model_hash;
    if (!timings.empty()) log_line["stages_ms"] = api::timingsJson(timings);
    if (!error_code.empty()) log_line["error"] = error_code;
    log(log_line);
  };
  auto fail = [&](const ProblemInfo& p) {
    error_code = p.code;
    problem(res, p, rid, req.path);
    finish();
  };

  if (!config.api_keys.empty()) {
    const std::string auth = req.get_header_value("Authorization");
    bool ok = false;
    if (auth.rfind("Bearer ", 0) == 0)
      for (const auto& k : config.api_keys) ok |= constantTimeEqual(auth.substr(7), k);
    if (!ok) {
      res.set_header("WWW-Authenticate", "Bearer");
      metrics.rejection("unauthorized");
      return fail({401, "unauthorized", "Unauthorized", "a valid 'Authorization: Bearer KEY' header is required"});
    }
  }

  api::KeyValues kv(req.params.begin(), req.params.end());
  auto params = api::parseRenderParams(kv);
  if (!params) return fail(problemFor(params.error()));
  if (params->formats.empty()) {
    auto f = formatFromAccept(req.get_header_value("Accept"));
    if (!f) return fail({406, "not_acceptable", "Not acceptable",
                         "Accept must allow image/png, image/svg+xml or application/json (or use format=)"});
    params->formats.push_back(*f);
  }
  if (!params->resolution && config.resolution != 0) params->resolution = config.resolution;

  if (auto refused = checkContentType(req.get_header_value("Content-Type"))) return fail(*refused);
  if (auto refused = readUpload(config, req, reader, &up)) {
    if (refused->status == 413) metrics.rejection("body_too_large");
    return fail(*refused);
  }

  const std::string etag = etagFor(up, api::canonicalParams(*params));
  model_hash = etag.substr(1, 32);
  res.set_header("ETag", etag);
  res.set_header("Cache-Control", "public, max-age=31536000, immutable");
  if (req.get_header_value("If-None-Match") == etag || req.get_header_value("If-None-Match") == "*") {
    res.status = 304;
    log_line["cache"] = "not_modified";
    return finish();
  }
  if (config.cache_bytes > 0) {
    if (auto hit = cache.get(etag)) {
      metrics.cacheHit();
      for (const auto& [k, v] : hit->headers) res.set_header(k, v);
      res.status = 200;
      res.set_content(hit->body, hit->content_type);
      log_line["cache"] = "hit";
      return finish();
    }
    metrics.cacheMiss();
  }

  auto state = std::make_shared<JobState>();
  auto shared_upload = std::make_shared<Upload>(std::move(up));
  up.bytes = shared_upload->bytes;
  auto job_params = std::make_shared<api::RenderParams>(*params);
  const unsigned render_threads = config.render_threads;
  const engine::Limits limits = config.limits;
  bool accepted = pool.trySubmit([state, shared_upload, job_params, render_threads, limits, deadline, this] {
    std::optional<engine::Error> error;
    std::shared_ptr<const CachedResponse> response;
    std::vector<engine::StageTime> stage_times;
    try {
      if (deadline.expired()) {
        error = engine::makeError(ErrorCode::kDeadlineExceeded, "the thumbnail was not started within the deadline");
      } else {
        engine::ModelInput input;
        const auto& u = *shared_upload;
        input.model = engine::ByteView(reinterpret_cast<const uint8_t*>(u.model.data()), u.model.size());
        for (const auto& [name, bytes] : u.resources)
          input.resources[name] = engine::ByteView(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
        auto options = api::analysisOptions(*job_params);
        options.render.threads = render_threads;
        options.patches.threads = render_threads;
        auto analysis = engine::Engine::analyse(input, options, limits, deadline);
        if (!analysis) {
          error = std::move(analysis).error();
        } else {
          auto requests = api::outputRequests(*job_params, options.internal_long_side);
          auto outputs = engine::Engine::renderAll(*analysis, requests, limits, deadline);
          if (!outputs) {
            error = std::move(outputs).error();
          } else {
            stage_times = analysis->timings;
            for (const auto& o : *outputs) stage_times.insert(stage_times.end(), o.timings.begin(), o.timings.end());
            response = buildResponse(*analysis, *outputs);
          }
        }
      }
    } catch (const std::bad_alloc&) {
      error = engine::makeError(ErrorCode::kDecodedTooLarge, "the model needs more memory than is available");
    } catch (const std::exception& e) {
      error = engine::makeError(ErrorCode::kInternal, "internal error", e.what());
    } catch (...) {
      error = engine::makeError(ErrorCode::kInternal, "internal error", "unknown exception");
    }
    for (const auto& t : stage_times) metrics.stage(t.name, t.ms / 1000);
    std::lock_guard<std::mutex> lock(state->mu);
    state->error = std::move(error);
    state->response = std::move(response);
    state->timings = std::move(stage_times);
    state->done = true;
    state->cv.notify_all();
  });
  if (!accepted) {
    metrics.rejection("queue_full");
    res.set_header("Retry-After", "1");
    return fail({503, "busy", "Busy", "all workers are busy and the queue is full; retry shortly"});
  }

  std::unique_lock<std::mutex> lock(state->mu);
  // A worker checks the deadline between stages; allow it a little beyond to report cleanly.
  state->cv.wait_until(lock, deadline.at() + std::chrono::milliseconds(500), [&] { return state->done; });
  if (!state->done) {
    lock.unlock();
    metrics.rejection("deadline");
    return fail(problemFor(engine::makeError(ErrorCode::kDeadlineExceeded, "the thumbnail was not finished within the deadline")));
  }
  timings = state->timings;
  if (state->error) {
    if (state->error->code == ErrorCode::kInternal && !state->error->internal_message.empty())
      log_line["internal"] = state->error->internal_message;
    if (state->error->code == ErrorCode::kDeadlineExceeded) metrics.rejection("deadline");
    auto p = problemFor(*state->error);
    lock.unlock();
    return fail(p);
  }
  auto response = state->response;
  lock.unlock();
  if (config.cache_bytes > 0) cache.put(etag, response);
  for (const auto& [k, v] : response->headers) res.set_header(k, v);
  if (!timings.empty()) res.set_header("Server-Timing", serverTiming(timings));
  res.status = 200;
  res.set_content(response->body, response->content_type);
  finish();
}

void Service::Impl::routes() {
  // Responses go out as a header write and a body write; with Nagle's algorithm the body waits for
  // the client's delayed ACK of the headers (40 ms on Linux): 45 of 72 ms per request under wrk.
  http.set_tcp_nodelay(true);
  http.set_payload_max_length(config.max_body_bytes);
  http.set_read_timeout(std::chrono::milliseconds(config.read_timeout_ms));
  http.set_write_timeout(std::chrono::milliseconds(config.write_timeout_ms));
  http.set_keep_alive_max_count(1000);
  const unsigned threads = config.http_threads;
  http.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };

  auto simple = [this](const char* route, auto body) {
    return [this, route, body](const httplib::Request& req, httplib::Response& res) {
      const auto t = Clock::now();
      body(req, res);
      metrics.request(route, res.status, secondsSince(t));
    };
  };
  http.Get("/healthz", simple("/healthz", [](const httplib::Request&, httplib::Response& res) {
             res.set_content("{\"status\":\"ok\"}", "application/json");
           }));
  http.Get("/readyz", simple("/readyz", [this](const httplib::Request&, httplib::Response& res) {
             const bool ok = ready();
             res.status = ok ? 200 : 503;
             res.set_content(ok ? "{\"status\":\"ready\"}" : (draining ? "{\"status\":\"draining\"}" : "{\"status\":\"wedged\"}"),
                             "application/json");
           }));
  http.Get("/metrics", simple("/metrics", [this](const httplib::Request&, httplib::Response& res) {
             res.set_content(metrics.render(pool.queued(), pool.running(), pool.workers(), cache.bytes(),
                                            cache.entries(), ready()),
                             "text/plain; version=0.0.4");
           }));
  http.Get("/v1/openapi.json", simple("/v1/openapi.json", [](const httplib::Request&, httplib::Response& res) {
             res.set_content(openApiDocument(), "application/json");
           }));
  http.Post("/v1/thumbnails", [this](const httplib::Request& req, httplib::Response& res,
                                     const httplib::ContentReader& reader) { thumbnails(req, res, reader); });

  http.set_exception_handler([this](const httplib::Request& req, httplib::Response& res, std::exception_ptr) {
    problem(res, {500, "internal", "Internal error", "internal error"}, "", req.path);
  });
  // Errors produced by the HTTP layer itself (404, 405, 413 before the handler, 414, 400...) get a
  // problem+json body too.
  http.set_error_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // a handler already wrote its answer (problem+json, /readyz)
    std::string code = "http_" + std::to_string(res.status), title = statusTitle(res.status);
    std::string detail = title;
    if (res.status == 404) {
      code = "not_found";
      detail = "no such route: " + headerSafe(req.path, 200);
    } else if (res.status == 413) {
      code = "input_too_large";
      detail = "the request body exceeds " + std::to_string(config.max_body_bytes) + " bytes";
      metrics.rejection("body_too_large");
    } else if (res.status == 405) {
      code = "method_not_allowed";
    }
    problem(res, {res.status, code, title, detail}, "", headerSafe(req.path, 200));
    if (req.path != "/v1/thumbnails") metrics.request("other", res.status, 0);
  });
}

Service::Service(ServerConfig config) : impl_(std::make_unique<Impl>(std::move(config))) { impl_->routes(); }

Service::~Service() {
  beginShutdown();
  std::thread stopper;
  {
    std::lock_guard<std::mutex> lock(impl_->stopper_mu);
    stopper = std::move(impl_->stopper);
  }
  if (stopper.joinable()) stopper.join();
  impl_->pool.shutdown();
}

int Service::bind() {
  if (impl_->config.port == 0) return impl_->http.bind_to_any_port(impl_->config.host);
  return impl_->http.bind_to_port(impl_->config.host, impl_->config.port) ? impl_->config.port : -1;
}

bool Service::serve() {
  bool ok = impl_->http.listen_after_bind();
  impl_->pool.shutdown();  // finishes queued jobs (their HTTP threads have already answered)
  return ok || impl_->stopped.load();
}

void Service::beginShutdown() {
  std::lock_guard<std::mutex> lock(impl_->stopper_mu);
  if (impl_->draining.exchange(true)) return;
  impl_->stopper = std::thread([impl = impl_.get()] {
    std::this_thread::sleep_for(std::chrono::milliseconds(impl->config.drain_ms));
    impl->stopped = true;
    impl->http.stop();
  });
}

}  // namespace bwthumb::server
