// SPDX-License-Identifier: GPL-3.0-or-later
// The server's worker pool: admission and draining.
#include "worker_pool.h"
#include "server_process.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

namespace bwthumb::server {
namespace {

using namespace std::chrono_literals;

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

// The delayed malloc_trim of an idle pool needs wall-clock sleeps and RSS readings: it is measured
// by BM_WorkerPoolIdleTrim (tests/bench/worker_pool_bench.cpp), not tested here.

}  // namespace
}  // namespace bwthumb::server
