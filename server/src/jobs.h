// SPDX-License-Identifier: GPL-3.0-or-later
// Asynchronous jobs (POST /v1/jobs): records of renders that run on their own worker pool, kept
// for job_ttl_ms after they end. In-process by default; thread-safe.
//
// Shared mode (a SharedStore, config redis_url, while it is up): a job's record lives in Redis
// (PREFIX:job:ID, a hash: rank, state (key-value text), cancel, seen), its input beside it (PREFIX:job:ID:input)
// and its result (PREFIX:job:ID:result); submit() pushes the id onto PREFIX:jobs:queue, and every
// instance's dispatcher thread takes ids from there whenever one of its job workers is idle, so
// any instance runs any job, and find() on any instance answers from the record. The instance that
// runs a job publishes its progress (at most every 250 ms, and a heartbeat every second) and reads
// the record's cancel flag; a running record whose heartbeat is older than 10 s is reported failed
// (job_lost). Redis down: jobs created meanwhile are local (as without redis_url), jobs whose record
// was in Redis are unknown until it is back (docs/decisions/server.md D-server-10).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "bwthumb/api/params.h"

#include "bwthumb/engine.h"
#include "result_cache.h"
#include "upload.h"

namespace bwthumb::server {

class SharedStore;

enum class JobStatus { kQueued, kRunning, kDone, kFailed, kCancelled };
const char* jobStatusName(JobStatus s);

// One job. Fields above `mu` are set at creation and never change; the rest are guarded by `mu`.
struct Job {
  std::string id;             // 24 lower-case hex characters, random
  std::string etag;           // the result's ETag (as the synchronous route would give it)
  std::string model_hash;
  std::string canonical;      // canonical parameters
  std::string callback;       // URL told when the job ends ("" = none)
  std::chrono::system_clock::time_point created;
  std::shared_ptr<std::atomic<bool>> cancel = std::make_shared<std::atomic<bool>>(false);
  bool shared = false;        // its record is in the shared store (this instance publishes it)
  bool from_queue = false;    // taken from the shared queue (its input is in the shared store)
  // Shared mode: called by finishJob with the job ended, while job.mu is held, so that no one
  // here sees the job ended before the shared record says so.
  std::function<void(const Job&)> on_end;

  mutable std::mutex mu;
  JobStatus status = JobStatus::kQueued;
  std::string stage;          // the last pipeline stage completed
  unsigned stages_done = 0;
  std::chrono::system_clock::time_point started, finished;
  bool handed_back = false;   // shutdown: cancelled here to be queued again for another instance
  std::optional<ProblemInfo> problem;                 // when failed or cancelled
  std::shared_ptr<const CachedResponse> response;     // when done
  std::vector<engine::StageTime> timings;
  std::chrono::steady_clock::time_point ended_at;     // for the TTL

  bool ended() const { return status == JobStatus::kDone || status == JobStatus::kFailed || status == JobStatus::kCancelled; }
};

// The render query a job can be run from on any instance: `query` without its format= and with
// the negotiated formats (and resolution, when the server's default applied) written out, so that
// parsing it gives `params` again.
api::KeyValues effectiveQuery(const api::KeyValues& query, const api::RenderParams& params);

class JobStore {
 public:
  JobStore(size_t max_jobs, std::chrono::milliseconds ttl, SharedStore* shared = nullptr)
      : max_(max_jobs), ttl_(ttl), shared_(shared) {}
  ~JobStore();  // stops the shared-mode threads
  JobStore(const JobStore&) = delete;
  JobStore& operator=(const JobStore&) = delete;

  // How this instance runs a job taken from the shared queue: `idle` says a job worker is free
  // now, `submit` hands the job (already in this store) to a worker (false: refused). Shared mode
  // only; starts the dispatcher and publisher threads. Call once, before serving.
  struct Runner {
    std::function<bool()> idle;
    std::function<bool(std::shared_ptr<Job>, std::shared_ptr<const Upload>, const api::KeyValues&)> submit;
  };
  void startShared(Runner runner);
  // Queues `job` (added before): on the shared queue while the shared store is up (`query` is its
  // effectiveQuery), else through `local` (the embedded job pool). False when refused (full).
  bool submit(const std::shared_ptr<Job>& job, std::shared_ptr<const Upload> up, const api::KeyValues& query,
              const std::function<bool()>& local);
  // DELETE of a job that has not ended: sets its cancel flag, here and in its shared record.
  void requestCancel(Job& job);
  // Stops the shared-mode threads (shutdown: no more jobs are taken from the shared queue).
  void stopShared();
  // Adds `job` (its id already set); false when max_jobs records are held (after dropping the
  // expired ones).
  bool add(std::shared_ptr<Job> job);
  std::shared_ptr<Job> find(const std::string& id);
  bool erase(const std::string& id);
  // Sets every job's cancel flag (shutdown: running jobs stop at their next stage check). Shared
  // mode, store up: a job of the shared queue is not cancelled but handed back: once it stops
  // here, its record returns to "queued" and its id to the head of the queue, so that another
  // instance runs it (a rolling update does not cancel jobs).
  void cancelAll();
  // Counts by status, for /metrics.
  std::map<JobStatus, size_t> counts() const;

 private:
  void sweepLocked();
  // Shared mode.
  std::shared_ptr<Job> fetchShared(const std::string& id);   // a snapshot built from the record
  bool publish(const Job& job);                               // record <- this job's state
  bool publishState(const std::string& id, int rank, const std::string& state,
                    const std::shared_ptr<const CachedResponse>& response);
  void attach(Job& job);                                      // sets job.on_end
  bool handBack(const Job& job);                              // see cancelAll
  void dispatchLoop();
  void publishLoop();
  mutable std::mutex mu_;
  size_t max_;
  std::chrono::milliseconds ttl_;
  std::map<std::string, std::shared_ptr<Job>> jobs_;
  SharedStore* shared_;  // not owned; null: in-process only
  Runner runner_;
  std::mutex thread_mu_;
  std::condition_variable thread_cv_;
  bool stop_ = false;
  std::thread dispatcher_, publisher_;
  std::map<std::string, std::string> published_;  // id -> state text last published (publisher thread)
};

// Marks the job ended (status, stage and times), under its lock.
void finishJob(Job& job, JobStatus status, std::optional<ProblemInfo> problem,
               std::shared_ptr<const CachedResponse> response, std::vector<engine::StageTime> timings);

}  // namespace bwthumb::server
