// SPDX-License-Identifier: GPL-3.0-or-later
#include "jobs.h"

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
  jobs_[job->id] = std::move(job);
  return true;
}

std::shared_ptr<Job> JobStore::find(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  sweepLocked();
  auto it = jobs_.find(id);
  return it == jobs_.end() ? nullptr : it->second;
}

bool JobStore::erase(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  return jobs_.erase(id) > 0;
}

void JobStore::cancelAll() {
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& [id, job] : jobs_) job->cancel->store(true);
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
}

}  // namespace bwthumb::server
