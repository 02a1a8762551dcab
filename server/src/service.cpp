// SPDX-License-Identifier: GPL-3.0-or-later
#include "service.h"

#include <httplib.h>
#include <dirent.h>
#include <malloc.h>
#include <sys/resource.h>
#include <unistd.h>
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
#include "jobs.h"
#include "model_store.h"
#include "metrics.h"
#include "negotiate.h"
#include "render_job.h"
#include "result_cache.h"
#include "shared_store.h"
#include "upload.h"
#include "worker_pool.h"

namespace bwthumb::server {

extern const char kOpenApiText[];
extern const char kPlaygroundHtml[];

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
  // The render parameters are components shared by every route that renders (api/param_table.h).
  for (const auto& spec : api::paramTable()) {
    if (spec.limit.empty()) continue;
    auto& p = doc["components"]["parameters"][std::string(spec.name)];
    const uint32_t bound = spec.limit == "max_output_side" ? l.max_output_side : l.max_internal_side;
    if (spec.list)  // a comma list is a string: state the bound of each item
      p["description"] = p.value("description", "") + " Each at most " + std::to_string(bound) + ".";
    else
      p["schema"]["maximum"] = bound;
  }
  doc["info"]["x-bwthumb-limits"] = {
      {"max_body_bytes", c.max_body_bytes},       {"max_input_bytes", l.max_input_bytes},
      {"max_parts", c.max_parts},                 {"max_triangles", l.max_triangles},
      {"max_nodes", l.max_nodes},                 {"max_decoded_bytes", l.max_decoded_bytes},
      {"max_internal_side", l.max_internal_side}, {"max_output_side", l.max_output_side},
      {"max_outputs", l.max_outputs},             {"max_header_bytes", c.max_header_bytes},
      {"max_fill_voxels", l.max_fill_voxels},     {"max_fill_triangles", l.max_fill_triangles},
      {"max_fill_bytes", l.max_fill_bytes},
      {"max_headers", c.max_headers},             {"max_connections", c.max_connections},
      {"deadline_ms", c.deadline_ms},             {"header_timeout_ms", c.header_timeout_ms},
      {"body_timeout_ms", c.body_timeout_ms},     {"read_timeout_ms", c.read_timeout_ms}};
  // Whether results, models and jobs are shared (the address is not published).
  doc["info"]["x-bwthumb-shared-store"] = {{"enabled", !c.redis_url.empty()},
                                           {"redis_timeout_ms", c.redis_timeout_ms},
                                           {"redis_cache_ttl_ms", c.redis_cache_ttl_ms},
                                           {"redis_cache_max_entry_bytes", c.redis_cache_max_entry_bytes}};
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

// ISO 8601 UTC with milliseconds ("" for the epoch: not set).
std::string isoTime(std::chrono::system_clock::time_point t) {
  if (t == std::chrono::system_clock::time_point{}) return "";
  const time_t secs = std::chrono::system_clock::to_time_t(t);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count() % 1000;
  std::tm g{};
  gmtime_r(&secs, &g);
  char buf[40];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &g);
  char out[48];
  std::snprintf(out, sizeof out, "%s.%03dZ", buf, static_cast<int>(ms));
  return out;
}

// Prometheus process metrics (the names of the standard client libraries) and the build.
std::string processMetrics() {
  std::string out;
  long pages = 0, resident = 0;
  if (FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const double cpu = ru.ru_utime.tv_sec + ru.ru_utime.tv_usec / 1e6 + ru.ru_stime.tv_sec + ru.ru_stime.tv_usec / 1e6;
  size_t fds = 0;
  if (DIR* d = opendir("/proc/self/fd")) {
    while (readdir(d)) ++fds;
    closedir(d);
    fds = fds >= 3 ? fds - 3 : 0;  // ".", ".." and the directory's own descriptor
  }
  static const double start = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  char buf[768];
  std::snprintf(buf, sizeof buf,
                "# HELP bwthumb_build_info The running build.\n# TYPE bwthumb_build_info gauge\n"
                "bwthumb_build_info{version=\"%s\",compiler=\"%s\"} 1\n"
                "# HELP process_resident_memory_bytes Resident memory.\n# TYPE process_resident_memory_bytes gauge\n"
                "process_resident_memory_bytes %ld\n"
                "# HELP process_cpu_seconds_total User and system CPU time.\n# TYPE process_cpu_seconds_total counter\n"
                "process_cpu_seconds_total %.3f\n"
                "# HELP process_open_fds Open file descriptors.\n# TYPE process_open_fds gauge\nprocess_open_fds %zu\n"
                "# HELP process_start_time_seconds Start time (Unix seconds).\n# TYPE process_start_time_seconds gauge\n"
                "process_start_time_seconds %.0f\n",
                kEngineVersion, __VERSION__, resident * sysconf(_SC_PAGESIZE), cpu, fds, start);
  return buf;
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
        job_pool(config.job_workers, config.job_queue, std::chrono::milliseconds(config.idle_trim_ms)),
        shared(sharedStoreFor(config)),
        jobs(config.max_jobs, std::chrono::milliseconds(config.job_ttl_ms), shared.get()),
        models(config.model_dir, config.model_store_bytes, shared.get()),
        cache(config.cache_bytes, shared.get(),
              SharedCacheOptions{std::chrono::milliseconds(config.redis_cache_ttl_ms), config.redis_cache_max_entry_bytes}),
        prepared(config.prepared_cache_bytes),
        openapi(servedOpenApi(config)) {
    live_ = liveOf(config);
    if (config.admin_port >= 0)
      admin = std::make_unique<GuardedServer>(connectionLimits(config, true), problemBodyFn(), refusalFn());
    if (shared) startSharedJobs();
  }
  // redis_url: this instance's job workers also take jobs any instance queued (JobStore::Runner).
  void startSharedJobs() {
    jobs.startShared(
        {[this] { return job_pool.queued() == 0 && job_pool.running() < job_pool.workers(); },
         [this](std::shared_ptr<Job> job, std::shared_ptr<const Upload> up, const api::KeyValues& query) {
           auto negotiated = negotiate(query, "", std::nullopt);
           if (auto* refused = std::get_if<ProblemInfo>(&negotiated)) {
             finishJob(*job, JobStatus::kFailed, *refused, nullptr, {});
             return true;
           }
           return job_pool.trySubmit([this, job, up, params = std::get<api::RenderParams>(std::move(negotiated))] {
             runJob(job, up, params);
           });
         }});
  }

  ServerConfig config;  // as at start-up; the keys SIGHUP may change are read through live()
  // The options SIGHUP reloads (Service::reload): read through live(), swapped whole.
  struct Live {
    std::vector<std::string> api_keys, url_signing_keys, cors_origins, callback_hosts;
    bool log_requests = true;
  };
  mutable std::mutex live_mu;
  std::shared_ptr<const Live> live_;  // guarded by live_mu
  std::shared_ptr<const Live> live() const {
    std::lock_guard<std::mutex> lock(live_mu);
    return live_;
  }
  static std::shared_ptr<const Live> liveOf(const ServerConfig& c) {
    return std::make_shared<const Live>(Live{c.api_keys, c.url_signing_keys, c.cors_origins, c.callback_hosts, c.log_requests});
  }
  Metrics metrics;
  GuardedServer http;
  std::unique_ptr<GuardedServer> admin;  // /healthz, /readyz, /metrics on their own threads
  int admin_port = -1;
  std::thread admin_thread;
  WorkerPool pool;
  WorkerPool job_pool;  // asynchronous jobs: their own workers, so heavy jobs never hold a sync slot
  std::unique_ptr<SharedStore> shared;  // redis_url: Redis behind jobs, models and cache; else null
  static std::unique_ptr<SharedStore> sharedStoreFor(const ServerConfig& c) {
    if (c.redis_url.empty()) return nullptr;
    SharedStoreOptions o;
    o.address = *parseRedisUrl(c.redis_url);  // validated by applyConfigValue
    o.timeout = std::chrono::milliseconds(c.redis_timeout_ms);
    o.prefix = c.redis_prefix;
    return std::make_unique<SharedStore>(std::move(o));
  }
  JobStore jobs;
  ModelStore models;
  ResultCache cache;
  api::PreparedCache prepared;  // recent Prepared models by content hash (prepared_cache_bytes)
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
    if (!live()->log_requests) return;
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
    for (const auto& o : live()->cors_origins)
      if (o == "*" || o == origin) return true;
    return false;
  }
  // CORS response headers for an allowed Origin (none configured: nothing is added).
  void cors(const httplib::Request& req, httplib::Response& res) const {
    const std::string origin = req.get_header_value("Origin");
    if (origin.empty() || !originAllowed(origin)) return;
    const auto l = live();
    const bool any = std::find(l->cors_origins.begin(), l->cors_origins.end(), "*") != l->cors_origins.end();
    res.set_header("Access-Control-Allow-Origin", any ? "*" : headerSafe(origin, 256));
    res.set_header("Access-Control-Expose-Headers",
                   "ETag, X-Request-Id, X-Bwthumb-Warnings, X-Bwthumb-View, Server-Timing, Retry-After, Content-Disposition");
  }
  std::string vary() const { return live()->cors_origins.empty() ? "Accept, Accept-Encoding" : "Accept, Accept-Encoding, Origin"; }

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
  bool answerFromCache(const httplib::Request& req, httplib::Response& res, const std::string& etag, json* log_line);
  std::variant<RenderOutcome, ProblemInfo> submit(httplib::Response& res, std::shared_ptr<const Upload> up,
                                                  const api::RenderParams& params, const engine::Deadline& deadline);
  void deliver(httplib::Response& res, std::shared_ptr<const CachedResponse> response, const std::string& etag,
               bool gz, const std::vector<engine::StageTime>& timings);

  // Asynchronous jobs (POST/GET/DELETE /v1/jobs...) and content-addressed models (/v1/models...).
  void createJob(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader);
  void jobRoute(const httplib::Request& req, httplib::Response& res);
  void runJob(const std::shared_ptr<Job>& job, std::shared_ptr<const Upload> up, api::RenderParams params);
  void notify(const std::shared_ptr<Job>& job);
  void putModel(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader);
  void getModel(const httplib::Request& req, httplib::Response& res);
  void modelThumbnail(const httplib::Request& req, httplib::Response& res);
  std::optional<ProblemInfo> checkSignature(const httplib::Request& req) const;

  void healthRoutes(GuardedServer& s);
  void routes();
  void preflight(const httplib::Request& req, httplib::Response& res);
  void thumbnails(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader);
};

std::optional<ProblemInfo> Service::Impl::authenticate(const httplib::Request& req, httplib::Response& res) {
  const auto l = live();
  if (l->api_keys.empty()) return std::nullopt;
  // The scheme is case-insensitive (RFC 9110 §11.1); keys are compared in constant time.
  const auto token = bearerToken(req.get_header_value("Authorization"));
  bool ok = false;
  if (token)
    for (const auto& k : l->api_keys) ok |= constantTimeEqual(*token, k);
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
  const bool fill = params->style == api::Style::kFill;
  if (format) {
    if (!params->formats.empty())
      return ProblemInfo{400, "invalid_parameter", "A request parameter is invalid",
                         "parameter 'format': this URL names its format by its extension"};
    if (*format == engine::Format::kGlb && !fill && params->style != api::Style::kExoskeleton)
      return ProblemInfo{400, "invalid_parameter", "A request parameter is invalid",
                         "a .glb model is made only by style=fill and style=exoskeleton"};
    params->formats.push_back(*format);
  } else if (params->formats.empty()) {
    auto f = negotiateFormat(accept, fill);
    if (!f) return ProblemInfo{406, "not_acceptable", "Not acceptable",
                               fill ? "Accept must allow image/png, image/svg+xml, application/json or "
                                      "model/gltf-binary (or use format=)"
                                    : "Accept must allow image/png, image/svg+xml or application/json (or use format=)"};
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
  json log_line{{"time", isoTime(std::chrono::system_clock::now())}, {"request_id", rid}, {"route", "/v1/thumbnails"},
                {"method", req.method}, {"client", req.remote_addr}};
  std::string model_hash;
  std::vector<engine::StageTime> timings;
  std::string error_code;
  Upload up;
  std::optional<api::RenderParams> params;

  auto finish = [&] {
    double secs = secondsSince(started);
    metrics.request("/v1/thumbnails", res.status, secs);
    log_line["status"] = res.status;
    log_line["bytes_in"] = up.bytes;
    log_line["bytes_out"] = res.body.size();
    log_line["ms"] = secs * 1000;
    if (!model_hash.empty()) log_line["model_hash"] = model_hash;
    if (params) log_line["params"] = api::canonicalParams(*params);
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
  params = std::get<api::RenderParams>(std::move(negotiated));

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
  if (answerFromCache(req, res, etag, log_line)) return std::nullopt;

  // 5. Submit to a render worker and wait until the deadline; 6. deliver.
  auto outcome = submit(res, std::move(up), params, deadline);
  if (auto* refused = std::get_if<ProblemInfo>(&outcome)) return *refused;
  RenderOutcome& done = std::get<RenderOutcome>(outcome);
  *timings = done.timings;
  if (done.error) {
    if (done.error->code == ErrorCode::kInternal && !done.error->internal_message.empty())
      (*log_line)["internal"] = done.error->internal_message;
    if (done.error->code == ErrorCode::kDeadlineExceeded) metrics.rejection("deadline");
    return problemFor(*done.error);
  }
  deliver(res, std::move(done.response), etag, gz, *timings);
  return std::nullopt;
}

// 4. Conditional request and the result cache: true when answered (304 or a cached body).
bool Service::Impl::answerFromCache(const httplib::Request& req, httplib::Response& res, const std::string& etag,
                                    json* log_line) {
  if (noneMatchHits(req.get_header_value("If-None-Match"), etag)) {
    res.status = 304;
    (*log_line)["cache"] = "not_modified";
    return true;
  }
  auto answer = [&](const CachedResponse& r) {
    for (const auto& [k, v] : r.headers) res.set_header(k, v);
    res.status = 200;
    res.set_content(r.body, r.content_type);
  };
  if (config.cache_bytes > 0) {
    CacheLevel level = CacheLevel::kMiss;
    if (auto hit = cache.get(etag, &level)) {
      metrics.cacheHit();
      answer(*hit);
      res.set_header("X-Cache", level == CacheLevel::kShared ? "hit-shared" : "hit");
      (*log_line)["cache"] = level == CacheLevel::kShared ? "hit_shared" : "hit";
      return true;
    }
    metrics.cacheMiss();
  }
  res.set_header("X-Cache", "miss");
  return false;
}

// 5. Runs the render on a worker and waits until the deadline. A ProblemInfo when the job was
// refused (queue full, queued past its deadline), otherwise the worker's outcome.
std::variant<RenderOutcome, ProblemInfo> Service::Impl::submit(httplib::Response& res,
                                                               std::shared_ptr<const Upload> up,
                                                               const api::RenderParams& params,
                                                               const engine::Deadline& deadline) {
  auto state = std::make_shared<JobState>();
  auto shared_upload = up;
  auto job_params = std::make_shared<api::RenderParams>(params);
  const unsigned render_threads = config.render_threads;
  const engine::Limits limits = config.limits;
  // A job that waited in the queue past 3/4 of its deadline is not started: it would most likely
  // time out, so it is answered 503 (retry elsewhere or later), not 504 (D-server-3).
  // Only a job that waits behind others can be refused so: one taken by an idle worker starts
  // whatever its deadline (a tiny deadline_ms is then a 504, as asked).
  const bool behind_others = pool.queued() > 0 || pool.running() >= pool.workers();
  const auto latest_start = deadline.at() - std::chrono::milliseconds(config.deadline_ms / 4);
  bool accepted = pool.trySubmit([state, shared_upload, job_params, render_threads, limits, deadline, latest_start,
                                  behind_others, this] {
    {
      std::lock_guard<std::mutex> lock(state->mu);
      if (state->done) return;  // answered 503 while it waited in the queue
      if (behind_others && Clock::now() > latest_start) {
        state->busy = true;
        state->done = true;
        state->cv.notify_all();
        return;
      }
      state->started = true;
    }
    RenderOutcome outcome = runRender(*shared_upload, *job_params, render_threads, limits, deadline, &prepared);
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
  RenderOutcome outcome;
  outcome.error = std::move(state->error);
  outcome.response = std::move(state->response);
  outcome.timings = std::move(state->timings);
  return outcome;
}

// 6. The rendered body: gzip when negotiated, into the result cache, with its Server-Timing.
void Service::Impl::deliver(httplib::Response& res, std::shared_ptr<const CachedResponse> response,
                            const std::string& etag, bool gz, const std::vector<engine::StageTime>& timings) {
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
  if (!timings.empty()) res.set_header("Server-Timing", serverTiming(timings));
  for (const auto& [k, v] : response->headers) res.set_header(k, v);
  res.status = 200;
  res.set_content(response->body, response->content_type);
}

namespace {

// Nominal stage count of one job (analysis: load, weld, congruence, render, patches; one output
// set: optimise, realise, encode): progress is stages_done / kNominalStages, 1 when done.
constexpr unsigned kNominalStages = 8;

// The job's public record. The caller holds job.mu.
json jobJson(const Job& job) {
  json j{{"id", job.id},
         {"status", jobStatusName(job.status)},
         {"created", isoTime(job.created)},
         {"model_sha256", job.model_hash},
         {"etag", job.etag},
         {"location", "/v1/jobs/" + job.id},
         {"result", "/v1/jobs/" + job.id + "/result"}};
  double progress = job.status == JobStatus::kDone ? 1.0 : std::min(0.95, double(job.stages_done) / kNominalStages);
  j["progress"] = {{"stage", job.stage}, {"stages_done", job.stages_done}, {"fraction", progress}};
  if (job.started != std::chrono::system_clock::time_point{}) j["started"] = isoTime(job.started);
  if (job.ended()) j["finished"] = isoTime(job.finished);
  if (job.problem)
    j["problem"] = {{"status", job.problem->status}, {"code", job.problem->code}, {"title", job.problem->title},
                    {"detail", job.problem->detail}};
  if (!job.timings.empty()) j["timings_ms"] = api::timingsJson(job.timings);
  if (!job.callback.empty()) j["callback"] = job.callback;
  return j;
}

// "http[s]://host:port/path" -> {"http[s]://host:port", "/path"} when host:port is in `allowed`.
std::optional<std::pair<std::string, std::string>> allowedCallback(const std::string& url,
                                                                   const std::vector<std::string>& allowed) {
  const bool https = url.rfind("https://", 0) == 0;
  if (!https && url.rfind("http://", 0) != 0) return std::nullopt;
  const size_t host_at = https ? 8 : 7;
  const size_t slash = url.find('/', host_at);
  const std::string host_port = url.substr(host_at, slash == std::string::npos ? std::string::npos : slash - host_at);
  if (host_port.empty() || host_port.find_first_of("@?# ") != std::string::npos) return std::nullopt;
  if (std::find(allowed.begin(), allowed.end(), host_port) == allowed.end()) return std::nullopt;
  for (char c : url)
    if (static_cast<unsigned char>(c) <= 0x20 || c == 0x7f) return std::nullopt;
  return std::make_pair(url.substr(0, host_at + host_port.size()), slash == std::string::npos ? "/" : url.substr(slash));
}

// The string a GET model URL's signature covers: "GET\n" path "\n" the query without `sig`, its
// pairs sorted and joined as key=value with '&' (values as decoded). docs/deploy.md shows a signer.
std::string signedString(const std::string& path, const api::KeyValues& query) {
  std::vector<std::pair<std::string, std::string>> kv;
  for (const auto& p : query)
    if (p.first != "sig") kv.push_back(p);
  std::sort(kv.begin(), kv.end());
  std::string s = "GET\n" + path + "\n";
  for (size_t i = 0; i < kv.size(); ++i) s += (i ? "&" : "") + kv[i].first + "=" + kv[i].second;
  return s;
}

}  // namespace

void Service::Impl::createJob(const httplib::Request& req, httplib::Response& res,
                              const httplib::ContentReader& reader) {
  const std::string rid = requestIdOf(req);
  res.set_header("X-Request-Id", rid);
  cors(req, res);
  auto fail = [&](const ProblemInfo& p) {
    problem(res, p, rid, req.path);
    metrics.request("/v1/jobs", res.status, 0);
  };
  if (auto refused = authenticate(req, res)) return fail(*refused);
  api::KeyValues query = parseQuery(req.target), render_query;
  std::string callback;
  for (auto& kv : query) {
    if (kv.first == "callback") callback = kv.second;
    else render_query.push_back(std::move(kv));
  }
  if (!callback.empty() && !allowedCallback(callback, live()->callback_hosts))
    return fail({400, "callback_not_allowed", "Callback not allowed",
                 "a callback must be http(s)://HOST:PORT/... with HOST:PORT in the server's callback_hosts"});
  auto negotiated = negotiate(render_query, req.get_header_value("Accept"), std::nullopt);
  if (auto* refused = std::get_if<ProblemInfo>(&negotiated)) return fail(*refused);
  api::RenderParams params = std::get<api::RenderParams>(std::move(negotiated));
  Upload received;
  if (auto refused = receive(req, reader, &received)) return fail(*refused);
  auto up = std::make_shared<const Upload>(std::move(received));

  auto job = std::make_shared<Job>();
  job->id = newRequestId();
  job->canonical = api::canonicalParams(params);
  job->etag = etagFor(*up, job->canonical);
  job->model_hash = modelHash(*up);
  job->callback = callback;
  job->created = std::chrono::system_clock::now();
  if (!jobs.add(job)) {
    metrics.rejection("jobs_full");
    res.set_header("Retry-After", "5");
    return fail({503, "busy", "Busy", "the server holds max_jobs jobs; retry later"});
  }
  if (config.cache_bytes > 0) {
    if (auto hit = cache.get(job->etag)) {  // rendered before: the job is done at once
      metrics.cacheHit();
      finishJob(*job, JobStatus::kDone, std::nullopt, hit, {});
    }
  }
  bool done = false;
  {
    std::lock_guard<std::mutex> lock(job->mu);
    done = job->ended();
  }
  if (!done && !jobs.submit(job, up, effectiveQuery(render_query, params), [&] {
        return job_pool.trySubmit([this, job, up, params] { runJob(job, up, params); });
      })) {
    jobs.erase(job->id);
    metrics.rejection("job_queue_full");
    res.set_header("Retry-After", "5");
    return fail({503, "busy", "Busy", "the job queue is full; retry later"});
  }
  if (done) notify(job);
  res.status = 202;
  res.set_header("Location", "/v1/jobs/" + job->id);
  res.set_header("Cache-Control", "no-store");
  {
    std::lock_guard<std::mutex> lock(job->mu);
    res.set_content(jobJson(*job).dump(), "application/json");
  }
  metrics.request("/v1/jobs", res.status, 0);
}

void Service::Impl::runJob(const std::shared_ptr<Job>& job, std::shared_ptr<const Upload> up, api::RenderParams params) {
  {
    std::lock_guard<std::mutex> lock(job->mu);
    if (job->ended()) return;  // cancelled while queued
    job->status = JobStatus::kRunning;
    job->started = std::chrono::system_clock::now();
  }
  auto observer = std::make_shared<const engine::Deadline::StageObserver>([job](const char* stage) {
    std::lock_guard<std::mutex> lock(job->mu);
    job->stage = stage;
    job->stages_done++;
  });
  const auto deadline = engine::Deadline::after(std::chrono::milliseconds(config.job_deadline_ms))
                            .withCancel(job->cancel)
                            .withObserver(observer);
  RenderOutcome outcome = runRender(*up, params, config.render_threads, config.limits, deadline, &prepared);
  for (const auto& t : outcome.timings) metrics.stage(t.name, t.ms / 1000);
  if (job->cancel->load()) {
    finishJob(*job, JobStatus::kCancelled, ProblemInfo{410, "job_cancelled", "Job cancelled", "the job was cancelled"},
              nullptr, std::move(outcome.timings));
  } else if (outcome.error) {
    finishJob(*job, JobStatus::kFailed, problemFor(*outcome.error), nullptr, std::move(outcome.timings));
  } else {
    if (config.cache_bytes > 0) cache.put(job->etag, outcome.response);
    finishJob(*job, JobStatus::kDone, std::nullopt, outcome.response, std::move(outcome.timings));
  }
  notify(job);
}

void Service::Impl::notify(const std::shared_ptr<Job>& job) {
  if (job->callback.empty()) return;
  auto target = allowedCallback(job->callback, live()->callback_hosts);
  if (!target) return;
  std::string body;
  {
    std::lock_guard<std::mutex> lock(job->mu);
    body = jobJson(*job).dump();
  }
  httplib::Client client(target->first);
  client.set_connection_timeout(5, 0);
  client.set_read_timeout(5, 0);
  client.set_write_timeout(5, 0);
  client.set_follow_location(false);
  auto r = client.Post(target->second, httplib::Headers{{"X-Bwthumb-Job", job->id}}, body, "application/json");
  metrics.request("callback", r ? r->status : 0, 0);
  if (!r || r->status >= 300)
    log({{"job", job->id}, {"callback", job->callback}, {"callback_status", r ? r->status : 0}});
}

void Service::Impl::jobRoute(const httplib::Request& req, httplib::Response& res) {
  const std::string rid = requestIdOf(req);
  res.set_header("X-Request-Id", rid);
  cors(req, res);
  const std::string route = req.matches.size() > 2 && req.matches[2].length() ? "/v1/jobs/{id}/result" : "/v1/jobs/{id}";
  auto done = [&] { metrics.request(route, res.status, 0); };
  auto fail = [&](const ProblemInfo& p) {
    problem(res, p, rid, req.path);
    done();
  };
  if (auto refused = authenticate(req, res)) return fail(*refused);
  const std::string id = req.matches.size() > 1 ? std::string(req.matches[1]) : std::string();
  auto job = jobs.find(id);
  if (!job) return fail({404, "job_not_found", "No such job", "no job " + id + " (unknown, or expired after job_ttl_ms)"});
  std::unique_lock<std::mutex> lock(job->mu);
  if (req.method == "DELETE") {
    if (job->ended()) {
      lock.unlock();
      jobs.erase(id);
      res.status = 204;
      return done();
    }
    jobs.requestCancel(*job);
    const bool queued = job->status == JobStatus::kQueued;
    lock.unlock();
    // A queued job ends now; a running one at the pipeline's next check.
    if (queued)
      finishJob(*job, JobStatus::kCancelled, ProblemInfo{410, "job_cancelled", "Job cancelled", "the job was cancelled"},
                nullptr, {});
    lock.lock();
    res.status = 202;
    res.set_content(jobJson(*job).dump(), "application/json");
    return done();
  }
  res.set_header("Cache-Control", "no-store");
  if (route == "/v1/jobs/{id}") {
    res.status = 200;
    res.set_content(jobJson(*job).dump(), "application/json");
    return done();
  }
  // The result: the same body and headers as the synchronous route would have given.
  if (job->status == JobStatus::kQueued || job->status == JobStatus::kRunning) {
    res.set_header("Retry-After", "1");
    const ProblemInfo p{409, "job_not_finished", "Job not finished", std::string("the job is ") + jobStatusName(job->status)};
    lock.unlock();
    return fail(p);
  }
  if (job->status != JobStatus::kDone) {
    const ProblemInfo p = job->problem.value_or(ProblemInfo{500, "internal", "Internal error", "internal error"});
    lock.unlock();
    return fail(p);
  }
  auto response = job->response;
  const std::string etag = job->etag;
  lock.unlock();
  res.headers.erase("Cache-Control");
  res.set_header("ETag", etag);
  res.set_header("Cache-Control", "public, max-age=31536000, immutable");
  if (noneMatchHits(req.get_header_value("If-None-Match"), etag)) {
    res.status = 304;
    return done();
  }
  for (const auto& [k, v] : response->headers) res.set_header(k, v);
  res.status = 200;
  res.set_content(response->body, response->content_type);
  done();
}

void Service::Impl::putModel(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader) {
  const std::string rid = requestIdOf(req);
  res.set_header("X-Request-Id", rid);
  cors(req, res);
  auto fail = [&](const ProblemInfo& p) {
    problem(res, p, rid, headerSafe(req.path, 200));
    metrics.request("/v1/models/{sha256}", res.status, 0);
  };
  if (auto refused = authenticate(req, res)) return fail(*refused);
  const std::string sha = req.matches.size() > 1 ? std::string(req.matches[1]) : std::string();
  if (!validSha256(sha))
    return fail({400, "invalid_model_hash", "Invalid model hash", "the path names a model by 64 lower-case hex digits (SHA-256)"});
  Upload up;
  if (auto refused = receive(req, reader, &up)) return fail(*refused);
  const std::string actual = modelHash(up);
  if (actual != sha)
    return fail({400, "hash_mismatch", "Hash mismatch", "the body's SHA-256 is " + actual + ", not the one in the path"});
  auto stored = models.put(sha, up);
  if (!stored) return fail(problemFor(stored.error()));
  res.status = *stored ? 201 : 200;
  res.set_header("Location", "/v1/models/" + sha);
  json resources = json::array();
  for (const auto& [name, bytes] : up.resources) resources.push_back({{"name", name}, {"bytes", bytes.size()}});
  res.set_content(json{{"sha256", sha}, {"bytes", up.model.size()}, {"resources", resources}, {"created", *stored},
                       {"thumbnail", "/v1/models/" + sha + "/thumbnail.png"}}
                      .dump(),
                  "application/json");
  metrics.request("/v1/models/{sha256}", res.status, 0);
}

void Service::Impl::getModel(const httplib::Request& req, httplib::Response& res) {
  const std::string rid = requestIdOf(req);
  res.set_header("X-Request-Id", rid);
  cors(req, res);
  if (auto refused = authenticate(req, res)) return problem(res, *refused, rid, headerSafe(req.path, 200));
  const std::string sha = req.matches.size() > 1 ? std::string(req.matches[1]) : std::string();
  auto up = models.get(sha);
  if (!up) return problem(res, {404, "model_not_found", "No such model", "no model " + sha + " is stored (PUT it first)"}, rid, headerSafe(req.path, 200));
  json resources = json::array();
  for (const auto& [name, bytes] : up->resources) resources.push_back({{"name", name}, {"bytes", bytes.size()}});
  res.status = 200;
  res.set_header("Cache-Control", "public, max-age=31536000, immutable");
  res.set_content(json{{"sha256", sha}, {"bytes", up->model.size()}, {"resources", resources}}.dump(), "application/json");
}

std::optional<ProblemInfo> Service::Impl::checkSignature(const httplib::Request& req) const {
  const auto l = live();
  if (l->url_signing_keys.empty()) return std::nullopt;
  const auto query = parseQuery(req.target);
  std::string sig;
  for (const auto& [k, v] : query)
    if (k == "sig") sig = v;
  if (sig.empty()) return ProblemInfo{403, "signature_required", "Signature required", "this URL needs its sig= parameter"};
  const std::string message = signedString(req.path, query);
  bool ok = false;
  for (const auto& key : l->url_signing_keys) ok |= constantTimeEqual(hmacSha256Hex(key, message), sig);
  if (!ok) return ProblemInfo{403, "invalid_signature", "Invalid signature", "sig= does not match the path and parameters"};
  return std::nullopt;
}

void Service::Impl::modelThumbnail(const httplib::Request& req, httplib::Response& res) {
  const auto started = Clock::now();
  const std::string rid = requestIdOf(req);
  res.set_header("X-Request-Id", rid);
  cors(req, res);
  json log_line{{"time", isoTime(std::chrono::system_clock::now())}, {"request_id", rid},
                {"route", "/v1/models/{sha256}/thumbnail"}, {"method", req.method}, {"client", req.remote_addr}};
  std::vector<engine::StageTime> timings;
  std::string model_hash;
  auto finish = [&] {
    const double secs = secondsSince(started);
    metrics.request("/v1/models/{sha256}/thumbnail", res.status, secs);
    log_line["status"] = res.status;
    log_line["ms"] = secs * 1000;
    log(log_line);
  };
  auto fail = [&](const ProblemInfo& p) {
    log_line["error"] = p.code;
    problem(res, p, rid, headerSafe(req.path, 200));
    finish();
  };
  // Signed URLs stand for themselves (a CDN fetches them); without signing keys, the API key rule.
  if (live()->url_signing_keys.empty()) {
    if (auto refused = authenticate(req, res)) return fail(*refused);
  } else if (auto refused = checkSignature(req)) {
    metrics.rejection("signature");
    return fail(*refused);
  }
  const std::string sha = req.matches.size() > 1 ? std::string(req.matches[1]) : std::string();
  const std::string ext = req.matches.size() > 2 ? std::string(req.matches[2]) : std::string();
  const engine::Format format = ext == "svg" ? engine::Format::kSvg
                                : ext == "json" ? engine::Format::kJson
                                : ext == "gray.png" ? engine::Format::kGray
                                : ext == "glb" ? engine::Format::kGlb
                                                    : engine::Format::kPng;
  auto up = models.get(sha);
  if (!up) return fail({404, "model_not_found", "No such model", "no model " + sha + " is stored (PUT it first)"});
  api::KeyValues query;
  for (auto& kv : parseQuery(req.target))
    if (kv.first != "sig") query.push_back(std::move(kv));
  auto negotiated = negotiate(query, "", format);
  if (auto* refused = std::get_if<ProblemInfo>(&negotiated)) return fail(*refused);
  const auto deadline = engine::Deadline(started + std::chrono::milliseconds(config.deadline_ms));
  if (auto refused = answerRender(req, res, up, std::get<api::RenderParams>(negotiated), deadline, &log_line, &timings,
                                  &model_hash))
    return fail(*refused);
  finish();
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
  // Liveness: 503 once a render has run for 3 x deadline_ms + 30 s (a worker stuck inside a stage
  // that no deadline check reaches): a restart is the only cure. Readiness turns 503 earlier.
  s.Get("/healthz", simple("/healthz", [this](const httplib::Request&, httplib::Response& res) {
          const bool wedged = pool.wedged(std::chrono::milliseconds(3 * config.deadline_ms + 30'000));
          res.status = wedged ? 503 : 200;
          res.set_content(wedged ? "{\"status\":\"wedged\"}" : "{\"status\":\"ok\"}", "application/json");
        }));
  s.Get("/readyz", simple("/readyz", [this](const httplib::Request&, httplib::Response& res) {
          const bool ok = ready();
          res.status = ok ? 200 : 503;
          res.set_content(ok ? "{\"status\":\"ready\"}" : (draining ? "{\"status\":\"draining\"}" : "{\"status\":\"wedged\"}"),
                          "application/json");
        }));
  s.Get("/metrics", simple("/metrics", [this](const httplib::Request&, httplib::Response& res) {
          std::string text = metrics.render(pool.queued(), pool.running(), pool.workers(), cache.bytes(),
                                            cache.entries(), ready());
          text += "# HELP bwthumb_jobs Asynchronous job records held, by status.\n# TYPE bwthumb_jobs gauge\n";
          const auto counts = jobs.counts();
          for (auto st : {JobStatus::kQueued, JobStatus::kRunning, JobStatus::kDone, JobStatus::kFailed, JobStatus::kCancelled})
            text += std::string("bwthumb_jobs{status=\"") + jobStatusName(st) + "\"} " +
                    std::to_string(counts.count(st) ? counts.at(st) : 0) + "\n";
          const auto pc = prepared.stats();
          text += "# HELP bwthumb_prepared_cache_hits_total Requests that reused a prepared model (load, weld, congruence and sharp edges skipped).\n"
                  "# TYPE bwthumb_prepared_cache_hits_total counter\n"
                  "bwthumb_prepared_cache_hits_total " + std::to_string(pc.hits) + "\n";
          text += "# HELP bwthumb_prepared_cache_misses_total Requests that prepared their model.\n"
                  "# TYPE bwthumb_prepared_cache_misses_total counter\n"
                  "bwthumb_prepared_cache_misses_total " + std::to_string(pc.misses) + "\n";
          text += "# HELP bwthumb_prepared_cache_bytes Bytes held by prepared models.\n# TYPE bwthumb_prepared_cache_bytes gauge\n"
                  "bwthumb_prepared_cache_bytes " + std::to_string(pc.bytes) + "\n";
          text += "# HELP bwthumb_models_stored Content-addressed models held in memory.\n# TYPE bwthumb_models_stored gauge\n";
          text += "bwthumb_models_stored " + std::to_string(models.entries()) + "\n";
          if (shared) {
            text += shared->metricsText() + cache.metricsText();
            text += "# HELP bwthumb_shared_models_total Models read from (hit) or written to (stored) the shared store.\n"
                    "# TYPE bwthumb_shared_models_total counter\nbwthumb_shared_models_total{result=\"hit\"} " +
                    std::to_string(models.sharedHits()) + "\nbwthumb_shared_models_total{result=\"stored\"} " +
                    std::to_string(models.sharedWrites()) + "\n";
          }
          text += processMetrics();
          text += "# HELP bwthumb_queue_capacity Render jobs that may wait beyond the running ones (config queue).\n"
                  "# TYPE bwthumb_queue_capacity gauge\nbwthumb_queue_capacity " + std::to_string(config.queue) + "\n";
          text += "# HELP bwthumb_connections Open connections of the main listener (served or waiting for a thread).\n"
                  "# TYPE bwthumb_connections gauge\nbwthumb_connections{state=\"open\"} " +
                  std::to_string(http.openConnections()) + "\nbwthumb_connections{state=\"waiting\"} " +
                  std::to_string(http.waitingConnections()) + "\n";
          res.set_content(text, "text/plain; version=0.0.4");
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
  http.Post("/v1/jobs", [this](const httplib::Request& req, httplib::Response& res,
                               const httplib::ContentReader& reader) { createJob(req, res, reader); });
  const std::string job_path = R"(/v1/jobs/([0-9a-f]{24})(/result)?)";
  http.Get(job_path, [this](const httplib::Request& req, httplib::Response& res) { jobRoute(req, res); });
  http.Delete(job_path, [this](const httplib::Request& req, httplib::Response& res) { jobRoute(req, res); });
  http.Put(R"(/v1/models/([^/]+))", [this](const httplib::Request& req, httplib::Response& res,
                                           const httplib::ContentReader& reader) { putModel(req, res, reader); });
  http.Get(R"(/v1/models/([0-9a-f]{64}))", [this](const httplib::Request& req, httplib::Response& res) { getModel(req, res); });
  http.Get(R"(/v1/models/([0-9a-f]{64})/thumbnail\.(png|svg|json|gray\.png|glb))",
           [this](const httplib::Request& req, httplib::Response& res) { modelThumbnail(req, res); });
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
  impl_->job_pool.shutdown();
}

int Service::bind() {
  auto& c = impl_->config;
  int port = -1;
  if (c.port == 0) port = impl_->http.bind_to_any_port(c.host);
  else port = impl_->http.bind_to_port(c.host, c.port) ? c.port : -1;
  // Linux takes a second listen() as a new backlog for the bound socket.
  if (port >= 0) impl_->http.setBacklog(static_cast<int>(std::min(4096u, std::max(128u, c.max_connections))));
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
  impl_->jobs.cancelAll();  // asynchronous jobs live in this process only: stop them
  impl_->job_pool.shutdown();
  impl_->jobs.stopShared();  // after the pool: the final states are published
  if (impl_->admin) impl_->admin->stop();
  if (impl_->admin_thread.joinable()) impl_->admin_thread.join();
  return ok || impl_->stopped.load();
}

std::string Service::reload(const ServerConfig& fresh) {
  auto& c = impl_->config;
  {
    std::lock_guard<std::mutex> lock(impl_->live_mu);
    impl_->live_ = Impl::liveOf(fresh);
  }
  // What a reload does not change (listeners, pools, limits): named so the operator restarts.
  std::string needs_restart;
  auto differs = [&](const char* key, bool d) {
    if (d) needs_restart += std::string(needs_restart.empty() ? "" : ", ") + key;
  };
  differs("host/port/admin_port", fresh.host != c.host || fresh.port != c.port || fresh.admin_port != c.admin_port);
  differs("workers/queue/job_workers/job_queue",
          fresh.workers != c.workers || fresh.queue != c.queue || fresh.job_workers != c.job_workers || fresh.job_queue != c.job_queue);
  differs("http_threads/max_connections", fresh.http_threads != c.http_threads || fresh.max_connections != c.max_connections);
  differs("deadline_ms", fresh.deadline_ms != c.deadline_ms);
  differs("max_body_bytes", fresh.max_body_bytes != c.max_body_bytes);
  differs("cache_bytes", fresh.cache_bytes != c.cache_bytes);
  differs("prepared_cache_bytes", fresh.prepared_cache_bytes != c.prepared_cache_bytes);
  differs("redis_*", fresh.redis_url != c.redis_url || fresh.redis_prefix != c.redis_prefix ||
                        fresh.redis_timeout_ms != c.redis_timeout_ms || fresh.redis_cache_ttl_ms != c.redis_cache_ttl_ms ||
                        fresh.redis_cache_max_entry_bytes != c.redis_cache_max_entry_bytes);
  differs("limits", fresh.limits.max_triangles != c.limits.max_triangles || fresh.limits.max_nodes != c.limits.max_nodes ||
                        fresh.limits.max_input_bytes != c.limits.max_input_bytes ||
                        fresh.limits.max_decoded_bytes != c.limits.max_decoded_bytes ||
                        fresh.limits.max_output_side != c.limits.max_output_side);
  return needs_restart;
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
