// SPDX-License-Identifier: GPL-3.0-or-later
// The slow-unit rule of the loader fuzz targets in CPU time, not wall time: libFuzzer's own
// -report_slow_units and -timeout measure wall time, which on a shared machine (a niced campaign
// beside builds) mostly measures the neighbours. An input whose execution costs more than
// BWTHUMB_FUZZ_SLOW_CPU_MS (default 1000: 10x the release loader's 100 ms rule, for the ASan
// build) of CPU time, this process's plus its reaped children's (the isolated Draco decoder),
// traps, so libFuzzer keeps it as a crash artifact (scripts/fuzz.sh, docs/reliability.md).
#pragma once

#include <cstdlib>

#include "../support/test_env.h"

namespace bwthumb::fuzz {

using test::cpuSecondsWithChildren;

class CpuGuard {
 public:
  CpuGuard() : start_(cpuSecondsWithChildren()) {}
  ~CpuGuard() {
    if (cpuSecondsWithChildren() - start_ > limitSeconds()) __builtin_trap();  // a slow unit
  }
  CpuGuard(const CpuGuard&) = delete;
  CpuGuard& operator=(const CpuGuard&) = delete;

 private:
  static double limitSeconds() {
    static const double limit = [] {
      const char* s = std::getenv("BWTHUMB_FUZZ_SLOW_CPU_MS");
      return (s != nullptr && std::atof(s) > 0 ? std::atof(s) : 1000.0) / 1000.0;
    }();
    return limit;
  }
  double start_;
};

}  // namespace bwthumb::fuzz
