// SPDX-License-Identifier: GPL-3.0-or-later
// Row bands of an image processed on a few threads. Private to the engine library.
#pragma once

#include <algorithm>
#include <new>
#include <system_error>
#include <thread>
#include <vector>

namespace bwthumb::engine {

// The thread count an options struct asks for: `threads`, or the hardware concurrency when 0;
// always in [1, 256].
inline unsigned resolveThreads(unsigned threads) {
  if (threads == 0) threads = std::thread::hardware_concurrency();
  return std::clamp(threads, 1u, 256u);
}

// How many bands of at least `min_rows` rows to cut `rows` into for `threads` threads (0: hardware
// concurrency). Always >= 1.
inline int bandCount(int rows, unsigned threads, int min_rows) {
  const int by_rows = std::max(1, rows / std::max(1, min_rows));
  return std::min(static_cast<int>(resolveThreads(threads)), by_rows);
}

// First row of band b of `bands` over [0, rows).
inline int bandStart(int rows, int bands, int b) {
  return static_cast<int>(static_cast<long long>(rows) * b / bands);
}

// Calls fn(b, y0, y1) for every band b in [0, bands) over rows [0, rows): band 0 on the calling
// thread, the others on their own threads (a band whose thread cannot be started runs on the
// caller afterwards). Returns once every call has returned. fn must not throw; calls for
// different bands run concurrently, so fn may only write state owned by its band.
template <class Fn>
void forEachBand(int rows, int bands, const Fn& fn) {
  bands = std::max(1, bands);
  int started = 1;
  {
    std::vector<std::jthread> pool;
    try {
      pool.reserve(static_cast<size_t>(bands - 1));
      for (int b = 1; b < bands; ++b) {
        pool.emplace_back([&fn, rows, bands, b] {
          fn(b, bandStart(rows, bands, b), bandStart(rows, bands, b + 1));
        });
        ++started;
      }
    } catch (const std::system_error&) {
    } catch (const std::bad_alloc&) {
    }
    fn(0, 0, bandStart(rows, bands, 1));
  }  // joins
  for (int b = started; b < bands; ++b)
    fn(b, bandStart(rows, bands, b), bandStart(rows, bands, b + 1));
}

}  // namespace bwthumb::engine
