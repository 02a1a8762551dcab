// SPDX-License-Identifier: GPL-3.0-or-later
// The server's delayed malloc_trim (docs/reliability.md): a burst's freed memory goes back to the
// kernel once the worker pool has been idle for the trim delay, not before (a lone client's next
// request would otherwise fault it all in again). It needs wall-clock sleeps and reads RSS, so it
// is a measurement here rather than a unit test:
//
//   bwthumb_bench --benchmark_filter=WorkerPoolIdleTrim
//
// Counters: resident MiB shortly after the burst (before the delay) and after it; the run is
// marked as an error when less than 32 MiB of the 63 MiB of holes came back.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>
#include <vector>

#include "worker_pool.h"

namespace bwthumb::server {
namespace {

using namespace std::chrono_literals;

size_t residentBytes() {
  std::ifstream statm("/proc/self/statm");
  size_t pages = 0, resident = 0;
  statm >> pages >> resident;
  return resident * static_cast<size_t>(sysconf(_SC_PAGESIZE));
}

void BM_WorkerPoolIdleTrim(benchmark::State& state) {
  double before_mib = 0, after_mib = 0;
  for (auto _ : state) {
    WorkerPool pool(1, 4, 600ms);
    std::vector<void*> kept;
    // 64 MiB in 64 KiB blocks from the worker's arena, then all but every 64th freed: the holes
    // stay resident until malloc_trim returns them.
    std::atomic<bool> allocated{false};
    if (!pool.trySubmit([&] {
          std::vector<char*> blocks;
          for (int i = 0; i < 1024; ++i) {
            auto* b = static_cast<char*>(std::malloc(64 << 10));
            for (int k = 0; k < (64 << 10); k += 4096) b[k] = 1;
            blocks.push_back(b);
          }
          for (size_t i = 0; i < blocks.size(); ++i)
            if (i % 64 == 0)
              kept.push_back(blocks[i]);
            else
              std::free(blocks[i]);
          allocated = true;
        })) {
      state.SkipWithError("the pool refused the task");
      break;
    }
    while (!allocated) std::this_thread::sleep_for(5ms);
    std::this_thread::sleep_for(100ms);
    const size_t before = residentBytes();
    std::this_thread::sleep_for(1000ms);
    const size_t after = residentBytes();
    for (void* b : kept) std::free(b);
    before_mib = static_cast<double>(before) / (1 << 20);
    after_mib = static_cast<double>(after) / (1 << 20);
    if (!(before > after + (32u << 20)))
      state.SkipWithError("the idle pool did not trim the freed memory");
  }
  state.counters["rss_before_MiB"] = before_mib;
  state.counters["rss_after_MiB"] = after_mib;
  state.counters["trimmed_MiB"] = before_mib - after_mib;
}
BENCHMARK(BM_WorkerPoolIdleTrim)->Iterations(1)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace bwthumb::server
