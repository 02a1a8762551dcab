// SPDX-License-Identifier: GPL-3.0-or-later
#include "worker_pool.h"

#include <malloc.h>

namespace bwthumb::server {

using Clock = std::chrono::steady_clock;

WorkerPool::WorkerPool(unsigned workers, unsigned queue_capacity, std::chrono::milliseconds trim_delay)
    : capacity_(queue_capacity), trim_delay_(trim_delay), started_(workers, Clock::time_point::max()) {
  threads_.reserve(workers);
  for (unsigned i = 0; i < workers; ++i) threads_.emplace_back([this, i] { run(i); });
}

WorkerPool::~WorkerPool() { shutdown(); }

bool WorkerPool::trySubmit(Task task) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return false;
    // Idle workers take tasks immediately; only tasks beyond them wait in the queue.
    const size_t idle = threads_.size() - running_;
    if (queue_.size() >= capacity_ + idle) return false;
    queue_.push_back(std::move(task));
  }
  cv_.notify_one();
  return true;
}

void WorkerPool::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_ && threads_.empty()) return;
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_)
    if (t.joinable()) t.join();
}

size_t WorkerPool::queued() const {
  std::lock_guard<std::mutex> lock(mu_);
  return queue_.size();
}

size_t WorkerPool::running() const {
  std::lock_guard<std::mutex> lock(mu_);
  return running_;
}

bool WorkerPool::wedged(std::chrono::milliseconds limit) const {
  std::lock_guard<std::mutex> lock(mu_);
  const auto now = Clock::now();
  for (const auto& s : started_)
    if (s != Clock::time_point::max() && now - s > limit) return true;
  return false;
}

void WorkerPool::run(size_t index) {
  for (;;) {
    Task task;
    bool trim = false;
    {
      std::unique_lock<std::mutex> lock(mu_);
      auto ready = [&] { return stopping_ || !queue_.empty(); };
      // An idle pool hands freed pages back to the kernel once it has stayed idle for trim_delay_:
      // glibc otherwise keeps every thread arena's high-water mark, and RSS after an overload
      // stayed ~3x its idle level (docs/reliability.md). Not after every job: a lone client's
      // next request would then fault all of its memory in again.
      while (!ready()) {
        if (trim_pending_ && running_ == 0) {
          if (cv_.wait_until(lock, last_finish_ + trim_delay_, ready)) break;
          if (trim_pending_ && running_ == 0 && queue_.empty() &&
              Clock::now() >= last_finish_ + trim_delay_) {
            trim_pending_ = false;
            trim = true;
            break;
          }
        } else {
          cv_.wait(lock);
        }
      }
      if (!trim) {
        if (queue_.empty()) return;  // stopping and drained
        task = std::move(queue_.front());
        queue_.pop_front();
        ++running_;
        started_[index] = Clock::now();
      }
    }
    if (trim) {
      malloc_trim(0);
      continue;
    }
    task();  // tasks catch their own exceptions
    {
      std::lock_guard<std::mutex> lock(mu_);
      --running_;
      started_[index] = Clock::time_point::max();
      last_finish_ = Clock::now();
      trim_pending_ = true;
    }
    cv_.notify_all();  // an idle worker (re)starts the trim timer
  }
}

}  // namespace bwthumb::server
