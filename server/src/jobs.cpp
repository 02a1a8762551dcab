// SPDX-License-Identifier: GPL-3.0-or-later
#include "jobs.h"

#include <charconv>
#include <cstdlib>

#include "model_store.h"
#include "shared_store.h"

namespace bwthumb::server {

const char* jobStatusName(JobStatus s) {
  switch (s) {
    case JobStatus::kQueued: return "queued";
    case JobStatus::kRunning: return "running";
    case JobStatus::kDone: return "done";
    case JobStatus::kFailed: return "failed";
    case JobStatus::kCancelled: return "cancelled";
  }
  return "unknown";
}

void JobStore::sweepLocked() {
  const auto now = std::chrono::steady_clock::now();
  for (auto it = jobs_.begin(); it != jobs_.end();) {
    bool expired = false;
    {
      std::lock_guard<std::mutex> lock(it->second->mu);
      expired = it->second->ended() && now - it->second->ended_at >= ttl_;
    }
    // Erased after its lock is released: the erase may destroy the job (and its mutex).
    if (expired) it = jobs_.erase(it);
    else ++it;
  }
}

bool JobStore::add(std::shared_ptr<Job> job) {
  std::lock_guard<std::mutex> lock(mu_);
  if (jobs_.size() >= max_) sweepLocked();
  if (jobs_.size() >= max_) return false;
  if (shared_ && shared_->up()) {  // the publisher makes it visible to every instance
    job->shared = true;
    attach(*job);
  }
  jobs_[job->id] = std::move(job);
  return true;
}

std::shared_ptr<Job> JobStore::find(const std::string& id) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    sweepLocked();
    auto it = jobs_.find(id);
    if (it != jobs_.end()) {
      std::lock_guard<std::mutex> job_lock(it->second->mu);
      // Runs or ran here: this instance knows best (unless it handed the job back at shutdown).
      if (!(it->second->handed_back && it->second->ended())) return it->second;
    }
  }
  if (shared_ && shared_->up()) return fetchShared(id);
  return nullptr;
}

bool JobStore::erase(const std::string& id) {
  bool erased = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    erased = jobs_.erase(id) > 0;
  }
  if (shared_ && shared_->up()) {
    const std::string rec = shared_->key("job:" + id);
    auto r = shared_->command({"DEL", rec, rec + ":input", rec + ":result"});
    if (r && r->type == RedisReply::Type::kInteger && r->integer > 0) erased = true;
  }
  return erased;
}

void JobStore::cancelAll() {
  std::lock_guard<std::mutex> lock(mu_);
  const bool hand_back = shared_ && shared_->up() && runner_.submit;
  for (const auto& [id, job] : jobs_) {
    if (hand_back && job->from_queue) {
      std::lock_guard<std::mutex> job_lock(job->mu);
      job->handed_back = !job->ended();
    }
    job->cancel->store(true);
  }
}

std::map<JobStatus, size_t> JobStore::counts() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::map<JobStatus, size_t> out;
  for (const auto& [id, job] : jobs_) {
    std::lock_guard<std::mutex> job_lock(job->mu);
    out[job->status]++;
  }
  return out;
}

// ---- Shared mode (redis_url) ----

namespace {

using SysClock = std::chrono::system_clock;

constexpr auto kPublishEvery = std::chrono::milliseconds(250);
constexpr auto kHeartbeatEvery = std::chrono::milliseconds(1000);
constexpr int64_t kLostAfterMs = 10'000;
constexpr auto kPendingTtlExtra = std::chrono::hours(24);  // a record not yet ended: job_ttl_ms + this

int64_t msOf(SysClock::time_point t) {
  return std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count();
}
SysClock::time_point timeOf(int64_t ms) { return SysClock::time_point(std::chrono::milliseconds(ms)); }
int64_t nowMs() { return msOf(SysClock::now()); }

int rankOf(JobStatus s) {
  switch (s) {
    case JobStatus::kQueued: return 0;
    case JobStatus::kRunning: return 1;
    default: return 2;
  }
}

std::optional<JobStatus> statusOf(const std::string& name) {
  for (auto st : {JobStatus::kQueued, JobStatus::kRunning, JobStatus::kDone, JobStatus::kFailed, JobStatus::kCancelled})
    if (name == jobStatusName(st)) return st;
  return std::nullopt;
}

// Key-value text of the records (no JSON library here: it quadrupled this file's compile time):
// per pair, KEY SP DECIMAL-LENGTH LF VALUE LF. Readable with redis-cli; unpackPairs is strict.
using Pairs = std::vector<std::pair<std::string, std::string>>;

std::string packPairs(const Pairs& kv) {
  std::string out;
  for (const auto& [k, v] : kv) out += k + " " + std::to_string(v.size()) + "\n" + v + "\n";
  return out;
}

std::optional<Pairs> unpackPairs(const std::string& in) {
  Pairs out;
  size_t at = 0;
  while (at < in.size()) {
    const size_t nl = in.find('\n', at), sp = in.find(' ', at);
    if (nl == std::string::npos || sp == std::string::npos || sp > nl) return std::nullopt;
    size_t len = 0;
    auto [p, ec] = std::from_chars(in.data() + sp + 1, in.data() + nl, len);
    if (ec != std::errc() || p != in.data() + nl || in.size() - (nl + 1) < len + 1 || in[nl + 1 + len] != '\n')
      return std::nullopt;
    out.emplace_back(in.substr(at, sp - at), in.substr(nl + 1, len));
    at = nl + 1 + len + 1;
  }
  return out;
}

template <typename T>
bool number(const std::string& s, T* v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), *v);
  return !s.empty() && ec == std::errc() && p == s.data() + s.size();
}

// The record's state field. The caller holds job.mu. `as_queued`: the state it had when queued.
std::string stateText(const Job& job, bool as_queued = false) {
  Pairs kv{{"id", job.id},
           {"etag", job.etag},
           {"model_sha256", job.model_hash},
           {"canonical", job.canonical},
           {"callback", job.callback},
           {"created", std::to_string(msOf(job.created))},
           {"status", jobStatusName(as_queued ? JobStatus::kQueued : job.status)},
           {"stage", as_queued ? "" : job.stage},
           {"stages_done", std::to_string(as_queued ? 0 : job.stages_done)},
           {"started", std::to_string(as_queued ? 0 : msOf(job.started))},
           {"finished", std::to_string(as_queued ? 0 : msOf(job.finished))}};
  if (job.problem && !as_queued) {
    kv.emplace_back("problem_status", std::to_string(job.problem->status));
    kv.emplace_back("problem_code", job.problem->code);
    kv.emplace_back("problem_title", job.problem->title);
    kv.emplace_back("problem_detail", job.problem->detail);
  }
  if (!as_queued)
    for (const auto& t : job.timings) kv.emplace_back("timing", t.name + "=" + std::to_string(t.ms));
  return packPairs(kv);
}

// A Job from a state field; nullptr when it is not one.
std::shared_ptr<Job> jobFromState(const std::string& text) {
  auto kv = unpackPairs(text);
  if (!kv) return nullptr;
  auto job = std::make_shared<Job>();
  std::optional<JobStatus> status;
  int64_t created = 0, started = 0, finished = 0;
  ProblemInfo problem{0, "", "", ""};
  bool ok = true;
  for (const auto& [k, v] : *kv) {
    if (k == "id") job->id = v;
    else if (k == "etag") job->etag = v;
    else if (k == "model_sha256") job->model_hash = v;
    else if (k == "canonical") job->canonical = v;
    else if (k == "callback") job->callback = v;
    else if (k == "status") status = statusOf(v);
    else if (k == "stage") job->stage = v;
    else if (k == "stages_done") ok &= number(v, &job->stages_done);
    else if (k == "created") ok &= number(v, &created);
    else if (k == "started") ok &= number(v, &started);
    else if (k == "finished") ok &= number(v, &finished);
    else if (k == "problem_status") ok &= number(v, &problem.status);
    else if (k == "problem_code") problem.code = v;
    else if (k == "problem_title") problem.title = v;
    else if (k == "problem_detail") problem.detail = v;
    else if (k == "timing") {
      const size_t eq = v.rfind('=');
      if (eq == std::string::npos) return nullptr;
      job->timings.push_back({v.substr(0, eq), std::atof(v.c_str() + eq + 1)});
    }
  }
  if (!ok || !status || job->id.empty()) return nullptr;
  job->status = *status;
  job->created = timeOf(created);
  job->started = timeOf(started);
  job->finished = timeOf(finished);
  if (problem.status != 0) job->problem = problem;
  job->shared = true;
  return job;
}

// Sets the record's rank, state and heartbeat unless it has ended already or would go backwards
// (a late "running" never overwrites "done"; the first end wins, as in finishJob).
// Hands a job back: its record to "queued" (unless it has ended meanwhile) and its id to the head
// of the queue (KEYS[2]).
constexpr const char* kHandBackScript = R"lua(
local cur = tonumber(redis.call('HGET', KEYS[1], 'rank') or '-1')
if cur == 2 or cur == -1 then return 0 end
redis.call('HSET', KEYS[1], 'rank', '0', 'state', ARGV[1], 'seen', ARGV[2])
redis.call('LPUSH', KEYS[2], ARGV[3])
return 1
)lua";

constexpr const char* kPublishScript = R"lua(
local cur = tonumber(redis.call('HGET', KEYS[1], 'rank') or '-1')
local new = tonumber(ARGV[1])
if cur == 2 or new < cur then return 0 end
redis.call('HSET', KEYS[1], 'rank', ARGV[1], 'state', ARGV[2], 'seen', ARGV[4])
redis.call('PEXPIRE', KEYS[1], ARGV[3])
return 1
)lua";

}  // namespace

api::KeyValues effectiveQuery(const api::KeyValues& query, const api::RenderParams& params) {
  api::KeyValues out;
  bool has_resolution = false;
  for (const auto& kv : query) {
    if (kv.first == "format") continue;
    has_resolution |= kv.first == "resolution";
    out.push_back(kv);
  }
  for (auto f : params.formats) out.emplace_back("format", std::string(engine::formatName(f)));
  if (params.resolution && !has_resolution) out.emplace_back("resolution", std::to_string(*params.resolution));
  return out;
}

JobStore::~JobStore() { stopShared(); }

void JobStore::startShared(Runner runner) {
  if (!shared_) return;
  runner_ = std::move(runner);
  dispatcher_ = std::thread([this] { dispatchLoop(); });
  publisher_ = std::thread([this] { publishLoop(); });
}

void JobStore::stopShared() {
  {
    std::lock_guard<std::mutex> lock(thread_mu_);
    if (stop_) return;
    stop_ = true;
  }
  thread_cv_.notify_all();
  if (dispatcher_.joinable()) dispatcher_.join();
  if (publisher_.joinable()) publisher_.join();
}

void JobStore::attach(Job& job) {
  job.on_end = [this](const Job& ended) {
    if (!shared_->up()) return;
    if (ended.handed_back && ended.status == JobStatus::kCancelled && handBack(ended)) return;
    publishState(ended.id, 2, stateText(ended), ended.status == JobStatus::kDone ? ended.response : nullptr);
  };
}

bool JobStore::handBack(const Job& job) {
  const std::string rec = shared_->key("job:" + job.id);
  auto r = shared_->command({"EVAL", kHandBackScript, "2", rec, shared_->key("jobs:queue"), stateText(job, true),
                             std::to_string(nowMs()), job.id});
  return r && r->type == RedisReply::Type::kInteger && r->integer == 1;
}

bool JobStore::publish(const Job& job) {
  std::string state;
  int rank = 0;
  std::shared_ptr<const CachedResponse> response;
  {
    std::lock_guard<std::mutex> lock(job.mu);
    state = stateText(job);
    rank = rankOf(job.status);
    if (job.status == JobStatus::kDone) response = job.response;
  }
  return publishState(job.id, rank, state, response);
}

bool JobStore::publishState(const std::string& id, int rank, const std::string& state,
                            const std::shared_ptr<const CachedResponse>& response) {
  const auto ttl = rank == 2 ? ttl_ : ttl_ + std::chrono::duration_cast<std::chrono::milliseconds>(kPendingTtlExtra);
  const std::string rec = shared_->key("job:" + id);
  if (response && !shared_->set(rec + ":result", serializeResponse(*response), std::max(ttl, std::chrono::milliseconds(1))))
    return false;
  auto r = shared_->command({"EVAL", kPublishScript, "1", rec, std::to_string(rank), state,
                             std::to_string(std::max<int64_t>(1, ttl.count())), std::to_string(nowMs())});
  return r && !r->isError();
}

bool JobStore::submit(const std::shared_ptr<Job>& job, std::shared_ptr<const Upload> up, const api::KeyValues& query,
                      const std::function<bool()>& local) {
  if (shared_ && shared_->up() && runner_.submit) {
    const std::string queue = shared_->key("jobs:queue"), rec = shared_->key("job:" + job->id);
    auto len = shared_->command({"LLEN", queue});
    if (len && len->type == RedisReply::Type::kInteger && len->integer >= static_cast<long long>(max_)) return false;
    const auto pending_ttl = ttl_ + std::chrono::duration_cast<std::chrono::milliseconds>(kPendingTtlExtra);
    if (len && shared_->set(rec + ":input", serializeUpload(*up), pending_ttl) && publish(*job)) {
      auto h = shared_->command({"HSET", rec, "query", packPairs(query)});
      // Whichever instance takes it owns it; until then every one answers from the record. The
      // local record goes before the push: this instance's own dispatcher may take it at once.
      {
        std::lock_guard<std::mutex> lock(mu_);
        jobs_.erase(job->id);
      }
      auto pushed = h && !h->isError() ? shared_->command({"RPUSH", queue, job->id}) : std::nullopt;
      if (pushed && !pushed->isError()) {
        thread_cv_.notify_all();
        return true;
      }
      std::lock_guard<std::mutex> lock(mu_);
      jobs_[job->id] = job;
    }
    // The store failed on the way: run it here, as without redis_url.
  }
  return local();
}

void JobStore::requestCancel(Job& job) {
  job.cancel->store(true);
  if (shared_ && shared_->up() && job.shared) shared_->command({"HSET", shared_->key("job:" + job.id), "cancel", "1"});
}

std::shared_ptr<Job> JobStore::fetchShared(const std::string& id) {
  const std::string rec = shared_->key("job:" + id);
  auto r = shared_->command({"HMGET", rec, "state", "cancel", "seen"});
  if (!r || r->type != RedisReply::Type::kArray || r->elements.size() != 3 ||
      r->elements[0].type != RedisReply::Type::kString)
    return nullptr;
  auto job = jobFromState(r->elements[0].str);
  if (!job || job->id != id) return nullptr;
  const bool cancel = r->elements[1].str == "1";
  const int64_t seen = r->elements[2].type == RedisReply::Type::kString ? std::atoll(r->elements[2].str.c_str()) : 0;
  const auto now = SysClock::now();
  if (job->status == JobStatus::kQueued && cancel) {
    job->status = JobStatus::kCancelled;
    job->problem = ProblemInfo{410, "job_cancelled", "Job cancelled", "the job was cancelled"};
    job->finished = now;
  } else if (job->status == JobStatus::kRunning && nowMs() - seen > kLostAfterMs) {
    job->status = JobStatus::kFailed;
    job->problem = ProblemInfo{503, "job_lost", "Job lost",
                               "the instance running the job stopped reporting (restarted or unreachable); submit it again"};
    job->finished = now;
  } else if (job->status == JobStatus::kDone) {
    auto bytes = shared_->get(rec + ":result");
    auto parsed = bytes ? parseCachedResponse(*bytes) : std::nullopt;
    if (!parsed) {
      job->status = JobStatus::kFailed;
      job->problem = ProblemInfo{503, "job_result_unavailable", "Job result unavailable",
                                 "the job is done but its result cannot be read from the shared store now; retry shortly"};
    } else {
      job->response = std::make_shared<const CachedResponse>(std::move(*parsed));
    }
  }
  if (cancel) job->cancel->store(true);
  job->ended_at = std::chrono::steady_clock::now();
  return job;
}

void JobStore::dispatchLoop() {
  const std::string queue = shared_->key("jobs:queue");
  bool took = false;
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(thread_mu_);
      if (!took) thread_cv_.wait_for(lock, std::chrono::milliseconds(100), [&] { return stop_; });
      if (stop_) return;
    }
    took = false;
    if (!shared_->up() || !runner_.idle()) continue;
    auto popped = shared_->command({"LPOP", queue});
    if (!popped || popped->type != RedisReply::Type::kString) continue;
    took = true;
    const std::string id = popped->str, rec = shared_->key("job:" + id);
    auto r = shared_->command({"HMGET", rec, "state", "cancel", "query"});
    if (!r || r->type != RedisReply::Type::kArray || r->elements.size() != 3) {
      if (!r) shared_->command({"LPUSH", queue, id});  // the store failed mid-way: put it back
      continue;
    }
    auto job = r->elements[0].type == RedisReply::Type::kString ? jobFromState(r->elements[0].str) : nullptr;
    if (!job) continue;  // expired or deleted
    if (job->status != JobStatus::kQueued) continue;
    if (r->elements[1].str == "1") {
      finishJob(*job, JobStatus::kCancelled, ProblemInfo{410, "job_cancelled", "Job cancelled", "the job was cancelled"},
                nullptr, {});
      publish(*job);
      continue;
    }
    api::KeyValues query = unpackPairs(r->elements[2].str).value_or(api::KeyValues{});
    auto input = shared_->get(rec + ":input");
    auto up = input ? parseStoredModel(*input) : std::nullopt;
    if (!up) {
      if (!shared_->up()) continue;
      finishJob(*job, JobStatus::kFailed,
                ProblemInfo{500, "job_input_lost", "Job input lost", "the job's model is no longer in the shared store"},
                nullptr, {});
      publish(*job);
      continue;
    }
    job->from_queue = true;
    attach(*job);
    {
      std::lock_guard<std::mutex> lock(mu_);
      jobs_[id] = job;  // this instance runs it: it answers from its own record from now on
    }
    if (!runner_.submit(job, std::make_shared<const Upload>(std::move(*up)), query)) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        jobs_.erase(id);
      }
      shared_->command({"LPUSH", queue, id});  // back to the head for an instance with room
      took = false;
    }
  }
}

void JobStore::publishLoop() {
  std::map<std::string, std::chrono::steady_clock::time_point> last;
  for (;;) {
    bool stopping = false;
    {
      std::unique_lock<std::mutex> lock(thread_mu_);
      thread_cv_.wait_for(lock, kPublishEvery, [&] { return stop_; });
      stopping = stop_;
    }
    std::vector<std::shared_ptr<Job>> mine;
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const auto& [id, job] : jobs_)
        if (job->shared) mine.push_back(job);
    }
    if (shared_->up()) {
      const auto now = std::chrono::steady_clock::now();
      std::map<std::string, std::string> seen_now;
      for (const auto& job : mine) {
        std::string state;
        bool running = false;
        {
          std::lock_guard<std::mutex> lock(job->mu);
          if (job->handed_back) continue;  // another instance owns it from now on (cancelAll)
          state = stateText(*job);
          running = job->status == JobStatus::kRunning;
        }
        auto it = published_.find(job->id);
        const bool changed = it == published_.end() || it->second != state;
        const bool beat = running && now - last[job->id] >= kHeartbeatEvery;
        if ((changed || beat) && publish(*job)) {
          seen_now[job->id] = state;
          last[job->id] = now;
        } else if (it != published_.end()) {
          seen_now[job->id] = changed ? std::string() : it->second;
        }
        if (running) {
          auto c = shared_->command({"HGET", shared_->key("job:" + job->id), "cancel"});
          if (c && c->type == RedisReply::Type::kString && c->str == "1") job->cancel->store(true);
        }
      }
      published_.swap(seen_now);
      for (auto it = last.begin(); it != last.end();)
        it = published_.count(it->first) ? std::next(it) : last.erase(it);
    }
    if (stopping) return;  // the pass above published the final states
  }
}

void finishJob(Job& job, JobStatus status, std::optional<ProblemInfo> problem,
               std::shared_ptr<const CachedResponse> response, std::vector<engine::StageTime> timings) {
  std::lock_guard<std::mutex> lock(job.mu);
  if (job.ended()) return;  // cancelled meanwhile: the first end wins
  job.status = status;
  job.problem = std::move(problem);
  job.response = std::move(response);
  job.timings = std::move(timings);
  job.finished = std::chrono::system_clock::now();
  job.ended_at = std::chrono::steady_clock::now();
  // Shared mode: the record says "ended" before anyone here can read it (they need job.mu).
  if (job.on_end) job.on_end(job);
}

}  // namespace bwthumb::server
