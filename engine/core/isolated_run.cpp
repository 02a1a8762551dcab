// SPDX-License-Identifier: GPL-3.0-or-later
// Forked, killable execution for decoders whose cost cannot be bounded from outside (D-load-11).
#include "isolated_run.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <new>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define BWTHUMB_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define BWTHUMB_SANITIZED 1
#endif
#endif

namespace bwthumb::engine {
namespace {

constexpr auto kSlice = std::chrono::milliseconds(5);
#ifdef BWTHUMB_SANITIZED
constexpr int kBudgetFactor = 4;  // sanitizer allocators and shadow memory cost the child more
#else
constexpr int kBudgetFactor = 1;
#endif

#ifndef BWTHUMB_SANITIZED
// VmData of this process in bytes (0 when unreadable). No allocation: it runs in the child.
uint64_t currentDataBytes() {
  const int fd = ::open("/proc/self/status", O_RDONLY | O_CLOEXEC);
  if (fd < 0) return 0;
  char buf[4096];
  const ssize_t n = ::read(fd, buf, sizeof(buf) - 1);
  ::close(fd);
  if (n <= 0) return 0;
  buf[n] = '\0';
  const char* p = std::strstr(buf, "VmData:");
  if (p == nullptr) return 0;
  return std::strtoull(p + 7, nullptr, 10) * 1024;  // "VmData:  1234 kB"
}
#endif

// The child writes its exit code + 1 here (volatile: read by the parent while it runs) as soon as
// `work` returns. The parent then kills it: tearing down its copy of a large parent's address
// space costs CPU time in proportion to the parent's size, which is not charged to the budget,
// and nothing the child's exit path does can keep the parent waiting.
struct Marker {
  volatile uint32_t finished = 0;
};

[[noreturn]] void runChild(const std::function<int()>& work, const IsolationLimits& limits,
                           pid_t parent, Marker* marker) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != parent) ::_exit(255);
  const rlimit no_core{0, 0};
  ::setrlimit(RLIMIT_CORE, &no_core);
  // Backstop if the parent cannot watch: whole seconds, rounded up, plus one.
  const auto cpu_s = static_cast<rlim_t>(
      std::chrono::duration_cast<std::chrono::seconds>(limits.cpu_budget).count() + 2);
  const rlimit cpu{cpu_s, cpu_s + 1};
  ::setrlimit(RLIMIT_CPU, &cpu);
#ifndef BWTHUMB_SANITIZED
  if (limits.extra_data_bytes > 0) {
    if (const uint64_t now = currentDataBytes(); now > 0) {
      const rlimit data{now + limits.extra_data_bytes, now + limits.extra_data_bytes};
      ::setrlimit(RLIMIT_DATA, &data);
    }
  }
#endif
  int rc = 255;
  try {
    rc = work();
  } catch (...) {
    rc = 255;
  }
  marker->finished = static_cast<uint32_t>(rc & 0xff) + 1;
  ::_exit(rc & 0xff);
}

std::chrono::nanoseconds cpuOf(clockid_t clock, bool have_clock) {
  timespec ts{};
  if (!have_clock || ::clock_gettime(clock, &ts) != 0) return std::chrono::nanoseconds(0);
  return std::chrono::seconds(ts.tv_sec) + std::chrono::nanoseconds(ts.tv_nsec);
}

}  // namespace

SharedBytes::SharedBytes(size_t size) : size_(size) {
  void* p = ::mmap(nullptr, std::max<size_t>(size, 1), PROT_READ | PROT_WRITE,
                   MAP_SHARED | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (p != MAP_FAILED) data_ = static_cast<uint8_t*>(p);
}

SharedBytes::~SharedBytes() {
  if (data_ != nullptr) ::munmap(data_, std::max<size_t>(size_, 1));
}

IsolatedResult runIsolated(const std::function<int()>& work, const IsolationLimits& limits,
                           const Deadline& deadline) {
  IsolatedResult result;
  SharedBytes marker_bytes(sizeof(Marker));
  if (marker_bytes.data() == nullptr) return result;
  auto* marker = new (marker_bytes.data()) Marker;
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) return result;
  if (pid == 0) runChild(work, limits, parent, marker);

  clockid_t clock{};
  const bool have_clock = ::clock_getcpuclockid(pid, &clock) == 0;
  const int pidfd = static_cast<int>(::syscall(SYS_pidfd_open, pid, 0));
  auto reap = [&](int options) {
    int status = 0;
    pid_t r;
    do {
      r = ::waitpid(pid, &status, options);
    } while (r < 0 && errno == EINTR);
    if (r == 0) return false;  // still running
    if (r < 0) {               // reaped by someone else (SIGCHLD ignored): no status to read
      result.outcome = IsolatedOutcome::kCrashed;
    } else if (WIFEXITED(status)) {
      result.outcome = IsolatedOutcome::kFinished;
      result.exit_code = WEXITSTATUS(status);
    } else {
      result.outcome = IsolatedOutcome::kCrashed;
    }
    return true;
  };
  auto killAndReap = [&](IsolatedOutcome why) {
    ::kill(pid, SIGKILL);
    reap(0);
    result.outcome = why;
  };
  for (;;) {
    auto slice = kSlice;
    if (deadline.at() != Deadline::Clock::time_point::max()) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline.at() - Deadline::Clock::now());
      slice = std::clamp(left + std::chrono::milliseconds(1), std::chrono::milliseconds(0), kSlice);
    }
    if (pidfd >= 0) {
      pollfd p{pidfd, POLLIN, 0};
      ::poll(&p, 1, static_cast<int>(slice.count()));
    } else {
      const timespec ts{0, static_cast<long>(std::chrono::nanoseconds(slice).count())};
      ::nanosleep(&ts, nullptr);
    }
    // Read the CPU clock before reaping: it is gone once the child is reaped.
    const auto cpu = cpuOf(clock, have_clock);
    if (cpu > result.cpu) result.cpu = cpu;
    if (reap(WNOHANG)) break;
    if (marker->finished != 0) {
      // Work is done and its results are in shared memory: end the child now rather than wait for
      // its own exit, which a sanitizer's exit path can hold up indefinitely (the gltf fuzz
      // campaign of session 5 saw a child that had finished wait past libFuzzer's 30 s timeout).
      ::kill(pid, SIGKILL);
      reap(0);
      result.outcome = IsolatedOutcome::kFinished;
      result.exit_code = static_cast<int>(marker->finished) - 1;
      break;
    }
    if (result.cpu > limits.cpu_budget * kBudgetFactor) {
      killAndReap(IsolatedOutcome::kOverBudget);
      break;
    }
    if (deadline.expired()) {
      killAndReap(IsolatedOutcome::kDeadline);
      break;
    }
  }
  if (pidfd >= 0) ::close(pidfd);
  return result;
}

}  // namespace bwthumb::engine
