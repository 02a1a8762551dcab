// SPDX-License-Identifier: GPL-3.0-or-later
// Runs work whose cost cannot be bounded from outside (a third-party decoder fed hostile bytes) in
// a forked child process that the caller can reclaim: it is killed with SIGKILL when it passes its
// CPU budget or the job's deadline, and a crash inside it ends only the child
// (docs/decisions/load.md D-load-11). Private to the engine; Linux only.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>

#include "bwthumb/core/limits.h"

namespace bwthumb::engine {

// Anonymous memory shared with the child (MAP_SHARED, reserved lazily: only pages written cost
// memory). The child writes its results here; the parent reads them after the child has ended.
// Move-only; unmapped on destruction. `data()` is null when the mapping failed.
class SharedBytes {
 public:
  explicit SharedBytes(size_t size);
  ~SharedBytes();
  SharedBytes(const SharedBytes&) = delete;
  SharedBytes& operator=(const SharedBytes&) = delete;
  uint8_t* data() const { return data_; }
  size_t size() const { return size_; }

 private:
  uint8_t* data_ = nullptr;
  size_t size_ = 0;
};

struct IsolationLimits {
  std::chrono::nanoseconds cpu_budget{0};  // CPU time (user + system) of the child until `work`
                                           // returns (4x in sanitizer builds)
  uint64_t extra_data_bytes = 0;  // RLIMIT_DATA above the child's size at fork (0: none); not
                                  // applied in sanitizer builds, whose shadow memory counts
};

enum class IsolatedOutcome {
  kFinished,      // the child returned from `work`; `exit_code` is its return value
  kOverBudget,    // killed: it used more CPU than cpu_budget
  kDeadline,      // killed: the deadline passed
  kCrashed,       // ended by a signal it raised itself (SEGV, abort, ...)
  kNotStarted,    // fork failed (the system is out of processes or memory)
};

struct IsolatedResult {
  IsolatedOutcome outcome = IsolatedOutcome::kNotStarted;
  int exit_code = 0;  // kFinished only: 0..255
  std::chrono::nanoseconds cpu{0};  // CPU time the child used (as last seen)
};

// Forks; the child (one thread: the caller's) sets its limits, runs `work` and _exit()s with its
// return value (an exception ends it with 255). `work` must only touch memory it owns or
// SharedBytes: nothing it writes elsewhere is seen by the parent. The caller's thread waits (poll on
// a pidfd, 5 ms slices) and returns within about 5 ms of the child's end, of its budget or of the
// deadline. Thread-safe; costs one fork (page tables of the calling process) per call.
IsolatedResult runIsolated(const std::function<int()>& work, const IsolationLimits& limits,
                           const Deadline& deadline);

}  // namespace bwthumb::engine
