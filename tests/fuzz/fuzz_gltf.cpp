// SPDX-License-Identifier: GPL-3.0-or-later
// libFuzzer target: glTF ingestion from bytes (GLB, or .gltf JSON with supplied resources; see
// fuzz_input.h for the framing). Exercises loadGltf (tinygltf parse, accessors, sparse, Draco,
// meshopt, quantisation, node graph) and externalBufferUris. Limits are small so that inputs the
// loader accepts stay cheap; what matters is that nothing crashes, hangs or reads outside the bytes.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <unordered_map>

#include "bwthumb/core/gltf_loader.h"
#include "bwthumb/core/model.h"
#include "fuzz_input.h"
#include "cpu_guard.h"

using namespace bwthumb;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fuzz::FramedInput framed = fuzz::unframe(data, size);
  engine::ModelInput input;
  input.model = engine::ByteView(reinterpret_cast<const uint8_t*>(framed.model.data()), framed.model.size());
  for (const auto& [name, bytes] : framed.resources)
    input.resources[name] = engine::ByteView(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  engine::Limits limits;
  limits.max_input_bytes = 4u << 20;
  limits.max_triangles = 200'000;
  limits.max_nodes = 20'000;
  limits.max_decoded_bytes = 64u << 20;
  engine::LoadOptions options;
  options.scene = framed.scene;
  auto soup = [&] {
    const fuzz::CpuGuard guard;  // the loader's slow-unit rule (cpu_guard.h); not the model stage
    return engine::loadGltf(input, options, limits);
  }();
  if (soup.ok()) {
    // Invariants every accepted soup keeps.
    if (soup->positions.size() != 3 * soup->triangles.size()) __builtin_trap();
    for (const auto& t : soup->triangles)
      if (t.instance >= soup->instances.size()) __builtin_trap();
    // Loader vertex ids: absent, or one per corner with equal ids only on bit-identical positions.
    if (!soup->corner_ids.empty()) {
      if (soup->corner_ids.size() != soup->positions.size()) __builtin_trap();
      std::unordered_map<uint32_t, size_t> first;
      for (size_t c = 0; c < soup->corner_ids.size(); ++c) {
        auto [it, fresh] = first.emplace(soup->corner_ids[c], c);
        if (!fresh && std::memcmp(&soup->positions[c], &soup->positions[it->second], sizeof(soup->positions[c])) != 0)
          __builtin_trap();
      }
    }
    // The model stage must accept or reject it cleanly too.
    (void)engine::buildModel(*soup, {});
  }
  (void)engine::externalBufferUris(input.model);
  return 0;
}
