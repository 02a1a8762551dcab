// SPDX-License-Identifier: GPL-3.0-or-later
// Shared body of the STL, OBJ, PLY, OFF, 3MF and sniffing fuzz targets: the input bytes go through
// loadModel with the format hint the target names (the content still decides), under small limits
// and the loader CPU rule (cpu_guard.h). Accepted soups must keep the MeshSoup invariants and pass
// the model stage cleanly.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <unordered_map>

#include "bwthumb/core/load_model.h"
#include "bwthumb/core/model.h"
#include "cpu_guard.h"

namespace bwthumb::fuzz {

inline int fuzzFormat(const uint8_t* data, size_t size, engine::ModelFormat hint) {
  engine::Limits limits;
  limits.max_input_bytes = 4u << 20;
  limits.max_triangles = 200'000;
  limits.max_nodes = 20'000;
  limits.max_decoded_bytes = 64u << 20;
  engine::LoadOptions options;
  options.format_hint = hint;
  const engine::ModelInput input{engine::ByteView(data, size), {}};
  auto soup = [&] {
    const CpuGuard guard;
    return engine::loadModel(input, options, limits);
  }();
  if (!soup.ok()) return 0;
  if (soup->positions.size() != 3 * soup->triangles.size()) __builtin_trap();
  if (soup->triangles.size() > limits.max_triangles || soup->instances.size() > limits.max_nodes) __builtin_trap();
  for (const auto& t : soup->triangles)
    if (t.instance >= soup->instances.size()) __builtin_trap();
  for (const auto& p : soup->positions)
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) __builtin_trap();
  if (!soup->corner_ids.empty()) {
    if (soup->corner_ids.size() != soup->positions.size()) __builtin_trap();
    std::unordered_map<uint32_t, size_t> first;
    for (size_t c = 0; c < soup->corner_ids.size(); ++c) {
      auto [it, fresh] = first.emplace(soup->corner_ids[c], c);
      if (!fresh && std::memcmp(&soup->positions[c], &soup->positions[it->second], sizeof(soup->positions[c])) != 0)
        __builtin_trap();
    }
  }
  (void)engine::buildModel(*soup, {});
  return 0;
}

}  // namespace bwthumb::fuzz
