// SPDX-License-Identifier: GPL-3.0-or-later
// A fixed pool of render workers fed by a bounded FIFO queue. HTTP threads submit and wait; a full
// queue is refused at once (the caller answers 503). Thread-safe.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace bwthumb::server {

class WorkerPool {
 public:
  using Task = std::function<void()>;
  // After the last running task of a burst, once nothing has been submitted for `trim_delay`, one
  // idle worker calls malloc_trim(0).
  WorkerPool(unsigned workers, unsigned queue_capacity,
             std::chrono::milliseconds trim_delay = std::chrono::milliseconds(1000));
  ~WorkerPool();  // finishes queued tasks, then joins
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // False when `queue_capacity` tasks are already waiting (or the pool is stopping).
  bool trySubmit(Task task);
  // Stops accepting, runs everything queued, joins the workers. Idempotent.
  void shutdown();

  unsigned workers() const { return static_cast<unsigned>(threads_.size()); }
  size_t queued() const;
  size_t running() const;
  // True when a task has been running for longer than `limit` (a wedged worker).
  bool wedged(std::chrono::milliseconds limit) const;

 private:
  void run(size_t index);

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Task> queue_;
  unsigned capacity_;
  std::chrono::milliseconds trim_delay_;
  bool stopping_ = false;
  bool trim_pending_ = false;  // a task finished since the last trim
  std::chrono::steady_clock::time_point last_finish_;
  std::vector<std::chrono::steady_clock::time_point> started_;  // per worker; max() = idle
  size_t running_ = 0;
  std::vector<std::thread> threads_;
};

}  // namespace bwthumb::server
