// SPDX-License-Identifier: GPL-3.0-or-later
// The step runner of the facade: runs one named pipeline step, times it, then checks the deadline
// and reports the step to the deadline's observer (an asynchronous job's progress). Private to the
// engine library.
#pragma once

#include <chrono>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "bwthumb/core/limits.h"
#include "bwthumb/core/result.h"

namespace bwthumb::engine {

struct StageTime;

inline Error deadlineError(const char* after_stage) {
  return makeError(ErrorCode::kDeadlineExceeded,
                   "the thumbnail was not finished within the deadline",
                   std::string("deadline passed after stage ") + after_stage);
}

template <class Timing>
class Steps {
 public:
  Steps(const Deadline& deadline, std::vector<Timing>* timings)
      : deadline_(deadline), timings_(timings) {}

  // Runs `step` (returning Status): its wall time goes into the timings under `name`; a failure is
  // returned as is; otherwise kDeadlineExceeded when the deadline passed during the step.
  template <class F>
  Status run(const char* name, F&& step) {
    const auto t0 = std::chrono::steady_clock::now();
    Status status = std::forward<F>(step)();
    timings_->push_back(
        {name,
         std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()});
    if (!status) return status;
    if (deadline_.expired()) return deadlineError(name);
    deadline_.completed(name);
    return Ok{};
  }

 private:
  const Deadline& deadline_;
  std::vector<Timing>* timings_;
};

}  // namespace bwthumb::engine
