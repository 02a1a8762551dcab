// SPDX-License-Identifier: GPL-3.0-or-later
// libFuzzer target: the loader's pre-pass alone (GLB container, JSON nesting and parse, buffer
// URIs, the scene-graph reference count, the rewritten document) and externalBufferUris. No
// tinygltf, no geometry: thousands of executions per second on small JSON seeds.
#include <cstddef>
#include <cstdint>

#include "../../engine/core/gltf_internal.h"
#include "cpu_guard.h"

using namespace bwthumb;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fuzz::CpuGuard guard;  // a slow unit traps (cpu_guard.h)
  engine::ModelInput input;
  input.model = engine::ByteView(data, size);
  engine::Limits limits;
  limits.max_nodes = 20'000;
  auto prepared = engine::gltf::prepareModel(input, limits);
  if (prepared.ok() && prepared->json.empty()) __builtin_trap();
  (void)engine::externalBufferUris(input.model);
  return 0;
}
