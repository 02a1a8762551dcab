// SPDX-License-Identifier: GPL-3.0-or-later
// libFuzzer target: one EXT_meshopt_compression bufferView through decodeMeshopt (parameter
// checks, the compressed-size bound, meshoptimizer's decoders and filters). Framing: part_inputs.h.
#include <cstddef>
#include <cstdint>

#include "part_inputs.h"
#include "cpu_guard.h"

using namespace bwthumb;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fuzz::CpuGuard guard;  // a slow unit traps (cpu_guard.h)
  const auto view = fuzz::meshoptView(data, size);
  if (!view) return 0;
  auto out = engine::gltf::decodeMeshopt(*view, "fuzz");
  if (out.ok() && out->size() != view->count * view->stride) __builtin_trap();
  return 0;
}
