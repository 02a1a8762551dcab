// SPDX-License-Identifier: GPL-3.0-or-later
// libFuzzer target: one KHR_draco_mesh_compression stream through the loader's Draco path (header
// check against the declared counts, then libdraco in the isolated child process, D-load-11).
// Framing: part_inputs.h. A decode that passes its CPU budget is refused, not slow: the slow-unit
// threshold of scripts/fuzz.sh holds whatever libdraco does.
#include <chrono>
#include <cstddef>
#include <cstdint>

#include "part_inputs.h"
#include "cpu_guard.h"

using namespace bwthumb;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fuzz::CpuGuard guard;  // a slow unit traps (cpu_guard.h)
  const auto job = fuzz::dracoJob(data, size);
  if (!job) return 0;
  auto meshes = engine::gltf::decodeDraco({*job}, engine::Deadline::after(std::chrono::seconds(5)));
  if (meshes.ok()) {
    if (meshes->size() != 1) __builtin_trap();
    const auto& m = meshes->front();
    if (m.positions.size() % 3 != 0 || m.indices.size() % 3 != 0 ||
        m.positions.size() / 3 > job->max_points || m.indices.size() / 3 > job->max_faces)
      __builtin_trap();
    for (uint32_t i : m.indices)
      if (i >= m.positions.size() / 3) __builtin_trap();
  }
  return 0;
}
