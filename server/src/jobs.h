// SPDX-License-Identifier: GPL-3.0-or-later
// Asynchronous jobs (POST /v1/jobs): records of renders that run on their own worker pool, kept
// for job_ttl_ms after they end. In-process; thread-safe.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "bwthumb/engine.h"
#include "result_cache.h"
#include "upload.h"

namespace bwthumb::server {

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

  mutable std::mutex mu;
  JobStatus status = JobStatus::kQueued;
  std::string stage;          // the last pipeline stage completed
  unsigned stages_done = 0;
  std::chrono::system_clock::time_point started, finished;
  std::optional<ProblemInfo> problem;                 // when failed or cancelled
  std::shared_ptr<const CachedResponse> response;     // when done
  std::vector<engine::StageTime> timings;
  std::chrono::steady_clock::time_point ended_at;     // for the TTL

  bool ended() const { return status == JobStatus::kDone || status == JobStatus::kFailed || status == JobStatus::kCancelled; }
};

class JobStore {
 public:
  JobStore(size_t max_jobs, std::chrono::milliseconds ttl) : max_(max_jobs), ttl_(ttl) {}
  // Adds `job` (its id already set); false when max_jobs records are held (after dropping the
  // expired ones).
  bool add(std::shared_ptr<Job> job);
  std::shared_ptr<Job> find(const std::string& id);
  bool erase(const std::string& id);
  // Sets every job's cancel flag (shutdown: running jobs stop at their next stage check).
  void cancelAll();
  // Counts by status, for /metrics.
  std::map<JobStatus, size_t> counts() const;

 private:
  void sweepLocked();
  mutable std::mutex mu_;
  size_t max_;
  std::chrono::milliseconds ttl_;
  std::map<std::string, std::shared_ptr<Job>> jobs_;
};

// Marks the job ended (status, stage and times), under its lock.
void finishJob(Job& job, JobStatus status, std::optional<ProblemInfo> problem,
               std::shared_ptr<const CachedResponse> response, std::vector<engine::StageTime> timings);

}  // namespace bwthumb::server
