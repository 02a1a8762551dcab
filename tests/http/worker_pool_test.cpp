// SPDX-License-Identifier: GPL-3.0-or-later
// The server's worker pool: admission, draining, and the delayed malloc_trim of an idle pool.
#include "worker_pool.h"
#include "server_process.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>
#include <vector>

namespace bwthumb::server {
namespace {

using namespace std::chrono_literals;

size_t residentBytes() {
  std::ifstream statm("/proc/self/statm");
  size_t pages = 0, resident = 0;
  statm >> pages >> resident;
  return resident * static_cast<size_t>(sysconf(_SC_PAGESIZE));
}

TEST(WorkerPool, RunsEveryAcceptedTaskAndRefusesBeyondTheQueue) {
  std::atomic<int> done{0};
  std::atomic<bool> release{false};
  WorkerPool pool(2, 3);
  auto blocked = [&] {
    while (!release) std::this_thread::sleep_for(1ms);
    ++done;
  };
  int accepted = 0;
  for (int i = 0; i < 10; ++i) accepted += pool.trySubmit(blocked);
  EXPECT_EQ(accepted, 5) << "2 running + 3 queued";
  release = true;
  pool.shutdown();
  EXPECT_EQ(done, 5);
  EXPECT_FALSE(pool.trySubmit([] {}));
}

// A burst's freed memory goes back to the kernel once the pool has been idle for the trim delay,
// not before (a lone client's next request would otherwise fault it all in again).
TEST(WorkerPool, TrimsFreedMemoryOnlyAfterTheIdleDelay) {
  if (test::kSanitized) GTEST_SKIP() << "the sanitizer allocators ignore malloc_trim";
  WorkerPool pool(1, 4, 600ms);
  std::vector<void*> kept;
  // 64 MiB in 64 KiB blocks from the worker's arena, then all but every 64th freed: the holes
  // stay resident until malloc_trim returns them.
  std::atomic<bool> allocated{false};
  ASSERT_TRUE(pool.trySubmit([&] {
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
  }));
  while (!allocated) std::this_thread::sleep_for(5ms);
  std::this_thread::sleep_for(100ms);
  const size_t before = residentBytes();
  std::this_thread::sleep_for(1000ms);
  const size_t after = residentBytes();
  for (void* b : kept) std::free(b);
  EXPECT_GT(before, after + (32u << 20)) << "before " << (before >> 20) << " MiB, after " << (after >> 20)
                                         << " MiB";
}

}  // namespace
}  // namespace bwthumb::server
