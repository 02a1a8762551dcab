// SPDX-License-Identifier: GPL-3.0-or-later
// What tests know about the build and the run they are in: sanitizers, the sanitizer phases'
// slowdown factor, and CPU time for tests and fuzz targets that bound the cost of an input
// (docs/reliability.md, "Bounded decoding").
#pragma once

#include <sys/resource.h>

#include <algorithm>
#include <cstdlib>

namespace bwthumb::test {

// True when the tests (and the server, built in the same tree with the same flags) run under
// AddressSanitizer or ThreadSanitizer.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr bool kSanitized = true;
#elif defined(__has_feature)
inline constexpr bool kSanitized = __has_feature(address_sanitizer) || __has_feature(thread_sanitizer);
#else
inline constexpr bool kSanitized = false;
#endif

// Multiplier for time limits that are not what a test checks (render deadlines, client timeouts,
// waits for a precondition): BWTHUMB_TEST_SLOWDOWN, set by scripts/asan.sh and scripts/tsan.sh
// (.ci/run phases 2 and 3); 1 when unset. The server ignores BWTHUMB_TEST_* variables.
inline int slowdown() {
  const char* e = std::getenv("BWTHUMB_TEST_SLOWDOWN");
  return e ? std::max(1, std::atoi(e)) : 1;
}

// User + system CPU seconds of this process and of its reaped children (the isolated Draco
// decoder is a child).
inline double cpuSecondsWithChildren() {
  double total = 0;
  for (int who : {RUSAGE_SELF, RUSAGE_CHILDREN}) {
    rusage u{};
    getrusage(who, &u);
    total += static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
             static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
  }
  return total;
}

}  // namespace bwthumb::test
