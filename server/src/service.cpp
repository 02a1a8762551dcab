// SPDX-License-Identifier: GPL-3.0-or-later
#include "service.h"

#include <httplib.h>
#include <malloc.h>
#include <openssl/evp.h>
#include <zlib.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <thread>
#include <variant>

#include "bwthumb/api/errors.h"
#include "bwthumb/api/json_view.h"
#include "bwthumb/api/params.h"
#include "bwthumb/engine.h"
#include "http_server.h"
#include "metrics.h"
#include "negotiate.h"
#include "render_job.h"
#include "result_cache.h"
#include "upload.h"
#include "worker_pool.h"

namespace bwthumb::server {

extern const char* const kOpenApiText;
extern const char* const kPlaygroundHtml;

const std::string& openApiDocument() {
  static const std::string kDoc(kOpenApiText);
  return kDoc;
}

namespace {

using Clock = std::chrono::steady_clock;
using engine::ErrorCode;
using nlohmann::json;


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
    case 501: return "Not implemented";
    case 503: return "Service unavailable";
    default: return status >= 500 ? "Server error" : "Client error";
  }
}

double secondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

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
  return hexBytes(b, sizeof b);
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
  bool started = false;  // a worker took the job (before: it can still be refused as busy)
  bool busy = false;     // it waited in the queue for most of its deadline and was not started
  bool done = false;
  std::optional<engine::Error> error;
  std::shared_ptr<const CachedResponse> response;
  std::vector<engine::StageTime> timings;
};

}  // namespace

namespace {

const char* problemCodeFor(int status) {
  switch (status) {
    case 400: return "bad_request";
    case 404: return "not_found";
    case 405: return "method_not_allowed";
    case 408: return "request_timeout";
    case 413: return "input_too_large";
    case 414: return "uri_too_long";
    case 431: return "headers_too_large";
    case 501: return "not_implemented";
    case 503: return "busy";
    default: return status >= 500 ? "internal" : "bad_request";
  }
}

// The OpenAPI document as served: api/openapi.json with this configuration's limits as the
// schema maxima and every limit listed under info.x-bwthumb-limits.
std::string servedOpenApi(const ServerConfig& c) {
  json doc = json::parse(openApiDocument(), nullptr, false);
  if (doc.is_discarded()) return openApiDocument();
  const auto& l = c.limits;
  auto& params = doc["paths"]["/v1/thumbnails"]["post"]["parameters"];
  for (auto& p : params) {
    const std::string name = p.value("name", "");
    if (name == "width" || name == "height") p["schema"]["maximum"] = l.max_output_side;
    if (name == "resolution") p["schema"]["maximum"] = l.max_internal_side;
    if (name == "size")
      p["description"] = p.value("description", "") + " Each size at most " + std::to_string(l.max_output_side) + ".";
  }
  doc["info"]["x-bwthumb-limits"] = {
      {"max_body_bytes", c.max_body_bytes},       {"max_input_bytes", l.max_input_bytes},
      {"max_parts", c.max_parts},                 {"max_triangles", l.max_triangles},
      {"max_nodes", l.max_nodes},                 {"max_decoded_bytes", l.max_decoded_bytes},
      {"max_internal_side", l.max_internal_side}, {"max_output_side", l.max_output_side},
      {"max_outputs", l.max_outputs},             {"max_header_bytes", c.max_header_bytes},
      {"max_headers", c.max_headers},             {"max_connections", c.max_connections},
      {"deadline_ms", c.deadline_ms},             {"header_timeout_ms", c.header_timeout_ms},
      {"body_timeout_ms", c.body_timeout_ms},     {"read_timeout_ms", c.read_timeout_ms}};
  return doc.dump(2);
}

ConnectionLimits connectionLimits(const ServerConfig& c, bool admin) {
  ConnectionLimits l;
  l.threads = admin ? c.admin_threads : c.http_threads;
  l.max_connections = admin ? std::max(16u, 4 * c.admin_threads) : c.max_connections;
  l.header_timeout_ms = c.header_timeout_ms;
  l.keep_alive_ms = c.keep_alive_ms;
  l.read_timeout_ms = c.read_timeout_ms;
  l.write_timeout_ms = c.write_timeout_ms;
  l.linger_ms = c.linger_ms;
  l.max_header_bytes = c.max_header_bytes;
  l.max_headers = c.max_headers;
  return l;
}

std::string problemText(const ProblemInfo& p, const std::string& request_id, const std::string& instance) {
  json body{{"type", "https://bwthumb.invalid/problems/" + p.code},
            {"title", p.title},
            {"status", p.status},
            {"detail", p.detail},
            {"code", p.code},
            {"request_id", request_id},
            {"instance", instance}};
  return body.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string requestIdOf(const httplib::Request& req) {
  std::string rid = req.get_header_value("X-Request-Id");
  return validRequestId(rid) ? rid : newRequestId();
}

}  // namespace

struct Service::Impl {
  explicit Impl(ServerConfig c)
      : config(std::move(c)),
        http(connectionLimits(config, false), problemBodyFn(), refusalFn()),
        pool(config.effectiveWorkers(), config.queue, std::chrono::milliseconds(config.idle_trim_ms)),
        cache(config.cache_bytes),
        openapi(servedOpenApi(config)) {
    if (config.admin_port >= 0)
      admin = std::make_unique<GuardedServer>(connectionLimits(config, true), problemBodyFn(), refusalFn());
  }

  ServerConfig config;
  Metrics metrics;
  GuardedServer http;
  std::unique_ptr<GuardedServer> admin;  // /healthz, /readyz, /metrics on their own threads
  int admin_port = -1;
  std::thread admin_thread;
  WorkerPool pool;
  ResultCache cache;
  const std::string openapi;
  std::atomic<bool> draining{false};
  std::atomic<bool> stopped{false};
  std::mutex stopper_mu;  // guards stopper: beginShutdown runs on the signal thread, ~Service on main
  std::thread stopper;    // runs the drain delay, then stops the listeners
  std::mutex log_mu;

  ProblemBodyFn problemBodyFn() {
    return [](int status, const std::string& code, const std::string& detail, std::string* request_id) {
      *request_id = newRequestId();
      return problemText({status, code, statusTitle(status), detail}, *request_id, "");
    };
  }
  RefusalFn refusalFn() {
    return [this](const std::string& reason, int status) {
      metrics.rejection(reason);
      metrics.request("connection", status, 0);
    };
  }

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
    res.status = p.status;
    res.headers.erase("X-Request-Id");
    res.set_header("X-Request-Id", request_id);
    res.set_content(problemText(p, request_id, instance), "application/problem+json");
  }

  bool originAllowed(const std::string& origin) const {
    for (const auto& o : config.cors_origins)
      if (o == "*" || o == origin) return true;
    return false;
  }
  // CORS response headers for an allowed Origin (none configured: nothing is added).
  void cors(const httplib::Request& req, httplib::Response& res) const {
    const std::string origin = req.get_header_value("Origin");
    if (origin.empty() || !originAllowed(origin)) return;
    const bool any = std::find(config.cors_origins.begin(), config.cors_origins.end(), "*") != config.cors_origins.end();
    res.set_header("Access-Control-Allow-Origin", any ? "*" : headerSafe(origin, 256));
    res.set_header("Access-Control-Expose-Headers",
                   "ETag, X-Request-Id, X-Bwthumb-Warnings, Server-Timing, Retry-After, Content-Disposition");
  }
  std::string vary() const { return config.cors_origins.empty() ? "Accept, Accept-Encoding" : "Accept, Accept-Encoding, Origin"; }

  // The steps every route that renders shares. Each returns the problem that refuses the request.
  std::optional<ProblemInfo> authenticate(const httplib::Request& req, httplib::Response& res);
  std::variant<api::RenderParams, ProblemInfo> negotiate(const api::KeyValues& query, const std::string& accept,
                                                         std::optional<engine::Format> format);
  std::optional<ProblemInfo> receive(const httplib::Request& req, const httplib::ContentReader& reader, Upload* up);
  // Steps 4 and 5 of a synchronous render: the conditional request and the cache (per
  // representation: the gzip one has its own ETag), then a render worker until `deadline`. Writes
  // the answer (200 or 304) into `res`, or returns the problem.
  std::optional<ProblemInfo> answerRender(const httplib::Request& req, httplib::Response& res,
                                          std::shared_ptr<const Upload> up, const api::RenderParams& params,
                                          const engine::Deadline& deadline, json* log_line,
                                          std::vector<engine::StageTime>* timings, std::string* model_hash);

  void healthRoutes(GuardedServer& s);
  void routes();
  void preflight(const httplib::Request& req, httplib::Response& res);
  void thumbnails(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader);
};

std::optional<ProblemInfo> Service::Impl::authenticate(const httplib::Request& req, httplib::Response& res) {
  if (config.api_keys.empty()) return std::nullopt;
  // The scheme is case-insensitive (RFC 9110 §11.1); keys are compared in constant time.
  const auto token = bearerToken(req.get_header_value("Authorization"));
  bool ok = false;
  if (token)
    for (const auto& k : config.api_keys) ok |= constantTimeEqual(*token, k);
  if (ok) return std::nullopt;
  res.set_header("WWW-Authenticate", "Bearer");
  metrics.rejection("unauthorized");
  return ProblemInfo{401, "unauthorized", "Unauthorized", "a valid 'Authorization: Bearer KEY' header is required"};
}

std::variant<api::RenderParams, ProblemInfo> Service::Impl::negotiate(const api::KeyValues& query,
                                                                      const std::string& accept,
                                                                      std::optional<engine::Format> format) {
  auto params = api::parseRenderParams(query);
  if (!params) return problemFor(params.error());
  if (format) {
    if (!params->formats.empty())
      return ProblemInfo{400, "invalid_parameter", "A request parameter is invalid",
                         "parameter 'format': this URL names its format by its extension"};
    params->formats.push_back(*format);
  } else if (params->formats.empty()) {
    auto f = negotiateFormat(accept);
    if (!f) return ProblemInfo{406, "not_acceptable", "Not acceptable",
                               "Accept must allow image/png, image/svg+xml or application/json (or use format=)"};
    params->formats.push_back(*f);
  }
  if (!params->resolution && config.resolution != 0) params->resolution = config.resolution;
  return std::move(*params);
}

std::optional<ProblemInfo> Service::Impl::receive(const httplib::Request& req, const httplib::ContentReader& reader,
                                                  Upload* up) {
  if (auto refused = checkContentType(req.get_header_value("Content-Type"))) return refused;
  if (auto refused = readUpload(config, req, reader, up)) {
    if (refused->status == 413) metrics.rejection("body_too_large");
    if (refused->status == 408) metrics.rejection("body_timeout");
    return refused;
  }
  GuardedServer::noteBodyComplete();
  return std::nullopt;
}

void Service::Impl::thumbnails(const httplib::Request& req, httplib::Response& res,
                               const httplib::ContentReader& reader) {
  const auto started = Clock::now();
  const auto deadline = engine::Deadline(started + std::chrono::milliseconds(config.deadline_ms));
  const std::string rid = requestIdOf(req);
  res.set_header("X-Request-Id", rid);
  cors(req, res);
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

  // 1. Authenticate. 2. Negotiate: parameters (from the raw query: values may hold '='), format.
  if (auto refused = authenticate(req, res)) return fail(*refused);
  auto negotiated = negotiate(parseQuery(req.target), req.get_header_value("Accept"), std::nullopt);
  if (auto* refused = std::get_if<ProblemInfo>(&negotiated)) return fail(*refused);
  auto params = std::make_optional(std::get<api::RenderParams>(std::move(negotiated)));

  // 3. Receive the body.
  if (auto refused = receive(req, reader, &up)) return fail(*refused);

  // 4. Conditional request and cache, per representation; 5. a render worker until the deadline.
  auto shared_upload = std::make_shared<const Upload>(std::move(up));
  up.bytes = shared_upload->bytes;
  if (auto refused = answerRender(req, res, shared_upload, *params, deadline, &log_line, &timings, &model_hash))
    return fail(*refused);
  finish();
}

std::optional<ProblemInfo> Service::Impl::answerRender(const httplib::Request& req, httplib::Response& res,
                                                      std::shared_ptr<const Upload> up,
                                                      const api::RenderParams& params,
                                                      const engine::Deadline& deadline, json* log_line,
                                                      std::vector<engine::StageTime>* timings,
                                                      std::string* model_hash) {
  // 4. Conditional request and cache, per representation (the gzip one has its own ETag).
  const std::string media_type = answerMediaType(params);
  const bool gz = compressible(media_type) && acceptsGzip(req.get_header_value(kAcceptEncodingSeenAs));
  const std::string base_etag = etagFor(*up, api::canonicalParams(params));
  const std::string etag = gz ? base_etag.substr(0, base_etag.size() - 1) + "-gzip\"" : base_etag;
  *model_hash = base_etag.substr(1, 32);
  res.set_header("ETag", etag);
  res.set_header("Cache-Control", "public, max-age=31536000, immutable");
  res.set_header("Vary", vary());
  if (noneMatchHits(req.get_header_value("If-None-Match"), etag)) {
    res.status = 304;
    (*log_line)["cache"] = "not_modified";
    return std::nullopt;
  }
  auto answer = [&](const CachedResponse& r) {
    for (const auto& [k, v] : r.headers) res.set_header(k, v);
    res.status = 200;
    res.set_content(r.body, r.content_type);
  };
  if (config.cache_bytes > 0) {
    if (auto hit = cache.get(etag)) {
      metrics.cacheHit();
      answer(*hit);
      (*log_line)["cache"] = "hit";
      return std::nullopt;
    }
    metrics.cacheMiss();
  }

  // 5. Submit to a render worker and wait until the deadline.
  auto state = std::make_shared<JobState>();
  auto shared_upload = up;
  auto job_params = std::make_shared<api::RenderParams>(params);
  const unsigned render_threads = config.render_threads;
  const engine::Limits limits = config.limits;
  // A job that waited in the queue past 3/4 of its deadline is not started: it would most likely
  // time out, so it is answered 503 (retry elsewhere or later), not 504 (D-server-queue).
  const auto latest_start = deadline.at() - std::chrono::milliseconds(config.deadline_ms / 4);
  bool accepted = pool.trySubmit([state, shared_upload, job_params, render_threads, limits, deadline, latest_start, this] {
    {
      std::lock_guard<std::mutex> lock(state->mu);
      if (state->done) return;  // answered 503 while it waited in the queue
      if (Clock::now() > latest_start) {
        state->busy = true;
        state->done = true;
        state->cv.notify_all();
        return;
      }
      state->started = true;
    }
    RenderOutcome outcome = runRender(*shared_upload, *job_params, render_threads, limits, deadline);
    std::optional<engine::Error> error = std::move(outcome.error);
    std::shared_ptr<const CachedResponse> response = std::move(outcome.response);
    std::vector<engine::StageTime> stage_times = std::move(outcome.timings);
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
    return ProblemInfo{503, "busy", "Busy", "all workers are busy and the queue is full; retry shortly"};
  }

  std::unique_lock<std::mutex> lock(state->mu);
  state->cv.wait_until(lock, deadline.at(), [&] { return state->done; });
  if (!state->done) {
    // Still queued at the deadline: the job never started, so this is "busy", not a slow model;
    // the worker that reaches it later skips it (state->done).
    const bool never_started = !state->started;
    state->done = true;
    lock.unlock();
    if (never_started) {
      metrics.rejection("queue_timeout");
      res.set_header("Retry-After", "1");
      return ProblemInfo{503, "busy", "Busy", "the thumbnail waited for a worker until its deadline; retry shortly"};
    }
    metrics.rejection("deadline");
    return problemFor(engine::makeError(ErrorCode::kDeadlineExceeded, "the thumbnail was not finished within the deadline"));
  }
  if (state->busy) {
    lock.unlock();
    metrics.rejection("queue_timeout");
    res.set_header("Retry-After", "1");
    return ProblemInfo{503, "busy", "Busy", "the thumbnail waited for a worker for most of its deadline; retry shortly"};
  }
  *timings = state->timings;
  if (state->error) {
    if (state->error->code == ErrorCode::kInternal && !state->error->internal_message.empty())
      (*log_line)["internal"] = state->error->internal_message;
    if (state->error->code == ErrorCode::kDeadlineExceeded) metrics.rejection("deadline");
    auto p = problemFor(*state->error);
    lock.unlock();
    return p;
  }
  std::shared_ptr<const CachedResponse> response = state->response;
  lock.unlock();
  if (gz) {
    auto z = std::make_shared<CachedResponse>(*response);
    std::string packed = gzip(z->body);
    if (!packed.empty()) {
      z->body = std::move(packed);
      z->headers.emplace_back("Content-Encoding", "gzip");
    }
    response = std::move(z);
  }
  if (config.cache_bytes > 0) cache.put(etag, response);
  if (!timings->empty()) res.set_header("Server-Timing", serverTiming(*timings));
  answer(*response);
  return std::nullopt;
}

void Service::Impl::preflight(const httplib::Request& req, httplib::Response& res) {
  const std::string rid = requestIdOf(req);
  res.set_header("X-Request-Id", rid);
  res.set_header("Allow", "POST, OPTIONS");
  const std::string origin = req.get_header_value("Origin");
  if (origin.empty()) {
    res.status = 204;
    return;
  }
  if (!originAllowed(origin)) {
    problem(res, {403, "origin_not_allowed", "Origin not allowed", "this origin is not in the server's cors_origins"}, rid,
            req.path);
    return;
  }
  cors(req, res);
  res.set_header("Access-Control-Allow-Methods", "POST, OPTIONS");
  res.set_header("Access-Control-Allow-Headers", "Authorization, Content-Type, Accept, If-None-Match, X-Request-Id");
  res.set_header("Access-Control-Max-Age", "600");
  res.set_header("Vary", "Origin, Access-Control-Request-Method, Access-Control-Request-Headers");
  res.status = 204;
}

void Service::Impl::healthRoutes(GuardedServer& s) {
  auto simple = [this](const char* route, auto body) {
    return [this, route, body](const httplib::Request& req, httplib::Response& res) {
      const auto t = Clock::now();
      res.status = 200;
      body(req, res);
      metrics.request(route, res.status, secondsSince(t));
    };
  };
  s.Get("/healthz", simple("/healthz", [](const httplib::Request&, httplib::Response& res) {
          res.set_content("{\"status\":\"ok\"}", "application/json");
        }));
  s.Get("/readyz", simple("/readyz", [this](const httplib::Request&, httplib::Response& res) {
          const bool ok = ready();
          res.status = ok ? 200 : 503;
          res.set_content(ok ? "{\"status\":\"ready\"}" : (draining ? "{\"status\":\"draining\"}" : "{\"status\":\"wedged\"}"),
                          "application/json");
        }));
  s.Get("/metrics", simple("/metrics", [this](const httplib::Request&, httplib::Response& res) {
          res.set_content(metrics.render(pool.queued(), pool.running(), pool.workers(), cache.bytes(), cache.entries(),
                                         ready()),
                          "text/plain; version=0.0.4");
        }));
  s.Get("/v1/openapi.json", simple("/v1/openapi.json", [this](const httplib::Request& req, httplib::Response& res) {
          if (acceptsGzip(req.get_header_value(kAcceptEncodingSeenAs))) {
            res.set_header("Content-Encoding", "gzip");
            res.set_content(gzip(openapi), "application/json");
          } else {
            res.set_content(openapi, "application/json");
          }
          res.set_header("Vary", "Accept-Encoding");
        }));
  // Other methods on these routes: 405 with Allow (the body, if any, is not read: the connection
  // layer closes the connection after the answer).
  auto not_allowed = [this](const char* allow) {
    return [this, allow](const httplib::Request& req, httplib::Response& res, const httplib::ContentReader&) {
      res.set_header("Allow", allow);
      problem(res, {405, "method_not_allowed", "Method not allowed", std::string("this route allows ") + allow},
              requestIdOf(req), headerSafe(req.path, 200));
    };
  };
  for (const char* route : {"/healthz", "/readyz", "/metrics", "/v1/openapi.json"}) {
    s.Post(route, not_allowed("GET, HEAD"));
    s.Put(route, not_allowed("GET, HEAD"));
    s.Patch(route, not_allowed("GET, HEAD"));
    s.Delete(route, not_allowed("GET, HEAD"));
    s.Options(route, [](const httplib::Request&, httplib::Response& res) {
      res.set_header("Allow", "GET, HEAD, OPTIONS");
      res.status = 204;
    });
  }

  s.set_exception_handler([this](const httplib::Request& req, httplib::Response& res, std::exception_ptr) {
    problem(res, {500, "internal", "Internal error", "internal error"}, requestIdOf(req), headerSafe(req.path, 200));
  });
  // Errors produced by httplib itself (404, 413 before a handler, 400 from its parser) get a
  // problem+json body with a request id and a stable code too.
  s.set_error_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // a handler already wrote its answer (problem+json, /readyz)
    const std::string code = problemCodeFor(res.status), title = statusTitle(res.status);
    std::string detail = title;
    if (res.status == 404) {
      detail = "no such route: " + headerSafe(req.path, 200);
    } else if (res.status == 413) {
      detail = "the request body exceeds " + std::to_string(config.max_body_bytes) + " bytes";
      metrics.rejection("body_too_large");
    }
    problem(res, {res.status, code, title, detail}, requestIdOf(req), headerSafe(req.path, 200));
    if (req.path != "/v1/thumbnails") metrics.request("other", res.status, 0);
  });
}

void Service::Impl::routes() {
  http.set_tcp_nodelay(true);
  http.set_payload_max_length(config.max_body_bytes);
  healthRoutes(http);
  if (admin) healthRoutes(*admin);
  if (config.playground) {
    // The page only talks to this origin (CSP connect-src 'self'); its images are blob: URLs.
    auto page = [this](const httplib::Request&, httplib::Response& res) {
      const auto t = Clock::now();
      res.status = 200;
      res.set_header("Content-Security-Policy",
                     "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src 'self' blob: data:; "
                     "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'");
      res.set_header("X-Content-Type-Options", "nosniff");
      res.set_header("Cache-Control", "no-cache");
      res.set_header("Referrer-Policy", "no-referrer");
      res.set_content(kPlaygroundHtml, "text/html; charset=utf-8");
      metrics.request("/playground", res.status, secondsSince(t));
    };
    http.Get("/", page);
    http.Get("/playground", page);
  }
  http.Post("/v1/thumbnails", [this](const httplib::Request& req, httplib::Response& res,
                                     const httplib::ContentReader& reader) { thumbnails(req, res, reader); });
  http.Options("/v1/thumbnails", [this](const httplib::Request& req, httplib::Response& res) { preflight(req, res); });
  auto not_allowed = [this](const httplib::Request& req, httplib::Response& res) {
    res.set_header("Allow", "POST, OPTIONS");
    problem(res, {405, "method_not_allowed", "Method not allowed", "this route allows POST, OPTIONS"},
            requestIdOf(req), headerSafe(req.path, 200));
  };
  http.Get("/v1/thumbnails", not_allowed);
  auto not_allowed_body = [not_allowed](const httplib::Request& req, httplib::Response& res,
                                        const httplib::ContentReader&) { not_allowed(req, res); };
  http.Put("/v1/thumbnails", not_allowed_body);
  http.Patch("/v1/thumbnails", not_allowed_body);
  http.Delete("/v1/thumbnails", not_allowed_body);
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
  if (impl_->admin) impl_->admin->stop();
  if (impl_->admin_thread.joinable()) impl_->admin_thread.join();
  impl_->pool.shutdown();
}

int Service::bind() {
  auto& c = impl_->config;
  int port = -1;
  if (c.port == 0) port = impl_->http.bind_to_any_port(c.host);
  else port = impl_->http.bind_to_port(c.host, c.port) ? c.port : -1;
  if (port < 0 || !impl_->admin) return port;
  if (c.admin_port == 0) impl_->admin_port = impl_->admin->bind_to_any_port(c.host);
  else impl_->admin_port = impl_->admin->bind_to_port(c.host, c.admin_port) ? c.admin_port : -1;
  return impl_->admin_port < 0 ? -1 : port;
}

int Service::adminPort() const { return impl_->admin ? impl_->admin_port : -1; }

bool Service::serve() {
  if (impl_->admin) impl_->admin_thread = std::thread([impl = impl_.get()] { impl->admin->listen_after_bind(); });
  bool ok = impl_->http.listen_after_bind();
  impl_->pool.shutdown();  // finishes queued jobs (their HTTP threads have already answered)
  if (impl_->admin) impl_->admin->stop();
  if (impl_->admin_thread.joinable()) impl_->admin_thread.join();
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
