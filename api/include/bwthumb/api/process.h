// SPDX-License-Identifier: GPL-3.0-or-later
// Process-level set-up shared by the front ends (bwthumb CLI, bwthumb-server).
#pragma once

#include <cstddef>

namespace bwthumb::api {

// glibc malloc settings for a process that runs thumbnail jobs (docs/decisions/server.md
// D-server-7). A job allocates a few tens of MiB of pixel-sized buffers and frees them within
// milliseconds. With glibc's defaults each of them is a fresh mmap, returned on free, so every job
// faults its memory in again 4 KiB at a time (on the development VM about 3 ms per MiB: half of a
// small model's whole time). These settings keep freed memory in the heap for reuse and back the
// heap with transparent huge pages where the kernel allows them (THP "madvise" mode).
struct AllocatorOptions {
  bool enabled = true;                          // false: leave glibc's defaults
  size_t mmap_threshold_bytes = 32u << 20;      // blocks below come from the heap (glibc max 32 MiB)
  size_t top_pad_bytes = 16u << 20;             // extra heap grown per brk
  size_t trim_threshold_bytes = 256u << 20;     // free heap top kept before returning it
  size_t huge_page_heap_bytes = 256u << 20;     // main heap grown up front, advised MADV_HUGEPAGE
  // glibc malloc arenas (M_ARENA_MAX); 0: glibc's default (8 per core). A short-lived process with
  // one job sets 1, so that its helper threads allocate from the pre-grown main heap instead of a
  // fresh arena whose every 4 KiB page faults in.
  int max_arenas = 0;
};

struct AllocatorTuning {
  bool applied = false;        // mallopt accepted the settings
  size_t huge_page_bytes = 0;  // bytes of the main heap advised for huge pages
};

// Call at the start of main(), before any thread starts (mallopt and the heap growth are not
// synchronised with other threads' first allocations). A no-op in sanitizer builds, whose
// allocator replaces glibc's. The advice covers the main thread's heap; allocations of other
// threads' arenas get the thresholds only.
AllocatorTuning tuneAllocator(const AllocatorOptions& options = {});
// Changes M_ARENA_MAX after tuneAllocator, e.g. once a front end knows how many jobs it runs at
// once; returns false when glibc refused. No-op (true) in sanitizer builds, like tuneAllocator.
bool setMaxArenas(int arenas);

}  // namespace bwthumb::api
