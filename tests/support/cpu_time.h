// SPDX-License-Identifier: GPL-3.0-or-later
// CPU time for tests and fuzz targets that bound the cost of an input (docs/reliability.md,
// "Bounded decoding"), and the sanitizer phases' slowdown factor.
#pragma once

#include <sys/resource.h>

#include <cstdlib>

namespace bwthumb::test {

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

// BWTHUMB_TEST_SLOWDOWN (set by the sanitizer phases, >= 1; 1 when unset) multiplies time bounds
// that are not the subject of a test.
inline double testSlowdown() {
  const char* s = std::getenv("BWTHUMB_TEST_SLOWDOWN");
  return s != nullptr && std::atof(s) >= 1 ? std::atof(s) : 1.0;
}

}  // namespace bwthumb::test
