// SPDX-License-Identifier: GPL-3.0-or-later
// libFuzzer target: accessor decoding (component types, normalisation, strides, offsets, sparse
// substitution, index types, topology, morph targets) through loadGltf on a small generated
// .gltf (accessor_input.h): the fuzzer mutates the parameters and the buffer bytes, not JSON text.
#include <cstddef>
#include <cstdint>

#include "accessor_input.h"
#include "bwthumb/core/gltf_loader.h"
#include "cpu_guard.h"

using namespace bwthumb;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fuzz::CpuGuard guard;  // a slow unit traps (cpu_guard.h)
  if (size < fuzz::kAccessorHeaderSize) return 0;
  const fuzz::AccessorHeader h = fuzz::decodeHeader(data);
  const size_t buffer_bytes = size - fuzz::kAccessorHeaderSize;
  const std::string json = fuzz::toGltf(h, buffer_bytes);
  engine::ModelInput input;
  input.model = engine::ByteView(reinterpret_cast<const uint8_t*>(json.data()), json.size());
  input.resources["b.bin"] = engine::ByteView(data + fuzz::kAccessorHeaderSize, buffer_bytes);
  engine::Limits limits;
  limits.max_triangles = 200'000;
  limits.max_decoded_bytes = 64u << 20;
  auto soup = engine::loadGltf(input, {}, limits);
  if (soup.ok() && soup->positions.size() != 3 * soup->triangles.size()) __builtin_trap();
  return 0;
}
