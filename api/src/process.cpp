// SPDX-License-Identifier: GPL-3.0-or-later
#include "bwthumb/api/process.h"

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <vector>

namespace bwthumb::api {
namespace {

constexpr bool sanitizedBuild() {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  return true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
  return true;
#else
  return false;
#endif
#else
  return false;
#endif
}

constexpr uintptr_t kHugePage = uintptr_t{2} << 20;

}  // namespace

AllocatorTuning tuneAllocator(const AllocatorOptions& options) {
  AllocatorTuning t;
  if (sanitizedBuild() || !options.enabled) return t;
  t.applied = mallopt(M_MMAP_THRESHOLD, static_cast<int>(options.mmap_threshold_bytes)) == 1 &&
              mallopt(M_TOP_PAD, static_cast<int>(options.top_pad_bytes)) == 1 &&
              mallopt(M_TRIM_THRESHOLD, static_cast<int>(options.trim_threshold_bytes)) == 1 &&
              (options.max_arenas <= 0 || mallopt(M_ARENA_MAX, options.max_arenas) == 1);
  if (!t.applied || options.huge_page_heap_bytes == 0) return t;
  // Grow the main heap once, in blocks below the mmap threshold so that they come from brk, and
  // keep it (it stays below the trim threshold). Then advise the whole grown range for huge pages.
  // Only pages that are touched become resident, so RSS still grows with use, in 2 MiB steps.
  const auto before = reinterpret_cast<uintptr_t>(sbrk(0));
  // Through volatile pointers: the compiler may otherwise drop an unused malloc/free pair.
  void* (*volatile allocate)(size_t) = std::malloc;
  void (*volatile release)(void*) = std::free;
  const size_t block = options.mmap_threshold_bytes / 2;
  std::vector<void*> blocks;
  for (size_t grown = 0; grown < options.huge_page_heap_bytes; grown += block)
    blocks.push_back(allocate(std::min(block, options.huge_page_heap_bytes - grown)));
  for (void* b : blocks) release(b);
  const auto after = reinterpret_cast<uintptr_t>(sbrk(0));
  if (before == static_cast<uintptr_t>(-1) || after <= before) return t;
  const uintptr_t lo = (before + kHugePage - 1) & ~(kHugePage - 1), hi = after & ~(kHugePage - 1);
  if (hi > lo && madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE) == 0)
    t.huge_page_bytes = hi - lo;
  return t;
}

bool setMaxArenas(int arenas) {
  if (sanitizedBuild()) return true;
  return arenas > 0 && mallopt(M_ARENA_MAX, arenas) == 1;
}

}  // namespace bwthumb::api
